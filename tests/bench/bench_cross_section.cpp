// Fitted cross-sections of one muscle of 128 stations on the leg CT (issue 23: <= 50 ms): a
// muscle 150 mm long and up to 28 mm wide drawn on the demo soleus' slicing plane, fitted to
// the CT alone and within walls (the thresholded bone and a neighbour's outline), and the
// paper's rotated shape for comparison.
#include <sinew/io.h>
#include <sinew/muscle.h>

#include <benchmark/benchmark.h>

#include <cmath>
#include <string>

namespace {

const sinew::Volume& leg() {
  static const sinew::Volume ct = sinew::read_volume(std::string(SINEW_DEMO_DATA) + "/vhf_leg_right_1mm.nhdr");
  return ct;
}

sinew::MuscleSpec calf_muscle(sinew::CrossSectionShape shape) {
  const sinew::SlicingPlane plane{Eigen::Vector3d(178, 311, 440), Eigen::Vector3d(0.18423, 0.08529, -0.97917),
                                  Eigen::Vector3d(0.88857, 0.41137, 0.20302)};
  std::vector<std::vector<Eigen::Vector3d>> strokes(2);
  for (int k = 0; k < 60; ++k) {
    const double s = 150.0 * k / 59, w = 6.0 + 8.0 * std::sin(M_PI * s / 150.0);
    strokes[0].push_back(plane.to_world(Eigen::Vector2d(s, w)));
    strokes[1].push_back(plane.to_world(Eigen::Vector2d(s, -w)));
  }
  sinew::MuscleSpec m = sinew::muscle_from_strokes("calf", plane, strokes, 10);
  m.stations = 128;
  m.shape = shape;
  return m;
}

void BM_CrossSections(benchmark::State& state, sinew::CrossSectionShape shape, bool walls) {
  const sinew::Volume& ct = leg();
  sinew::Volume labels(ct.dims, 0.0f);
  labels.index_to_world = ct.index_to_world;
  for (std::size_t n = 0; n < ct.values.size(); ++n) labels.values[n] = ct.values[n] > 200 ? 4.0f : 0.0f;
  const sinew::MuscleSpec m = calf_muscle(shape);
  sinew::MuscleSpec neighbour = sinew::translated(m, Eigen::Vector3d(0, 12, 0));
  neighbour.shape = sinew::CrossSectionShape::Rotated;
  sinew::mark_muscle(sinew::build_shape(neighbour), labels, 1000.0f, true);
  const sinew::ShapeContext context{&ct, walls ? &labels : nullptr, {4, 1000}};
  double depth = 0;
  for (auto _ : state) {
    const sinew::MuscleShape sh = sinew::build_shape(m, context);
    depth = sh.depth[64];
    benchmark::DoNotOptimize(sh.cross_sections.data());
  }
  state.counters["stations"] = m.stations;
  state.counters["depth_mid_mm"] = depth;
}
BENCHMARK_CAPTURE(BM_CrossSections, rotated, sinew::CrossSectionShape::Rotated, false)
    ->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);
BENCHMARK_CAPTURE(BM_CrossSections, fitted_ct_only, sinew::CrossSectionShape::Fitted, false)
    ->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);
BENCHMARK_CAPTURE(BM_CrossSections, fitted_within_walls, sinew::CrossSectionShape::Fitted, true)
    ->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

}  // namespace

BENCHMARK_MAIN();
