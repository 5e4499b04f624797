#include "segmentation/region_hierarchy.h"

#include <algorithm>
#include <unordered_set>

#include "absl/strings/str_cat.h"

namespace scenepose {
namespace {

struct RegionHash {
  size_t operator()(const Region& r) const {
    uint64_t h = 1469598103934665603ull;  // FNV-1a over the ids
    for (int v : r) {
      h ^= static_cast<uint64_t>(v) + 0x9e3779b97f4a7c15ull;
      h *= 1099511628211ull;
    }
    return static_cast<size_t>(h);
  }
};

}  // namespace

absl::StatusOr<SupervoxelGraph> SupervoxelGraph::FromEdges(
    int n, const std::vector<std::pair<int, int>>& edges) {
  if (n < 0) return absl::InvalidArgumentError("graph size must be >= 0");
  SupervoxelGraph g;
  g.neighbours.resize(n);
  for (const auto& [a, b] : edges) {
    if (a < 0 || b < 0 || a >= n || b >= n) {
      return absl::InvalidArgumentError(
          absl::StrCat("edge (", a, ", ", b, ") outside a graph of ", n, " vertices"));
    }
    if (a == b) continue;
    g.neighbours[a].push_back(b);
    g.neighbours[b].push_back(a);
  }
  for (auto& nb : g.neighbours) {
    std::sort(nb.begin(), nb.end());
    nb.erase(std::unique(nb.begin(), nb.end()), nb.end());
  }
  return g;
}

absl::StatusOr<std::vector<Region>> GrowRegions(const std::vector<Region>& previous,
                                                const SupervoxelGraph& g,
                                                size_t max_regions) {
  std::vector<Region> out;
  std::unordered_set<Region, RegionHash> seen;
  Region grown;
  for (const Region& r : previous) {
    for (int v : r) {
      if (v < 0 || v >= g.size())
        return absl::InvalidArgumentError(
            absl::StrCat("region holds vertex ", v, " outside the graph"));
      for (int n : g.neighbours[v]) {
        if (std::binary_search(r.begin(), r.end(), n)) continue;  // v_k already in the region
        grown = r;
        grown.insert(std::upper_bound(grown.begin(), grown.end(), n), n);
        if (!seen.insert(grown).second) continue;  // a duplicate of a region grown before
        if (max_regions > 0 && out.size() >= max_regions) {
          return absl::ResourceExhaustedError(absl::StrCat("order ", grown.size(),
                                                           " of the region hierarchy exceeds ",
                                                           max_regions, " regions"));
        }
        out.push_back(grown);
      }
    }
  }
  return out;
}

absl::StatusOr<std::vector<std::vector<Region>>> BuildHierarchy(const SupervoxelGraph& g,
                                                                int orders,
                                                                size_t max_regions) {
  if (orders < 1) return absl::InvalidArgumentError("a hierarchy needs at least order 1");
  std::vector<std::vector<Region>> h(1);
  for (int v = 0; v < g.size(); ++v) h[0].push_back({v});
  for (int k = 2; k <= orders; ++k) {
    auto next = GrowRegions(h.back(), g, max_regions);
    if (!next.ok()) return next.status();
    h.push_back(std::move(*next));
  }
  return h;
}

}  // namespace scenepose
