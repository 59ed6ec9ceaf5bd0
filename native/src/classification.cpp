#include <sinew/classification.h>
#include <sinew/error.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>

namespace sinew {

namespace {
double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
std::string id_list(const std::vector<int>& ids) {
  std::string s;
  for (int id : ids) s += (s.empty() ? "" : ", ") + std::to_string(id);
  return s;
}
}  // namespace

Classification::Classification(std::shared_ptr<const Volume> volume, std::vector<int> region_ids,
                               ClassificationParams params)
    : volume_(std::move(volume)), regions_(std::move(region_ids)), params_(std::move(params)) {
  if (!volume_ || volume_->voxel_count() == 0) throw Error("classification: the volume is empty");
  std::sort(regions_.begin(), regions_.end());
  if (std::adjacent_find(regions_.begin(), regions_.end()) != regions_.end())
    throw Error("classification: region ids must be unique");
  for (int id : regions_)
    if (id < 1 || id > 255) throw Error("classification: region ids must lie in 1..255, got " + std::to_string(id));
  if (regions_.size() < 2) throw Error("classification: at least two regions are needed");
}

void Classification::clear_marks() {
  marks_.clear();
  summaries_.clear();
  tfs_.clear();
}

int Classification::add_transfer_function(const TransferFunction& tf) {
  tfs_.push_back(tf);
  return int(tfs_.size()) - 1;
}

MarkSummary Classification::add_mark(int region, const std::vector<Ray>& rays, int tf_index) {
  if (!std::binary_search(regions_.begin(), regions_.end(), region))
    throw Error("mark: unknown region id " + std::to_string(region) + " (known: " + id_list(regions_) + ")");
  if (tf_index < 0 || tf_index >= int(tfs_.size()))
    throw Error("mark: unknown transfer function " + std::to_string(tf_index) + " (" +
                std::to_string(tfs_.size()) + " added)");
  if (rays.empty()) throw Error("mark: it has no rays");
  const TransferFunction& tf = tfs_[tf_index];
  MarkPoints pts;
  pts.tf = tf_index;
  MarkSummary sum{region, rays.size()};
  std::vector<RayResult> seen;
  for (const Ray& ray : rays) {
    seen.push_back(sample_ray(*volume_, tf, ray, params_.sampling));
    const RayResult& r = seen.back();
    if (!r.hit) continue;
    ++sum.rays_hit;
    if (r.observed[3] >= params_.min_observed_alpha) pts.observed.push_back({r.observed[0], r.observed[1], r.observed[2]});
    for (int i : r.representatives) pts.voxels.push_back(r.samples[i].voxel);
  }
  // What the viewer sees: the clicked pixel's colour (rays[0]; the brush's median colour when
  // that pixel shows nothing), and of each brush ray showing it, the samples carrying it.
  if (!pts.observed.empty()) {
    std::array<float, 3> ref{};
    if (seen[0].observed[3] >= params_.min_observed_alpha) {
      ref = {seen[0].observed[0], seen[0].observed[1], seen[0].observed[2]};
    } else {
      for (int k = 0; k < 3; ++k) {
        std::vector<float> c;
        for (const auto& o : pts.observed) c.push_back(o[k]);
        std::nth_element(c.begin(), c.begin() + c.size() / 2, c.end());
        ref[k] = c[c.size() / 2];
      }
    }
    const float tol2 = params_.brush_tolerance * params_.brush_tolerance;
    for (const RayResult& r : seen) {
      if (r.observed[3] < params_.min_observed_alpha) continue;
      float d2 = 0;
      for (int k = 0; k < 3; ++k) d2 += (r.observed[k] - ref[k]) * (r.observed[k] - ref[k]);
      if (d2 > tol2) continue;
      for (int i : visible_samples(r, params_.visible_share))
        pts.visible.emplace_back(r.samples[i].voxel, r.samples[i].weight);
    }
  }
  if (sum.rays_hit == 0)
    throw Error("mark (region " + std::to_string(region) + "): its " + std::to_string(rays.size()) +
                " rays miss the volume");
  if (pts.observed.empty())
    throw Error("mark (region " + std::to_string(region) +
                "): its rays see nothing under the transfer function (all samples nearly transparent)");
  std::sort(pts.voxels.begin(), pts.voxels.end());
  pts.voxels.erase(std::unique(pts.voxels.begin(), pts.voxels.end()), pts.voxels.end());
  sum.labeled_points = pts.observed.size();
  sum.unlabeled_points = pts.voxels.size();
  marks_.push_back(std::move(pts));
  summaries_.push_back(sum);
  return sum;
}

std::array<float, 2> Classification::value_range() const {
  return params_.value_range ? *params_.value_range : std::array<float, 2>{tfs_[0].window_low(), tfs_[0].window_high()};
}

const RegionMerging& Classification::merging(std::array<float, 2> range) {
  if (!merging_ || merging_->value_range() != range) {
    merging_ = std::make_unique<RegionMerging>(*volume_, range[0], range[1]);
    graph_.reset();
  }
  return *merging_;
}

namespace {
std::array<float, 2> partition_range(const std::vector<ClassModel>& models) {
  // The quantisation of the partition spans the clicked tissues' values; with four or more
  // classes the lowest and highest (air, bone) are left to the clamped ends, so the 256 levels
  // resolve the soft tissues (muscle, liver and kidney lie 10-30 HU apart).
  std::vector<ClassModel> m(models);
  std::sort(m.begin(), m.end(), [](const ClassModel& a, const ClassModel& b) { return a.mean < b.mean; });
  const std::size_t drop = m.size() >= 4 ? 1 : 0;
  double lo = m[drop].mean, hi = m[m.size() - 1 - drop].mean, sd = 0;
  for (std::size_t i = drop; i + drop < m.size(); ++i) sd = std::max(sd, m[i].sd);
  const double pad = std::max(2 * sd, 0.1 * (hi - lo)) + 1e-3;
  // Rounded outwards to a grid of 1/8 of the span, so that a click moving a class mean a little
  // keeps the cached partition.
  const double grid = std::max((hi - lo + 2 * pad) / 8, 1e-3);
  return {float(std::floor((lo - pad) / grid) * grid), float(std::ceil((hi + pad) / grid) * grid)};
}
}  // namespace

ClassificationResult Classification::run() {
  if (marks_.empty()) throw Error("classification: there are no marks yet (mark at least two regions)");
  if (!(params_.coarse_q >= 0)) throw Error("classification: srm_coarse_q must be >= 0 (0: no coarse pass)");
  std::vector<int> marked;
  for (const auto& s : summaries_) marked.push_back(s.region);
  std::sort(marked.begin(), marked.end());
  marked.erase(std::unique(marked.begin(), marked.end()), marked.end());
  if (marked.size() < 2)
    throw Error("classification: all marks name region " + std::to_string(marked[0]) +
                "; mark at least two regions");

  if (!(params_.visible_share > 0 && params_.visible_share <= 1))
    throw Error("classification: visible_share must lie in (0, 1]");
  if (!(params_.brush_tolerance >= 0)) throw Error("classification: brush_tolerance must be >= 0");
  if (!(params_.partition_q > 0)) throw Error("classification: partition_q must be positive");
  if (!(params_.context_q >= 0)) throw Error("classification: context_q must be >= 0 (0: no context)");
  ClassificationResult res = params_.method == ClassificationMethod::RegionGraph ? run_region_graph()
                                                                                   : run_seeded_merging();
  for (auto l : res.labels)
    if (l) ++res.voxels_per_region[l];
    else ++res.unclassified_voxels;
  return res;
}

ClassificationResult Classification::run_region_graph() {
  ClassificationResult res;
  // One column per marked region, and its class model: the weighted median and spread (1.4826
  // times the weighted median absolute deviation) of the values its clicks show. Robust: a few
  // samples of the neighbouring tissue under a brush (or gas in a bowel region) leave it alone.
  std::vector<int> columns;
  for (const auto& s : summaries_) columns.push_back(s.region);
  std::sort(columns.begin(), columns.end());
  columns.erase(std::unique(columns.begin(), columns.end()), columns.end());
  std::vector<int> column_of(marks_.size());
  std::vector<std::vector<std::pair<double, double>>> seen(columns.size());  // value, weight
  for (std::size_t m = 0; m < marks_.size(); ++m) {
    const int col = column_of[m] =
        int(std::lower_bound(columns.begin(), columns.end(), summaries_[m].region) - columns.begin());
    for (const auto& [voxel, weight] : marks_[m].visible)
      if (const double x = volume_->values[voxel]; std::isfinite(x) && weight > 0) seen[col].emplace_back(x, weight);
  }
  auto weighted_median = [](std::vector<std::pair<double, double>>& xs) {
    std::sort(xs.begin(), xs.end());
    double total = 0, acc = 0;
    for (const auto& x : xs) total += x.second;
    for (const auto& x : xs)
      if ((acc += x.second) >= 0.5 * total) return x.first;
    return xs.back().first;
  };
  std::vector<ClassModel> models(columns.size());
  for (std::size_t c = 0; c < columns.size(); ++c) {
    if (seen[c].empty())
      throw Error("classification: the marks of region " + std::to_string(columns[c]) +
                  " see nothing under their transfer function; mark where the tissue shows");
    models[c].mean = weighted_median(seen[c]);
    for (auto& x : seen[c]) x.first = std::abs(x.first - models[c].mean);
    models[c].sd = 1.4826 * weighted_median(seen[c]);
  }

  auto t0 = std::chrono::steady_clock::now();
  res.value_range = params_.value_range ? *params_.value_range : partition_range(models);
  const RegionMerging& rm = merging(res.value_range);
  res.seconds_channels = seconds_since(t0);
  t0 = std::chrono::steady_clock::now();
  if (!graph_ || graph_q_ != params_.partition_q || graph_context_q_ != params_.context_q) {
    RegionMergingParams mp = params_.merging;
    mp.q = params_.partition_q;
    auto [map, count] = rm.partition(mp);
    graph_ = std::make_unique<RegionGraph>(region_graph(*volume_, std::move(map), count));
    if (params_.context_q > 0) merge_coarse(*graph_, params_.context_q, res.value_range);
    graph_q_ = params_.partition_q;
    graph_context_q_ = params_.context_q;
  }
  res.seconds_merging = seconds_since(t0);
  res.srm_regions = graph_->regions();

  std::vector<RegionVote> votes;
  std::map<int, std::vector<std::int32_t>> voted;
  for (std::size_t m = 0; m < marks_.size(); ++m)
    for (const auto& [voxel, weight] : marks_[m].visible) {
      const std::int32_t r = graph_->region[voxel];
      if (r < 0) continue;
      votes.push_back({r, column_of[m], weight});
      voted[summaries_[m].region].push_back(r);
      ++res.labeled_per_region[summaries_[m].region];
    }
  res.labeled_points = votes.size();
  // The random walk's class models from the voted regions' means: a ray's heaviest samples
  // under a surface ramp are partial-volume voxels at the surface (a skin click's samples lie
  // between air and skin), the regions they fall in hold the tissue itself. The spread stays at
  // least the samples' own: a class whose votes fall in one or two regions would get a spread
  // near 0 (a liver clicked once is one region), far narrower than the tissue's values, and the
  // next click of that class widened it and moved the boundaries (the worst user's liver after
  // the corrections: 0.24 -> 0.74 on example_ct_sm where its references label, 0.29 -> 0.68 on
  // example_ct).
  std::vector<double> sample_sd;
  for (const auto& mo : models) sample_sd.push_back(mo.sd);
  for (auto& xs : seen) xs.clear();
  for (const RegionVote& v : votes) seen[v.column].emplace_back(graph_->mean[v.region], v.weight);
  for (std::size_t c = 0; c < columns.size(); ++c) {
    if (seen[c].empty()) continue;  // its samples all fell on NaN voxels: the sample model stays
    models[c].mean = weighted_median(seen[c]);
    for (auto& x : seen[c]) x.first = std::abs(x.first - models[c].mean);
    models[c].sd = std::max(1.4826 * weighted_median(seen[c]), sample_sd[c]);
  }
  for (std::size_t c = 0; c < columns.size(); ++c) res.class_models[columns[c]] = {models[c].mean, models[c].sd};
  for (auto& [id, rs] : voted) {
    std::sort(rs.begin(), rs.end());
    res.seeds_per_region[id] = std::size_t(std::unique(rs.begin(), rs.end()) - rs.begin());
  }

  // Context: a click's votes spread, as a prior weight, over the coarser region they fall in
  // (a liver clicked once is one coarse region, many fine ones). A coarse region without votes,
  // or with votes of several classes (fat on both sides of a thin muscle wall, one connected
  // region at the coarse scale), weighs every class alike: there the walk decides.
  std::vector<double> context;
  if (graph_->coarse_regions) {
    const std::size_t m = columns.size();
    std::vector<double> cv(graph_->coarse_regions * m, 0.0);
    for (const RegionVote& v : votes) cv[std::size_t(graph_->coarse[v.region]) * m + v.column] += v.weight;
    context.assign(graph_->regions() * m, 1.0);
    constexpr double eps = 0.05;  // the weight left to a class without votes there
    for (std::size_t r = 0; r < graph_->regions(); ++r) {
      const double* c = &cv[std::size_t(graph_->coarse[r]) * m];
      double total = 0, top = 0;
      for (std::size_t k = 0; k < m; ++k) total += c[k], top = std::max(top, c[k]);
      if (total > 0 && top >= 0.9 * total)
        for (std::size_t k = 0; k < m; ++k) context[r * m + k] = (c[k] + eps * total) / total;
    }
  }
  t0 = std::chrono::steady_clock::now();
  const RandomWalkResult walk = random_walk(*graph_, votes, models, context, params_.random_walk);
  res.seconds_harmonic = seconds_since(t0);
  res.boundary_regions = walk.boundary_regions;
  const std::size_t n = volume_->voxel_count();
  res.labels.resize(n);
  res.confidence.resize(n);
  std::vector<std::uint8_t> region_label(graph_->regions()), region_conf(graph_->regions());
  for (std::size_t r = 0; r < graph_->regions(); ++r) {
    region_label[r] = walk.winner[r] >= 0 ? std::uint8_t(columns[walk.winner[r]]) : 0;
    region_conf[r] = std::uint8_t(std::lround(255.0f * walk.probability[r]));
  }
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, std::size_t(1) << 16), [&](const auto& b) {
    for (std::size_t i = b.begin(); i < b.end(); ++i) {
      const std::int32_t r = graph_->region[i];
      res.labels[i] = r >= 0 ? region_label[r] : 0;
      res.confidence[i] = r >= 0 ? region_conf[r] : 0;
    }
  });
  return res;
}

ClassificationResult Classification::run_seeded_merging() {
  ClassificationResult res;
  // Labeled points: observed colours. Unlabeled points: (voxel, transfer function) pairs,
  // each with its colour under that transfer function.
  std::vector<int> ids;
  std::vector<std::pair<std::int64_t, int>> unl;
  for (std::size_t m = 0; m < marks_.size(); ++m) {
    for (std::size_t i = 0; i < marks_[m].observed.size(); ++i) ids.push_back(summaries_[m].region);
    for (auto v : marks_[m].voxels) unl.emplace_back(v, marks_[m].tf);
    res.labeled_per_region[summaries_[m].region] += marks_[m].observed.size();
  }
  std::sort(unl.begin(), unl.end());
  unl.erase(std::unique(unl.begin(), unl.end()), unl.end());
  Eigen::MatrixXd XL(ids.size(), 3), XU(unl.size(), 3);
  std::size_t row = 0;
  for (const auto& mk : marks_)
    for (const auto& c : mk.observed) XL.row(row++) << c[0], c[1], c[2];
  for (std::size_t j = 0; j < unl.size(); ++j) {
    const RGBA c = tfs_[unl[j].second].evaluate(volume_->values[unl[j].first]);
    XU.row(j) << c[0], c[1], c[2];
  }
  res.labeled_points = ids.size();
  res.unlabeled_points = unl.size();

  auto t0 = std::chrono::steady_clock::now();
  const HarmonicResult h = harmonic_classify(XL, ids, XU, params_.harmonic);
  res.seconds_harmonic = seconds_since(t0);
  res.dense_graph = h.dense;
  res.graph_edges = h.edges;
  // Seeds: one per voxel; where transfer functions disagree the more confident one wins.
  std::vector<std::pair<std::int64_t, std::pair<float, int>>> cand;
  for (std::size_t j = 0; j < unl.size(); ++j) {
    if (!h.reached[j]) ++res.unreached_points;
    if (h.labels[j]) cand.push_back({unl[j].first, {h.confidence[j], h.labels[j]}});
  }
  std::sort(cand.begin(), cand.end(), [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first < b.first : a.second.first > b.second.first;
  });
  for (std::size_t i = 0; i < cand.size(); ++i)
    if (i == 0 || cand[i].first != cand[i - 1].first) {
      res.seeds.push_back({cand[i].first, cand[i].second.second});
      ++res.seeds_per_region[cand[i].second.second];
    }

  t0 = std::chrono::steady_clock::now();
  res.value_range = value_range();
  merging(res.value_range);
  res.seconds_channels = seconds_since(t0);
  t0 = std::chrono::steady_clock::now();
  RegionMergingParams fine = params_.merging;
  if (params_.coarse_q > 0) fine.fill_unseeded = false;
  RegionMergingResult srm = merging_->run(res.seeds, fine);
  if (params_.coarse_q > 0) {
    RegionMergingParams coarse = params_.merging;
    coarse.q = params_.coarse_q;
    srm = merging_->run_from_labels(std::move(srm.labels), coarse);
  }
  res.seconds_merging = seconds_since(t0);
  res.srm_regions = srm.regions;
  res.labels = std::move(srm.labels);
  res.confidence.resize(res.labels.size());
  for (std::size_t i = 0; i < res.labels.size(); ++i) res.confidence[i] = res.labels[i] ? 255 : 0;
  return res;
}

}  // namespace sinew
