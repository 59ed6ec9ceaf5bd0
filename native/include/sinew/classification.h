#pragma once
// The incremental classification of paper section 4: marks (rays with a region id, each
// under the transfer function it was made with) accumulate; a run classifies the unlabeled
// points of all marks with the harmonic classifier and grows them by seeded region merging.
#include <sinew/harmonic.h>
#include <sinew/ray_sampling.h>
#include <sinew/region_merging.h>
#include <sinew/transfer_function.h>
#include <sinew/volume.h>

#include <map>
#include <memory>
#include <optional>
#include <vector>

namespace sinew {

struct ClassificationParams {
  RaySamplingParams sampling;
  HarmonicParams harmonic;
  RegionMergingParams merging;
  float min_observed_alpha = 0.05f;  // a ray seeing less gives no labeled point
  // A click's bundle of rays: every pixel centre within this radius (DESIGN 4: "a few
  // pixels"). The caller casts the rays (brush_rays or the host's view); kept here so that
  // every front end shares one default.
  double brush_radius_px = 3.0;
  // Range quantised to the 256 SRM levels; unset: the window of the first transfer function.
  std::optional<std::array<float, 2>> value_range;
  // When > 0, a second merging pass at this smaller (coarser) Q, seeded with every voxel the
  // first pass labeled: regions still unseeded join a labeled neighbour only where the SRM
  // predicate holds at the coarser scale, not by the flood of fill_unseeded (which then
  // applies to this pass only). Costs a second merging run.
  double coarse_q = 0;
};

struct MarkSummary {
  int region;
  std::size_t rays = 0, rays_hit = 0;
  std::size_t labeled_points = 0, unlabeled_points = 0;
};

struct ClassificationResult {
  VoxelVector<std::uint8_t> labels;  // per voxel, x fastest: region id or 0
  std::vector<Seed> seeds;           // the classified unlabeled points
  std::size_t labeled_points = 0, unlabeled_points = 0;
  std::map<int, std::size_t> labeled_per_region, seeds_per_region, voxels_per_region;
  std::size_t unclassified_voxels = 0, unreached_points = 0, graph_edges = 0;
  bool dense_graph = false;
  std::size_t srm_regions = 0;
  double seconds_harmonic = 0, seconds_merging = 0, seconds_channels = 0;
};

class Classification {
 public:
  // region_ids: the regions marks may name (1..255, at least two).
  Classification(std::shared_ptr<const Volume> volume, std::vector<int> region_ids,
                 ClassificationParams params = {});

  // Returns the index marks use to name this transfer function.
  int add_transfer_function(const TransferFunction& tf);
  // Samples the mark's rays now (so a re-run only re-solves). Throws sinew::Error for an
  // unknown region or transfer function, or when no ray sees anything of the volume.
  MarkSummary add_mark(int region, const std::vector<Ray>& world_rays, int transfer_function = 0);
  std::size_t mark_count() const { return marks_.size(); }
  ClassificationParams& params() { return params_; }
  const Volume& volume() const { return *volume_; }

  // Classifies with all marks so far. Throws without marks or with marks of one region.
  ClassificationResult run();

 private:
  struct MarkPoints {
    std::vector<std::array<float, 3>> observed;  // labeled points
    std::vector<std::int64_t> voxels;            // unlabeled points (deduplicated)
    int tf;
  };
  std::shared_ptr<const Volume> volume_;
  std::vector<int> regions_;
  ClassificationParams params_;
  std::vector<TransferFunction> tfs_;
  std::vector<MarkPoints> marks_;
  std::vector<MarkSummary> summaries_;
  std::unique_ptr<RegionMerging> merging_;  // channels cached across runs
};

}  // namespace sinew
