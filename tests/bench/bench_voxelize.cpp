// Voxelizing 17 muscles x 400 fibers x 128 segments into a 512^3 index space (target <= 3 s
// on the 2-core machine), with 1 and 2 threads; prints active voxels, bytes and the speed-up.
#include "bench_muscle_common.h"

#include <sinew/voxelize.h>

#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>

namespace {

std::vector<sinew::FiberBundle> bundles() {
  std::vector<sinew::FiberBundle> out;
  for (int n = 0; n < 17; ++n) {
    const Eigen::Vector3d origin(56 + 100 * (n % 5), 56 + 100 * (n / 5), 56);
    const sinew::MuscleSpec m = sinew::bench::spindle(origin, 400, 400, 129);
    out.push_back(sinew::build_fibers(m, sinew::build_shape(m)));
  }
  return out;
}

std::map<int, std::vector<double>> seconds;  // per thread count

void BM_Voxelize(benchmark::State& state) {
  static const auto fibers = bundles();
  sinew::VoxelSpace space;
  space.dims = {512, 512, 512};
  sinew::VoxelizeSettings st;
  st.threads = int(state.range(0));
  std::uint64_t active = 0, bytes = 0, tendon = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const sinew::MuscleVolume mv = sinew::voxelize_fibers(fibers, space, st);
    seconds[st.threads].push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    active = mv.active_voxels();
    tendon = mv.tendon_voxels();
    bytes = mv.memory_bytes();
  }
  state.counters["active_voxels"] = double(active);
  state.counters["tendon_voxels"] = double(tendon);
  state.counters["bytes"] = double(bytes);
  state.counters["segments"] = 17.0 * 400 * 128;
}
BENCHMARK(BM_Voxelize)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->Iterations(1)->Repetitions(5)
    ->ReportAggregatesOnly(true)->UseRealTime();

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  if (seconds.count(1) && seconds.count(2))
    std::printf("median 1 thread %.3f s, 2 threads %.3f s, speed-up %.2fx\n", median(seconds[1]),
                median(seconds[2]), median(seconds[1]) / median(seconds[2]));
  return 0;
}
