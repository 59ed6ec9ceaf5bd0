// A full re-classification after one more mark on the VHF right leg CT (target <= 1.5 s):
// ray sampling of the new mark, the harmonic classifier over all points and seeded region
// merging over all 8.15 M voxels (the quantised channels are cached from the first run).
#include <sinew/classification.h>
#include <sinew/io.h>

#include <benchmark/benchmark.h>

#include <memory>

namespace {

sinew::TransferFunction band(float lo, float hi, sinew::RGBA colour) {
  // Window -1024..1500 as the presets; one opaque band.
  auto t = [](float hu) { return (hu + 1024.0f) / 2524.0f; };
  sinew::RGBA clear = colour;
  clear[3] = 0;
  return sinew::TransferFunction(-1024, 1500, {{0.0f, clear}, {t(lo - 10), clear}, {t(lo), colour}, {t(hi), colour},
                                               {t(hi + 10), clear}, {1.0f, clear}});
}

// Index-space rays of a brush-sized bundle along +y at (x, z).
std::vector<sinew::Ray> bundle(const sinew::Volume& v, double x, double z) {
  std::vector<sinew::Ray> rays;
  for (int dx = -2; dx <= 2; ++dx)
    for (int dz = -2; dz <= 2; ++dz)
      rays.push_back(sinew::index_ray_to_world(v, {{x + dx, -5, z + dz}, {0, 1, 0}}));
  return rays;
}

void BM_ReclassifyAfterOneMoreMark(benchmark::State& state) {
  auto v = std::make_shared<sinew::Volume>(
      sinew::read_volume(SINEW_SHARED_DATA "/vhf_lower_limb/vhf_leg_right_1mm.nhdr"));
  sinew::ClassificationParams p;
  p.merging.fill_unseeded = true;
  sinew::Classification c(v, {1, 2, 3, 4}, p);
  const int skin = c.add_transfer_function(band(-300, 1500, {0.93f, 0.72f, 0.6f, 0.9f}));
  const int fat = c.add_transfer_function(band(-190, -40, {0.95f, 0.85f, 0.45f, 0.15f}));
  const int muscle = c.add_transfer_function(band(20, 80, {0.8f, 0.18f, 0.14f, 0.4f}));
  const int bone = c.add_transfer_function(band(300, 1500, {0.96f, 0.94f, 0.86f, 0.8f}));
  const double nx = double(v->dims[0]);
  for (double z : {60.0, 170.0, 280.0}) {
    c.add_mark(1, bundle(*v, nx / 2, z), skin);
    c.add_mark(2, bundle(*v, nx / 2, z), fat);
    c.add_mark(3, bundle(*v, nx / 2, z), muscle);
    c.add_mark(4, bundle(*v, nx / 2, z), bone);
  }
  c.run();  // builds the cached channels
  double z = 100;
  sinew::ClassificationResult r;
  for (auto _ : state) {
    c.add_mark(3, bundle(*v, nx / 2 - 10, z), muscle);
    r = c.run();
    z += 7;
  }
  state.counters["marks"] = double(c.mark_count());
  state.counters["unlabeled_points"] = double(r.unlabeled_points);
  state.counters["harmonic_s"] = r.seconds_harmonic;
  state.counters["merging_s"] = r.seconds_merging;
}

}  // namespace

BENCHMARK(BM_ReclassifyAfterOneMoreMark)->Unit(benchmark::kMillisecond)->Iterations(1)->Repetitions(5)
    ->ReportAggregatesOnly(true);
BENCHMARK_MAIN();
