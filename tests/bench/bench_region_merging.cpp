// Seeded statistical region merging on the VHF right leg CT (8.15 M voxels; target <= 1.0 s,
// extra memory <= 16 bytes per voxel) and on a generated 512^3 volume (target <= 15 s).
// Seeds: 4,000 random voxels labeled by HU range, standing in for classified points.
#include <sinew/io.h>
#include <sinew/region_merging.h>

#include <benchmark/benchmark.h>

#include <cmath>
#include <fstream>
#include <memory>
#include <random>
#include <string>

namespace {

std::vector<sinew::Seed> hu_seeds(const sinew::Volume& v, int count) {
  std::mt19937_64 rng(5);
  std::uniform_int_distribution<std::int64_t> pick(0, std::int64_t(v.voxel_count()) - 1);
  std::vector<sinew::Seed> seeds;
  std::vector<bool> used(v.voxel_count(), false);
  while (int(seeds.size()) < count) {
    const std::int64_t i = pick(rng);
    if (used[i]) continue;
    used[i] = true;
    const float hu = v.values[i];
    const int region = hu < -400 ? 1 : hu < -30 ? 2 : hu < 150 ? 3 : 4;  // air fat muscle bone
    seeds.push_back({i, region});
  }
  return seeds;
}

// Peak resident memory of this process (kB), from /proc.
long peak_rss_kb() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stol(line.substr(6));
  return 0;
}

void run(benchmark::State& state, const sinew::Volume& v, float lo, float hi) {
  const auto seeds = hu_seeds(v, 4000);
  const long rss_before = peak_rss_kb();
  sinew::RegionMergingResult r;
  for (auto _ : state) {
    const sinew::RegionMerging rm(v, lo, hi);  // quantisation and gradient are part of the cost
    r = rm.run(seeds);
    benchmark::DoNotOptimize(r.labels.data());
  }
  const double n = double(v.voxel_count());
  state.counters["voxels_per_s"] = benchmark::Counter(n, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["bytes_per_voxel"] = double(r.bytes) / n;
  state.counters["peak_rss_growth_bytes_per_voxel"] = double(peak_rss_kb() - rss_before) * 1024.0 / n;
  state.counters["regions"] = double(r.regions);
  state.counters["passes"] = double(r.passes);
}

void BM_SrmLegCT(benchmark::State& state) {
  static const sinew::Volume v = sinew::read_volume(SINEW_SHARED_DATA "/vhf_lower_limb/vhf_leg_right_1mm.nhdr");
  run(state, v, -1024, 1500);
}

// A limb-like 512^3 volume: air, skin, fat, muscle, bone cylinders along z, noise.
void BM_SrmGenerated512(benchmark::State& state) {
  static const std::unique_ptr<sinew::Volume> v = [] {
    auto vol = std::make_unique<sinew::Volume>(std::array<std::int64_t, 3>{512, 512, 512});
    std::mt19937 rng(9);
    std::normal_distribution<float> noise(0, 15);
    for (std::int64_t k = 0; k < 512; ++k)
      for (std::int64_t j = 0; j < 512; ++j)
        for (std::int64_t i = 0; i < 512; ++i) {
          const double r = std::hypot(i - 256.0, j - 256.0) * (1.0 + 0.2 * std::sin(k / 40.0));
          const float hu = r > 230 ? -1000 : r > 222 ? 60 : r > 190 ? -100 : r > 60 ? 45 : r > 40 ? 1200 : 20;
          vol->values[vol->index(i, j, k)] = hu + noise(rng);
        }
    return vol;
  }();
  run(state, *v, -1024, 1500);
}

}  // namespace

BENCHMARK(BM_SrmLegCT)->Unit(benchmark::kMillisecond)->Iterations(1)->Repetitions(5)->ReportAggregatesOnly(true);
BENCHMARK(BM_SrmGenerated512)->Unit(benchmark::kMillisecond)->Iterations(1)->Repetitions(1);
BENCHMARK_MAIN();
