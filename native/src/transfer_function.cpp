#include <sinew/error.h>
#include <sinew/transfer_function.h>

#include <algorithm>
#include <cmath>

namespace sinew {

TransferFunction::TransferFunction(float window_low, float window_high, std::vector<Stop> stops,
                                   Interpolation interpolation)
    : low_(window_low), high_(window_high), stops_(std::move(stops)), interp_(interpolation) {
  if (stops_.empty()) throw Error("transfer function: it needs at least one colour stop");
  if (!(std::isfinite(low_) && std::isfinite(high_)) || !(high_ > low_))
    throw Error("transfer function: window high must exceed window low");
  // Blender keeps its ramp sorted with a stable sort; do the same so equal positions keep
  // their order.
  std::stable_sort(stops_.begin(), stops_.end(),
                   [](const Stop& a, const Stop& b) { return a.position < b.position; });
}

float TransferFunction::normalise(float value) const {
  float t = (value - low_) / (high_ - low_);
  return std::clamp(t, 0.0f, 1.0f);
}

// Follows Blender's BKE_colorband_evaluate for the RGB colour mode with LINEAR and CONSTANT.
RGBA TransferFunction::evaluate_normalised(float t) const {
  const std::size_t n = stops_.size();
  if (n == 1 || t <= stops_[0].position) return stops_[0].color;
  std::size_t a = 0;
  while (a < n && stops_[a].position <= t) ++a;  // first stop right of t
  if (a == n) return stops_[n - 1].color;
  const Stop& left = stops_[a - 1];
  const Stop& right = stops_[a];
  if (interp_ == Interpolation::Constant) return left.color;
  // left.position <= t < right.position, so the division is safe.
  float fac = (t - left.position) / (right.position - left.position);
  RGBA out;
  for (int c = 0; c < 4; ++c) out[c] = (1.0f - fac) * left.color[c] + fac * right.color[c];
  return out;
}

RGBA TransferFunction::evaluate_step(float value, float step) const {
  RGBA c = evaluate(value);
  c[3] = 1.0f - std::pow(1.0f - std::clamp(c[3], 0.0f, 1.0f), step);
  return c;
}

}  // namespace sinew
