#include <sinew/error.h>
#include <sinew/ray_sampling.h>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

using namespace sinew;

namespace {

Camera square_camera(Camera::Type type) {
  Camera c;
  c.type = type;
  c.origin = {0, -100, 0};
  c.look_at = {0, 0, 0};
  c.up = {0, 0, 1};
  c.fov_deg = 40;
  c.ortho_scale = 50;
  c.width = c.height = 200;
  return c;
}

// A transfer function that is clear below 600 and opaque red above (CONSTANT ramp).
TransferFunction threshold_tf(float alpha) {
  return TransferFunction(0, 1000, {{0.0f, {0, 0, 0, 0}}, {0.6f, {1, 0, 0, alpha}}},
                          TransferFunction::Interpolation::Constant);
}

}  // namespace

TEST(CameraRay, PerspectiveCentreLooksAtTargetAndEdgeIsHalfTheFov) {
  const Camera c = square_camera(Camera::Type::Perspective);
  const Ray centre = camera_ray(c, 100, 100);
  EXPECT_NEAR((centre.direction - Eigen::Vector3d(0, 1, 0)).norm(), 0, 1e-12);
  EXPECT_NEAR((centre.origin - c.origin).norm(), 0, 1e-12);
  // The left edge of the image (x = 0) lies fov/2 to the left of the view direction;
  // world left is -x when looking along +y with z up.
  const Ray left = camera_ray(c, 0, 100);
  EXPECT_NEAR(std::acos(left.direction.dot(Eigen::Vector3d(0, 1, 0))), 20.0 * M_PI / 180, 1e-9);
  EXPECT_LT(left.direction.x(), 0);
  // Pixel rows grow downwards: the top row looks up (+z).
  EXPECT_GT(camera_ray(c, 100, 0).direction.z(), 0);
}

TEST(CameraRay, OrthographicRaysAreParallelAndSpanTheScale) {
  const Camera c = square_camera(Camera::Type::Orthographic);
  const Ray a = camera_ray(c, 0, 100), b = camera_ray(c, 200, 100);
  EXPECT_NEAR((a.direction - b.direction).norm(), 0, 1e-12);
  EXPECT_NEAR((a.origin - b.origin).norm(), c.ortho_scale, 1e-9);
}

TEST(CameraRay, BrushCoversPixelsWithinTheRadius) {
  const Camera c = square_camera(Camera::Type::Perspective);
  EXPECT_EQ(brush_rays(c, 50.5, 50.5, 0).size(), 1u);
  EXPECT_EQ(brush_rays(c, 50.5, 50.5, 1).size(), 5u);
  EXPECT_EQ(brush_rays(c, 50.5, 50.5, 1.5).size(), 9u);
  EXPECT_EQ(brush_rays(c, 50.5, 50.5, 3).size(), 29u);
}

TEST(CameraRay, DegenerateCamerasAreRefused) {
  Camera c = square_camera(Camera::Type::Perspective);
  c.up = {0, 1, 0};  // parallel to the view direction
  EXPECT_THROW(camera_ray(c, 0, 0), Error);
  c = square_camera(Camera::Type::Perspective);
  c.look_at = c.origin;
  EXPECT_THROW(camera_ray(c, 0, 0), Error);
}

TEST(RaySampling, TrilinearInterpolatesBetweenVoxelCentres) {
  Volume v({2, 2, 2});
  for (int k = 0; k < 2; ++k)
    for (int j = 0; j < 2; ++j)
      for (int i = 0; i < 2; ++i) v.values[v.index(i, j, k)] = float(i + 10 * j + 100 * k);
  EXPECT_FLOAT_EQ(trilinear(v, {0.5, 0.5, 0.5}), 55.5f);
  EXPECT_FLOAT_EQ(trilinear(v, {1, 0, 1}), 101.0f);
  EXPECT_FLOAT_EQ(trilinear(v, {-3, 0, 0}), 0.0f);  // clamped to the volume
}

TEST(RaySampling, RayThroughAKnownVoxelFindsItInWorldSpace) {
  Volume v({5, 6, 4}, 0.0f);
  v.values[v.index(2, 3, 1)] = 1000;
  // Spacing 2, 1, 3 mm and an origin offset: the ray is given in index space and mapped.
  v.index_to_world.diagonal() << 2, 1, 3, 1;
  v.index_to_world.block<3, 1>(0, 3) << 10, -5, 7;
  const Ray world = index_ray_to_world(v, {{-10, 3, 1}, {1, 0, 0}});
  const RayResult r = sample_ray(v, threshold_tf(1.0f), world);
  ASSERT_TRUE(r.hit);
  // Enters at index x = -0.5, i.e. 9.5 voxels = 19 mm from the origin at x = -10.
  EXPECT_NEAR(r.t_enter, 19.0, 1e-9);
  EXPECT_NEAR(r.t_exit, 29.0, 1e-9);
  ASSERT_FALSE(r.samples.empty());
  for (const auto& s : r.samples) EXPECT_EQ(s.voxel, std::int64_t(v.index(2, 3, 1)));
  EXPECT_NEAR(r.observed[0], 1.0, 1e-6);
  EXPECT_GT(r.observed[3], 0.99f);
}

TEST(RaySampling, RayMissingTheVolumeIsNoHit) {
  Volume v({4, 4, 4}, 1000.0f);
  EXPECT_FALSE(sample_ray(v, threshold_tf(1.0f), {{-5, 10, 1}, {1, 0, 0}}).hit);
  // Pointing away from the box.
  EXPECT_FALSE(sample_ray(v, threshold_tf(1.0f), {{-5, 1, 1}, {-1, 0, 0}}).hit);
  EXPECT_THROW(sample_ray(v, threshold_tf(1.0f), {{-5, 1, 1}, {0, 0, 0}}), Error);
}

TEST(RaySampling, CompositesTwoLayersFrontToBack) {
  // x < 4: value 0 (red, alpha 0.3 per voxel); x >= 4: value 100 (blue, alpha 0.5).
  Volume v({8, 1, 1});
  for (int i = 0; i < 8; ++i) v.values[i] = i < 4 ? 0.0f : 100.0f;
  const TransferFunction tf(0, 100, {{0.0f, {1, 0, 0, 0.3f}}, {0.5f, {0, 0, 1, 0.5f}}},
                            TransferFunction::Interpolation::Constant);
  const RayResult r = sample_ray(v, tf, {{-2, 0, 0}, {1, 0, 0}});
  ASSERT_TRUE(r.hit);
  // Step 0.5 from x = -0.5: samples at -0.25 ... 7.25, trilinear puts 3.25 in red (25) and
  // 3.75 in blue (75): 8 red and 8 blue samples of half a voxel, i.e. 4 voxels of each.
  const double a_red = 1 - std::pow(0.7, 4), a_blue = 1 - std::pow(0.5, 4);
  const double a_total = a_red + (1 - a_red) * a_blue;
  EXPECT_NEAR(r.observed[3], a_total, 1e-5);
  EXPECT_NEAR(r.observed[0], a_red / a_total, 1e-5);
  EXPECT_NEAR(r.observed[2], (1 - a_red) * a_blue / a_total, 1e-5);
  EXPECT_NEAR(r.observed[1], 0, 1e-6);
  // Two colour groups; two representatives each, from their own layer.
  ASSERT_EQ(r.samples.size(), 16u);
  EXPECT_EQ(r.samples.front().group, 0);
  EXPECT_EQ(r.samples.back().group, 1);
  ASSERT_EQ(r.representatives.size(), 4u);
  for (int i : r.representatives) {
    const auto& s = r.samples[i];
    EXPECT_EQ(s.group == 0, s.voxel < 4);
  }
  // Groups shorter than min_group_samples are transitions and give no representatives.
  RaySamplingParams strict;
  strict.min_group_samples = 9;
  EXPECT_TRUE(sample_ray(v, tf, {{-2, 0, 0}, {1, 0, 0}}, strict).representatives.empty());
}

TEST(RaySampling, EarlyTerminationStopsCompositing) {
  Volume v({20, 1, 1}, 100.0f);
  const TransferFunction tf(0, 100, {{0.0f, {0, 1, 0, 0.3f}}});
  RaySamplingParams p;
  p.step = 1.0;
  p.termination = 0.5f;
  const RayResult r = sample_ray(v, tf, {{-1, 0, 0}, {1, 0, 0}}, p);
  // 0.3, then 0.3 + 0.7 * 0.3 = 0.51 >= 0.5 ends compositing.
  EXPECT_NEAR(r.observed[3], 0.51, 1e-6);
  // Unlabeled points come from the visible part only, unless asked for the whole ray.
  EXPECT_EQ(r.samples.size(), 2u);
  p.visible_only = false;
  EXPECT_EQ(sample_ray(v, tf, {{-1, 0, 0}, {1, 0, 0}}, p).samples.size(), 20u);
}

TEST(RaySampling, NearlyTransparentAndNaNSamplesAreSkipped) {
  Volume v({6, 1, 1}, 0.0f);
  v.values[2] = std::numeric_limits<float>::quiet_NaN();
  v.values[4] = 1000;
  RaySamplingParams p;
  p.step = 1.0;
  p.visible_only = false;
  const RayResult r = sample_ray(v, threshold_tf(1.0f), {{-1, 0, 0}, {1, 0, 0}}, p);
  ASSERT_EQ(r.samples.size(), 1u);
  EXPECT_EQ(r.samples[0].voxel, 4);
}
