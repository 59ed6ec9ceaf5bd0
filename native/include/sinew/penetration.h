#pragma once
// Penetration prevention (paper section 5.2): a contour vertex swept about the medial axis
// must stay in the allowed regions of a label volume, or the position is refused and the
// user told where it collides. Real muscle regions hold fat septa and mislabeled patches, so
// the caller chooses the allowed ids and gets, per station, the largest half-width that
// fits. Label volumes hold region ids as values (DESIGN section 4).
#include <sinew/muscle.h>
#include <sinew/volume.h>

#include <string>
#include <vector>

namespace sinew {

// Throws Error naming the muscle and station when its strokes (the contours at the stations)
// leave the volume's box; a cross-section reaching past it is clipped by the voxelization.
void check_inside_volume(const std::string& name, const MuscleShape& shape, const Volume& volume);

struct PenetrationResult {
  bool ok = true;
  std::vector<int> stations;               // the stations checked
  std::vector<int> colliding_stations;
  std::vector<Eigen::Vector3d> hit_points;  // first offending voxel centre per colliding station
  std::vector<int> hit_labels;              // its region id (-1: outside the volume)
  // Per checked station, the largest half-width (mm) at which the swept path stays allowed,
  // found by shrinking it from the current one (the current half-width where nothing collides).
  std::vector<double> safe_half_width;
  // What collides where, for the user; the regions hit are hit_labels, which only the caller
  // can name.
  std::string message;
};

// Sweeps the contour vertex of each station about the station's centre, along its boundary (half a cross-section
// boundary, the side of `contour`: 0 = a, 1 = b) and looks up every voxel it passes.
// control_point >= 0 checks only the stations that control point of that contour moves
// (its B-spline support); -1 checks all stations. A fitted muscle (whose sections already stop
// at the walls) collides only where the region hit reaches a label voxel inside its boundary
// too: a wall's edge voxel, partial volume, does not refuse it.
PenetrationResult check_penetration(const MuscleSpec& spec, const MuscleShape& shape, const Volume& labels,
                                    const std::vector<int>& allowed_ids, int contour, int control_point);
// Both sides at every station.
PenetrationResult check_muscle_penetration(const MuscleSpec& spec, const MuscleShape& shape,
                                           const Volume& labels, const std::vector<int>& allowed_ids);

// A colliding muscle made to fit: each cross-section shrunk about the medial axis to the
// largest half-width whose swept path stays allowed (PenetrationResult::safe_half_width, eased
// over neighbouring stations), the contours refitted through the shrunk sides with as many
// control points as before, checked again, up to `rounds` times. A station whose axis itself
// leaves the allowed regions cannot be fixed by shrinking: `check` then still collides there.
struct ShrinkResult {
  MuscleSpec spec;          // the spec as given when nothing collided
  PenetrationResult check;  // of the returned spec
  int rounds = 0;           // shrink rounds done (0: nothing collided)
};
// `context` is build_shape's, for a fitted shape.
ShrinkResult shrink_to_fit(const MuscleSpec& spec, const Volume& labels, const std::vector<int>& allowed_ids,
                           int rounds = 6, const ShapeContext& context = {});

}  // namespace sinew
