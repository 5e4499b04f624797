// The region hierarchy of ICRA'16 Sec. IV-A: supervoxels and their adjacency form a graph
// G = {V, E}; the order-k set O_k holds every connected subgraph of exactly k supervoxels.
// O_1 = V; O_k grows each region of O_(k-1) by one neighbour of one of its supervoxels at a
// time, dropping duplicates (Algorithm 1). A region is stored canonically as its sorted
// supervoxel ids, so duplicates are found by hashing that list.
#pragma once

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"

namespace scenepose {

/// Undirected graph over vertices 0..n-1: adjacency lists (symmetric, no self loops).
struct SupervoxelGraph {
  std::vector<std::vector<int>> neighbours;
  int size() const { return static_cast<int>(neighbours.size()); }
  /// From an edge list; duplicates and self loops are dropped. INVALID_ARGUMENT for ids
  /// outside [0, n).
  static absl::StatusOr<SupervoxelGraph> FromEdges(int n,
                                                   const std::vector<std::pair<int, int>>& edges);
};

using Region = std::vector<int>;  ///< sorted supervoxel ids

/// O_k from O_(k-1) (Algorithm 1), in a deterministic order. `max_regions` > 0 stops growing
/// once O_k holds that many regions (RESOURCE_EXHAUSTED then, so a caller never gets a
/// silently truncated set); 0 = no limit.
absl::StatusOr<std::vector<Region>> GrowRegions(const std::vector<Region>& previous,
                                                const SupervoxelGraph& g,
                                                size_t max_regions = 0);

/// H = {O_1, ..., O_orders}: element k-1 is O_k. Same limit per order as GrowRegions.
absl::StatusOr<std::vector<std::vector<Region>>> BuildHierarchy(const SupervoxelGraph& g,
                                                                int orders,
                                                                size_t max_regions = 0);

}  // namespace scenepose
