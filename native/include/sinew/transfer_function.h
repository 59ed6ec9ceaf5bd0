#pragma once
#include <array>
#include <vector>

namespace sinew {

using RGBA = std::array<float, 4>;

// The model of Blender's Color Ramp node behind a Map Range node: a value is normalised
// through the window to t in [0,1], then looked up in sorted colour stops.
class TransferFunction {
 public:
  enum class Interpolation { Linear, Constant };
  struct Stop {
    float position;
    RGBA color;
  };

  TransferFunction(float window_low, float window_high, std::vector<Stop> stops,
                   Interpolation interpolation = Interpolation::Linear);

  float normalise(float value) const;
  RGBA evaluate_normalised(float t) const;  // Color Ramp at position t
  RGBA evaluate(float value) const { return evaluate_normalised(normalise(value)); }
  // Colour and opacity for a sampling step of `step` voxels: alpha per voxel corrected to
  // 1 - (1 - alpha)^step.
  RGBA evaluate_step(float value, float step) const;

  float window_low() const { return low_; }
  float window_high() const { return high_; }
  const std::vector<Stop>& stops() const { return stops_; }
  Interpolation interpolation() const { return interp_; }

 private:
  float low_, high_;
  std::vector<Stop> stops_;
  Interpolation interp_;
};

}  // namespace sinew
