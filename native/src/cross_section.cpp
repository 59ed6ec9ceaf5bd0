// Fitted cross-sections (issue 23): out of the slicing plane each station's section takes the
// shape of the muscle around it, on each side of the plane separately. From each column of the
// in-plane outline the section reaches along the plane's normal until the CT leaves the
// muscle's own values (fascia and fat septa are darker, bone brighter), a wall's label or the
// volume's edge; the reaches are then made smooth along the muscle, but never through a wall.
#include "cross_section.h"
#include "label_lookup.h"

#include <sinew/error.h>
#include <sinew/ray_sampling.h>

#include <Eigen/LU>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

namespace sinew::detail {

namespace {

// Below this robust spread the CT's noise, not the muscle, would set the value window.
constexpr double kMinSpread = 10.0;
// Samples in a row outside the muscle's values that end a reach: one alone is noise.
constexpr int kOutsideRun = 2;

struct ValueWindow {
  double lo, hi;
};

double median(std::vector<double> v) {
  const auto mid = v.begin() + v.size() / 2;
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// The muscle's values: the CT on the plane between the strokes (their inner 80 %, clear of the
// partial-volume voxels at the outline), median +- tolerance times the robust spread (MAD).
ValueWindow muscle_values(const std::string& who, const MuscleShape& sh, const Volume& ct,
                          const Eigen::Matrix4d& to_index, double tolerance) {
  std::vector<double> v;
  for (int i = 0; i < sh.stations(); ++i)
    for (int q = -4; q <= 4; ++q) {
      const Eigen::Vector3d p = sh.centre[i] + 0.2 * q * sh.half_width[i] * sh.normal[i];
      const Eigen::Vector3d x = (to_index * p.homogeneous()).head<3>();
      const double value = ct.contains_index(x) ? trilinear(ct, x) : std::numeric_limits<double>::quiet_NaN();
      if (std::isfinite(value)) v.push_back(value);
    }
  if (v.empty())
    throw Error(who + ": the CT has no finite value between its strokes to fit the cross-sections to");
  const double m = median(v);
  for (double& x : v) x = std::abs(x - m);
  const double spread = std::max(kMinSpread, 1.4826 * median(v));
  return {m - tolerance * spread, m + tolerance * spread};
}

// The interior columns' median over `r` stations each side and the neighbouring columns, then
// their mean over the stations (clamped at the ends): one column stopped short by noise, or
// run through a gap in a septum, takes its neighbours' reach.
void smooth_along(std::vector<std::vector<double>>& h, int r) {
  const int n = int(h.size()), C = int(h[0].size());
  std::vector<std::vector<double>> m = h;
  std::vector<double> w;
  for (int i = 0; i < n; ++i)
    for (int c = 1; c + 1 < C; ++c) {
      w.clear();
      for (int j = std::max(0, i - r); j <= std::min(n - 1, i + r); ++j)
        for (int d = std::max(1, c - 1); d <= std::min(C - 2, c + 1); ++d) w.push_back(h[j][d]);
      m[i][c] = median(w);
    }
  for (int i = 0; i < n; ++i)
    for (int c = 1; c + 1 < C; ++c) {
      double sum = 0.0;
      int count = 0;
      for (int j = std::max(0, i - r); j <= std::min(n - 1, i + r); ++j, ++count) sum += m[j][c];
      h[i][c] = sum / count;
    }
}

}  // namespace

void fit_cross_sections(const MuscleSpec& spec, const ShapeContext& ctx, MuscleShape& sh) {
  const std::string who = "muscle '" + spec.name + "'";
  const FitSettings& fit = spec.fit;
  if (!(fit.reach > 0.0) || !std::isfinite(fit.reach)) throw Error(who + ": the fit's reach must be a positive number");
  if (!(fit.tolerance > 0.0) || !std::isfinite(fit.tolerance))
    throw Error(who + ": the fit's tolerance must be a positive number");
  if (fit.smooth < 0 || fit.smooth > 1000) throw Error(who + ": the fit's smoothing must be 0 to 1000 stations");
  const Volume& ct = *ctx.ct;
  if (ct.values.size() != ct.voxel_count() || ct.values.empty()) throw Error(who + ": the CT is empty");
  const Eigen::Matrix4d to_index = ct.index_to_world.inverse();
  const ValueWindow window = muscle_values(who, sh, ct, to_index, fit.tolerance);
  std::unique_ptr<LabelLookup> labels;
  if (ctx.labels && !ctx.wall_ids.empty()) labels = std::make_unique<LabelLookup>(*ctx.labels);
  auto wall = [&](const Eigen::Vector3d& p) {
    if (!labels) return false;
    const int id = labels->at(p);  // -1 past the labels' edge: a wall too
    return id < 0 || std::find(ctx.wall_ids.begin(), ctx.wall_ids.end(), id) != ctx.wall_ids.end();
  };

  const int n = sh.stations(), C = spec.ring_vertices / 2 + 1;
  const double step = 0.5 * ct.spacing().minCoeff();
  const double reach = fit.reach * *std::max_element(sh.half_width.begin(), sh.half_width.end());
  const double inf = std::numeric_limits<double>::infinity();
  // Per side (0: up the binormal, 1: down), station and column: how far the muscle reaches and
  // where a wall (a hard limit the smoothing keeps) stops it.
  std::vector<std::vector<double>> height[2], limit[2];
  for (int s = 0; s < 2; ++s) {
    height[s].assign(n, std::vector<double>(C, 0.0));
    limit[s].assign(n, std::vector<double>(C, inf));
  }
  tbb::parallel_for(0, n, [&](int i) {
    for (int s = 0; s < 2; ++s) {
      const Eigen::Vector3d dir = (s == 0 ? 1.0 : -1.0) * sh.binormal[i];
      for (int c = 1; c + 1 < C; ++c) {
        const Eigen::Vector3d base = sh.centre[i] + sh.half_width[i] * std::cos(M_PI * c / (C - 1)) * sh.normal[i];
        double h = 0.0;
        int outside = 0;
        bool open = true;  // still in the muscle's values
        // Past the muscle's values the march goes on to the first wall: the smoothing may lift
        // the reach above where the values stopped it, never through a wall.
        for (double y = step; y <= reach; y += step) {
          const Eigen::Vector3d p = base + y * dir;
          const Eigen::Vector3d x = (to_index * p.homogeneous()).head<3>();
          if (!ct.contains_index(x) || wall(p)) {
            limit[s][i][c] = y - step;  // the last sample clear of it
            break;
          }
          if (!open) continue;
          const double v = trilinear(ct, x);
          if (!(v >= window.lo && v <= window.hi)) {
            open = ++outside < kOutsideRun;
          } else {
            outside = 0;
            h = y;
          }
        }
        height[s][i][c] = std::min(h, limit[s][i][c]);
      }
    }
  });

  std::vector<std::vector<double>>* out[2] = {&sh.depth_up, &sh.depth_down};
  for (int s = 0; s < 2; ++s) {
    if (fit.smooth > 0) smooth_along(height[s], fit.smooth);
    auto& h = *out[s];
    h.assign(n, std::vector<double>(C, 0.0));  // the in-plane ends (columns 0, C - 1) meet the strokes
    for (int i = 0; i < n; ++i)
      for (int c = 1; c + 1 < C; ++c) h[i][c] = std::min(height[s][i][c], limit[s][i][c]);
  }
  if (!labels) return;
  // Between the columns the boundary is interpolated: where it cuts a wall's corner, the two
  // columns around it come down until the boundary, swept at half-voxel arcs, is clear. Only
  // the strokes themselves (the in-plane ends) can still touch a wall: what the artist drew.
  tbb::parallel_for(0, n, [&](int i) {
    for (int round = 0; round < 24; ++round) {
      bool clear = true;
      double extent = sh.half_width[i];
      for (int c = 0; c < C; ++c) extent = std::max({extent, sh.depth_up[i][c], sh.depth_down[i][c]});
      const int angles = std::max(2 * C, int(std::ceil(4.0 * M_PI * extent / step)));
      for (int k = 0; k < angles; ++k) {
        // A margin of half a step outside: the check's own samples fall between these.
        const double a = 2.0 * M_PI * (k + 0.5) / angles;
        const Eigen::Vector3d b = sh.boundary_offset(i, a);
        const double length = b.norm();
        if (length == 0.0 || (!wall(sh.centre[i] + b) && !wall(sh.centre[i] + (1.0 + 0.5 * step / length) * b)))
          continue;
        clear = false;
        const bool up = a <= M_PI;
        auto& h = up ? sh.depth_up[i] : sh.depth_down[i];
        const int c = std::min(int((up ? a : 2.0 * M_PI - a) / M_PI * (C - 1)), C - 2);
        h[c] *= 0.85;
        h[c + 1] *= 0.85;
      }
      if (clear) break;
    }
  });
}

}  // namespace sinew::detail
