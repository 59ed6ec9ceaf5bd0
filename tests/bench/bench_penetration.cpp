// Penetration check of one control point (target <= 1 ms): a 128-station muscle in a 1 mm
// label volume, the middle control point of one contour, clear and colliding with bone.
#include "bench_muscle_common.h"

#include <sinew/penetration.h>

#include <benchmark/benchmark.h>

namespace {

// Muscle (2) in a cylinder of radius 60 about (100, 100); bone (3) rod of radius 6 at bone_x.
sinew::Volume mask(double bone_x) {
  sinew::Volume v({200, 200, 400}, 0.0f);
  for (std::int64_t k = 0; k < 400; ++k)
    for (std::int64_t j = 0; j < 200; ++j)
      for (std::int64_t i = 0; i < 200; ++i) {
        float id = std::hypot(i - 100.0, j - 100.0) < 60 ? 2.0f : 0.0f;
        if (std::hypot(i - bone_x, j - 100.0) < 6) id = 3.0f;
        v.values[v.index(i, j, k)] = id;
      }
  return v;
}

void run(benchmark::State& state, double bone_x) {
  const sinew::Volume labels = mask(bone_x);
  const sinew::MuscleSpec m = sinew::bench::spindle({100, 100, 50}, 300, 400, 128);
  const sinew::MuscleShape sh = sinew::build_shape(m);
  const int mid = int(m.contour_a.curve.control_points().size()) / 2;
  bool ok = true;
  std::size_t stations = 0;
  for (auto _ : state) {
    const auto r = sinew::check_penetration(m, sh, labels, {2}, 0, mid);
    ok = r.ok;
    stations = r.stations.size();
    benchmark::DoNotOptimize(r.safe_half_width.data());
  }
  state.counters["stations_checked"] = double(stations);
  state.counters["collides"] = ok ? 0 : 1;
}

void BM_PenetrationClear(benchmark::State& state) { run(state, 180.0); }
void BM_PenetrationIntoBone(benchmark::State& state) { run(state, 120.0); }
BENCHMARK(BM_PenetrationClear)->Unit(benchmark::kMicrosecond)->Repetitions(5)->ReportAggregatesOnly(true);
BENCHMARK(BM_PenetrationIntoBone)->Unit(benchmark::kMicrosecond)->Repetitions(5)->ReportAggregatesOnly(true);

}  // namespace

BENCHMARK_MAIN();
