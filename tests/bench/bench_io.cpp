// Loading the bundled demo CT and writing its VDB (issue 2 target: each under 1 s).
#include <benchmark/benchmark.h>
#include <sinew/io.h>

#include <cstdio>
#include <filesystem>

namespace {

const std::string kDemo = std::string(SINEW_DEMO_DATA) + "/vhf_leg_right_1mm.nhdr";

void BM_LoadDemoCT(benchmark::State& state) {
  for (auto _ : state) {
    sinew::Volume v = sinew::read_volume(kDemo);
    benchmark::DoNotOptimize(v.values.data());
  }
  state.counters["voxels"] = 137.0 * 170 * 350;
}
BENCHMARK(BM_LoadDemoCT)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_WriteDemoCtVdb(benchmark::State& state) {
  const sinew::Volume v = sinew::read_volume(kDemo);
  const auto path = (std::filesystem::temp_directory_path() / "sinew_bench_ct.vdb").string();
  const float air = v.value_range()[0];
  for (auto _ : state) sinew::write_vdb(path, {{"ct", &v, air}});
  state.counters["MB"] = std::filesystem::file_size(path) / 1e6;
  std::filesystem::remove(path);
}
BENCHMARK(BM_WriteDemoCtVdb)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
