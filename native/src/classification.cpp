#include <sinew/classification.h>
#include <sinew/error.h>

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
  for (const Ray& ray : rays) {
    const RayResult r = sample_ray(*volume_, tf, ray, params_.sampling);
    if (!r.hit) continue;
    ++sum.rays_hit;
    if (r.observed[3] >= params_.min_observed_alpha) pts.observed.push_back({r.observed[0], r.observed[1], r.observed[2]});
    for (int i : r.representatives) pts.voxels.push_back(r.samples[i].voxel);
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
  const std::array<float, 2> range =
      params_.value_range ? *params_.value_range : std::array<float, 2>{tfs_[0].window_low(), tfs_[0].window_high()};
  if (!merging_ || merging_->value_range() != range)
    merging_ = std::make_unique<RegionMerging>(*volume_, range[0], range[1]);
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
  for (auto l : res.labels)
    if (l) ++res.voxels_per_region[l];
    else ++res.unclassified_voxels;
  return res;
}

}  // namespace sinew
