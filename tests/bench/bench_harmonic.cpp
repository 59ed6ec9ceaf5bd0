// Harmonic classifier solve time for 800, 5,000 and 50,000 unlabeled points (the paper:
// 1.5 s for 800 on a 2009 CPU; target: 5,000 in <= 10 ms). Points are colour clusters like
// the transfer-function colours of tissues, with 300 labeled points over four regions.
#include <sinew/harmonic.h>

#include <benchmark/benchmark.h>

#include <random>

namespace {

struct Points {
  Eigen::MatrixXd XL, XU;
  std::vector<int> ids;
};

Points make_points(int u, unsigned seed) {
  const double centres[4][3] = {{0.93, 0.72, 0.6}, {0.95, 0.85, 0.45}, {0.8, 0.18, 0.14}, {0.96, 0.94, 0.86}};
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0, 0.04);
  std::uniform_int_distribution<int> pick(0, 3);
  const int l = 300;
  Points p{Eigen::MatrixXd(l, 3), Eigen::MatrixXd(u, 3), {}};
  for (int i = 0; i < l; ++i) {
    p.ids.push_back(1 + i % 4);
    for (int a = 0; a < 3; ++a) p.XL(i, a) = centres[i % 4][a] + noise(rng);
  }
  for (int j = 0; j < u; ++j) {
    const int c = pick(rng);
    for (int a = 0; a < 3; ++a) p.XU(j, a) = centres[c][a] + 2 * noise(rng);
  }
  return p;
}

void run(benchmark::State& state, sinew::HarmonicParams params) {
  const Points p = make_points(int(state.range(0)), 11);
  std::size_t labeled = 0;
  for (auto _ : state) {
    const auto r = sinew::harmonic_classify(p.XL, p.ids, p.XU, params);
    labeled = 0;
    for (int l : r.labels) labeled += l != 0;
    benchmark::DoNotOptimize(labeled);
  }
  state.counters["unlabeled_points"] = double(state.range(0));
  state.counters["classified_fraction"] = double(labeled) / double(state.range(0));
}

void BM_HarmonicMulticlassSparse(benchmark::State& state) {
  sinew::HarmonicParams p;
  p.dense_max = 0;
  run(state, p);
}
void BM_HarmonicPaperSparse(benchmark::State& state) {
  sinew::HarmonicParams p;
  p.mode = sinew::HarmonicParams::Mode::Paper;
  p.dense_max = 0;
  run(state, p);
}
void BM_HarmonicMulticlassDense(benchmark::State& state) {
  sinew::HarmonicParams p;
  p.dense_max = 1 << 30;
  run(state, p);
}

}  // namespace

BENCHMARK(BM_HarmonicMulticlassSparse)->Arg(800)->Arg(5000)->Arg(50000)->Unit(benchmark::kMillisecond)
    ->Repetitions(5)->ReportAggregatesOnly(true);
BENCHMARK(BM_HarmonicPaperSparse)->Arg(800)->Arg(5000)->Arg(50000)->Unit(benchmark::kMillisecond)
    ->Repetitions(5)->ReportAggregatesOnly(true);
BENCHMARK(BM_HarmonicMulticlassDense)->Arg(800)->Unit(benchmark::kMillisecond)
    ->Repetitions(5)->ReportAggregatesOnly(true);
BENCHMARK_MAIN();
