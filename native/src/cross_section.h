#pragma once
// Private to sinew_core: the fitted cross-sections of build_shape (muscle.cpp).
#include <sinew/muscle.h>

namespace sinew::detail {

// Fills shape.depth_up / depth_down (spec.ring_vertices / 2 + 1 columns per station) from the
// context; the in-plane geometry of `shape` (centre, frames, half_width) is set.
void fit_cross_sections(const MuscleSpec& spec, const ShapeContext& context, MuscleShape& shape);

}  // namespace sinew::detail
