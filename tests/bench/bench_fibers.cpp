// Fibers for one muscle: 400 fibers x 128 stations (target <= 20 ms).
#include "bench_muscle_common.h"

#include <benchmark/benchmark.h>

namespace {

void BM_ShapeAndFibers(benchmark::State& state) {
  const sinew::MuscleSpec m = sinew::bench::spindle({100, 100, 50}, 300, 400, 128);
  for (auto _ : state) {
    const sinew::MuscleShape sh = sinew::build_shape(m);
    const sinew::FiberBundle fb = sinew::build_fibers(m, sh);
    benchmark::DoNotOptimize(fb.points.data());
  }
  state.counters["fibers"] = 400;
  state.counters["stations"] = 128;
}
BENCHMARK(BM_ShapeAndFibers)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

void BM_FibersOnly(benchmark::State& state) {
  const sinew::MuscleSpec m = sinew::bench::spindle({100, 100, 50}, 300, 400, 128);
  const sinew::MuscleShape sh = sinew::build_shape(m);
  for (auto _ : state) {
    const sinew::FiberBundle fb = sinew::build_fibers(m, sh);
    benchmark::DoNotOptimize(fb.points.data());
  }
}
BENCHMARK(BM_FibersOnly)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);

}  // namespace

BENCHMARK_MAIN();
