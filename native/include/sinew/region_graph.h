#pragma once
// The random walk over the region adjacency graph (beyond the paper; issue 11). Unseeded
// statistical region merging cuts the volume into regions of homogeneous value; the regions
// are the graph's nodes, regions sharing voxel faces its edges. The regions that clicked
// samples fall in are the boundary conditions (their class shares: the clicks' votes), and every
// other region gets class probabilities from the harmonic solution on the graph (a random
// walk, Grady 2006) with a prior from class models learned from the clicked samples' values
// (Grady 2005, "multilabel random walker with priors"). So every region of the volume ends
// with a class and a probability, and the click labels only the region it falls in.
#include <sinew/memory.h>
#include <sinew/volume.h>

#include <array>
#include <cstdint>
#include <vector>

namespace sinew {

// Regions of a partition of the volume and their adjacency.
struct RegionGraph {
  VoxelVector<std::int32_t> region;  // per voxel, x fastest: region index, -1 on NaN voxels
  std::vector<std::uint32_t> size;   // voxels per region
  std::vector<double> mean;          // mean value per region (volume units)
  // Adjacency in compressed rows: region r's neighbours are neighbour[start[r] .. start[r + 1])
  // with `faces` shared voxel faces and `contrast` the mean |value difference| across them.
  std::vector<std::int64_t> start;
  std::vector<std::int32_t> neighbour;
  std::vector<std::uint32_t> faces;
  std::vector<float> contrast;
  // Per region: the region of a coarser partition it lies in (merge_coarse), the context a
  // click's vote spreads through; empty when none was made.
  std::vector<std::int32_t> coarse;
  std::size_t coarse_regions = 0;
  std::size_t regions() const { return size.size(); }
};

// The graph of a partition: `region` holds a region index per voxel (0..count-1, -1 for voxels
// that belong to none), e.g. RegionMerging::partition's.
RegionGraph region_graph(const Volume& volume, VoxelVector<std::int32_t> region, std::size_t count);

// A coarser partition of the graph's regions: statistical region merging (Nock, Nielsen 2004)
// over the graph instead of the voxels, regions visited by increasing difference of their mean
// values, quantised to 256 levels over value_range, merged while the SRM predicate at `q`
// holds. Fills graph.coarse and graph.coarse_regions; needs no per-voxel memory.
void merge_coarse(RegionGraph& graph, double q, std::array<float, 2> value_range);

struct RandomWalkParams {
  // Edge weight faces * exp(-(contrast / (beta * s))^2), s the median contrast over the graph's
  // faces (so the weights do not depend on the volume's units).
  double beta = 1.0;
  // Weight of the class models per voxel of a region, against its faces' edge weights (> 0, so
  // that a region out of reach of every click still gets a class). 0.005-0.3 measured alike.
  double prior = 0.05;
  double tolerance = 1e-5;  // relative residual of the conjugate gradient solve
};

// A clicked sample: its voxel's region takes `weight` of votes for class `column`.
struct RegionVote {
  std::int32_t region;
  int column;
  double weight;
};

// Class model: a Cauchy distribution of the values of the samples clicked for the class (centre and
// spread; the classification gives robust ones, the weighted median and scaled MAD).
struct ClassModel {
  double mean = 0, sd = 0;
};

struct RandomWalkResult {
  std::vector<int> winner;          // per region: column of the most probable class, -1: none
  std::vector<float> probability;   // per region: its probability (0 where none)
  std::size_t boundary_regions = 0; // regions fixed by votes
  int iterations = 0;
};

// Class probabilities of every region. A region with votes is a boundary node holding its
// votes times p, normalised; the others solve (L + prior n I) x = W_ub x_b + prior n p, with p
// the class models' likelihood of the region's mean times its `context` weight (regions x
// classes, row major, > 0; empty: none), normalised over the classes. Throws sinew::Error
// without votes, on a vote outside the graph or the columns, or on bad parameters.
RandomWalkResult random_walk(const RegionGraph& graph, const std::vector<RegionVote>& votes,
                             const std::vector<ClassModel>& models, const std::vector<double>& context = {},
                             const RandomWalkParams& params = {});

}  // namespace sinew
