#pragma once
// Marks to rays and rays to points (paper section 4.1): a mark is a pixel of a rendered view;
// its rays give one labeled point each (the composited colour the user saw) and, grouped by
// colour along the ray, the voxels that become unlabeled points.
#include <sinew/transfer_function.h>
#include <sinew/volume.h>

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

namespace sinew {

struct Ray {
  Eigen::Vector3d origin{0, 0, 0};
  Eigen::Vector3d direction{0, 0, 1};  // any length; normalised where used
};

// The session file's camera (DESIGN 9). Pixel (0, 0) is the top-left pixel's corner, pixel
// centres are at +0.5. As in Blender (sensor fit AUTO), fov_deg and ortho_scale span the
// larger image dimension.
struct Camera {
  enum class Type { Perspective, Orthographic };
  Type type = Type::Perspective;
  Eigen::Vector3d origin{0, 0, 0};
  Eigen::Vector3d look_at{0, 0, 1};
  Eigen::Vector3d up{0, 1, 0};
  double fov_deg = 30.0;
  double ortho_scale = 1.0;  // world width of the larger dimension (orthographic)
  int width = 800, height = 800;
};

// The world ray through a pixel position (x right, y down, in pixels).
Ray camera_ray(const Camera& camera, double px, double py);
// Largest brush radius in pixels: 50 px is a disc of 7,845 rays, already far more than a click
// needs (the default is 3); 2,000 px would be 12.6 million rays and gigabytes from one mark.
constexpr double kMaxBrushRadiusPx = 50.0;

// The brush: rays through every pixel centre within radius_px of the pixel (the pixel's own
// ray always included), so one click gives a small bundle of rays. A radius above
// kMaxBrushRadiusPx, or NaN, is an Error; a negative one is the pixel alone.
std::vector<Ray> brush_rays(const Camera& camera, double px, double py, double radius_px);
// The brush's pixel offsets (dx, dy) within radius_px, the clicked pixel (0, 0) first; the
// Blender viewport casts its own rays through the same pixels. Same limit as brush_rays.
std::vector<std::array<int, 2>> brush_offsets(double radius_px);

// A ray given in voxel coordinates (voxel centres at integers) mapped to world.
Ray index_ray_to_world(const Volume& volume, const Ray& index_ray);

struct RaySamplingParams {
  double step = 0.5;               // voxels between samples
  float min_alpha = 0.01f;         // per-voxel opacity below which a sample is skipped
  float termination = 0.99f;       // composited opacity that ends compositing
  float group_tolerance = 0.08f;   // RGB distance from the group's running mean
  int representatives = 2;         // samples kept per group, closest to its mean
  int min_group_samples = 3;       // shorter groups are transitions (partial volume): no points
  // Unlabeled points only from what the user could see (up to early termination): tissue
  // hidden behind an opaque one may share its colour with a marked one (fatty marrow).
  bool visible_only = true;
};

struct RaySample {
  double t;                  // distance along the normalised world direction
  // Linear index of the voxel that carries the sample: of the trilinear corners, the one with
  // the largest weight times opacity (the nearest in homogeneous tissue; on a surface, the
  // opaque side's, not a nearer voxel on the transparent side).
  std::int64_t voxel;
  RGBA color;                // transfer-function colour, alpha corrected for the step
  int group;                 // colour group along the ray
  float weight;              // compositing weight (1 - opacity in front) alpha: its part of the composite
};

struct RayResult {
  bool hit = false;          // the ray meets the volume box
  double t_enter = 0, t_exit = 0;
  // Front-to-back emission-absorption composite: rgb divided by the accumulated opacity
  // (the colour seen, independent of how opaque it is) and the accumulated opacity.
  RGBA observed{0, 0, 0, 0};
  std::vector<RaySample> samples;      // visible samples (alpha >= min_alpha), in ray order
  std::vector<int> representatives;    // indices into samples
};

// Samples a world ray through the volume under the transfer function. NaN values are
// treated as empty space.
RayResult sample_ray(const Volume& volume, const TransferFunction& tf, const Ray& world_ray,
                     const RaySamplingParams& params = {});

// The samples that carry what the viewer sees: the heaviest (by compositing weight) whose
// weights add up to `share` of the ray's composited opacity, in ray order. Issue 11: a click
// labels these, not every sample whose colour resembles the composite.
std::vector<int> visible_samples(const RayResult& ray, float share);

// Trilinear interpolation at a continuous voxel position (clamped to the volume).
float trilinear(const Volume& volume, const Eigen::Vector3d& p);

}  // namespace sinew
