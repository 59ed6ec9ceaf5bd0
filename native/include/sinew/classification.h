#pragma once
// The incremental classification of paper section 4: marks (rays with a region id, each
// under the transfer function it was made with) accumulate and a run classifies with all of
// them, by one of two methods:
// - region graph (the default, issue 11): each brush ray labels the samples that carry what
//   the viewer sees (visible_samples); the regions of an unseeded region merging of the volume
//   that those samples fall in vote for the mark's region, and a random walk over the region
//   adjacency graph (region_graph.h) gives every region class probabilities. Every voxel ends
//   with a region and a confidence (the winning probability).
// - seeded merging (the paper's): the harmonic classifier in RGB space classifies the
//   unlabeled points, which seed statistical region merging; unseeded regions stay 0.
#include <sinew/harmonic.h>
#include <sinew/ray_sampling.h>
#include <sinew/region_graph.h>
#include <sinew/region_merging.h>
#include <sinew/transfer_function.h>
#include <sinew/volume.h>

#include <map>
#include <memory>
#include <optional>
#include <vector>

namespace sinew {

enum class ClassificationMethod { RegionGraph, SeededMerging };

struct ClassificationParams {
  ClassificationMethod method = ClassificationMethod::RegionGraph;
  RaySamplingParams sampling;
  HarmonicParams harmonic;
  RegionMergingParams merging;  // seeded merging; its q also cuts the region graph's partition
  RandomWalkParams random_walk;
  // Region graph: a ray labels its heaviest samples carrying this share of its composite.
  float visible_share = 0.5f;
  // Region graph: a brush ray labels only when its composited colour lies within this RGB
  // distance of the clicked pixel's (the brush's edge over another tissue labels nothing).
  float brush_tolerance = 0.1f;
  // Region graph: Q of the unseeded merging that cuts the volume into the graph's regions.
  // 2,048 measured best on the TotalSegmentator CTs with simulated users
  // (tests/bench/simulated_users.py; 1,024 merges thin muscle into fat, 8,192 fragments).
  double partition_q = 2048;
  // Region graph: Q of a coarser merging of the graph's regions (merge_coarse) whose regions
  // carry a click's votes, as a prior, to the whole coarse region (0: none). 512-2048 measured
  // alike on the simulated users; merging the graph, not the voxels, keeps the peak memory at
  // the partition's.
  double context_q = 1024;
  float min_observed_alpha = 0.05f;  // a ray seeing less gives no labeled point
  // A click's bundle of rays: every pixel centre within this radius (DESIGN 4: "a few
  // pixels"). The caller casts the rays (brush_rays or the host's view); kept here so that
  // every front end shares one default.
  double brush_radius_px = 3.0;
  // Range quantised to the 256 SRM levels; unset: the window of the first transfer function
  // (seeded merging), the span of the clicked soft tissues (region graph, partition_range).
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
  // Per voxel: 255 x the winning class probability (region graph); seeded merging: 255 where
  // labeled, 0 where not.
  VoxelVector<std::uint8_t> confidence;
  std::vector<Seed> seeds;           // the classified unlabeled points
  std::size_t labeled_points = 0, unlabeled_points = 0;
  std::map<int, std::size_t> labeled_per_region, seeds_per_region, voxels_per_region;
  std::size_t unclassified_voxels = 0, unreached_points = 0, graph_edges = 0;
  bool dense_graph = false;
  std::size_t srm_regions = 0;       // regions of the merging (region graph: of the partition)
  std::size_t boundary_regions = 0;  // region graph: partition regions fixed by clicks
  std::array<float, 2> value_range{0, 0};  // quantised to the 256 merging levels
  // Region graph: per region id the class model the walk used (centre, spread of the values).
  std::map<int, std::array<double, 2>> class_models;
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
  // Forgets the marks and transfer functions; the merging channels and the region graph stay
  // cached, so a front end that re-adds all its marks after each click re-classifies without
  // cutting the volume again.
  void clear_marks();
  ClassificationParams& params() { return params_; }
  const Volume& volume() const { return *volume_; }

  // Classifies with all marks so far. Throws without marks or with marks of one region.
  ClassificationResult run();

 private:
  struct MarkPoints {
    std::vector<std::array<float, 3>> observed;  // labeled points
    std::vector<std::int64_t> voxels;            // unlabeled points (deduplicated)
    std::vector<std::pair<std::int64_t, float>> visible;  // what the viewer sees: voxel, weight
    int tf;
  };
  ClassificationResult run_seeded_merging();
  ClassificationResult run_region_graph();
  std::array<float, 2> value_range() const;
  const RegionMerging& merging(std::array<float, 2> range);
  std::shared_ptr<const Volume> volume_;
  std::vector<int> regions_;
  ClassificationParams params_;
  std::vector<TransferFunction> tfs_;
  std::vector<MarkPoints> marks_;
  std::vector<MarkSummary> summaries_;
  std::unique_ptr<RegionMerging> merging_;  // channels cached across runs
  std::unique_ptr<RegionGraph> graph_;      // the partition and its graph, cached across runs
  double graph_q_ = 0, graph_context_q_ = 0;
};

}  // namespace sinew
