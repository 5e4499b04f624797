#include "pooling/integral_pooling.h"

#include <algorithm>
#include <map>

namespace scenepose {

SparseCounts DirectPool(const std::vector<PoolingPoint>& points, const PoolWindow& w) {
  std::map<int32_t, uint32_t> acc;
  for (const auto& p : points) {
    if (p.u < w.u0 || p.u > w.u1 || p.v < w.v0 || p.v > w.v1) continue;
    for (int k = 0; k < p.num_cells; ++k) ++acc[p.cells[k]];
  }
  return SparseCounts(acc.begin(), acc.end());
}

SparseIntegralImages SparseIntegralImages::Build(
    const std::vector<PoolingPoint>& points, int width, int height, int max_half, int tile) {
  SparseIntegralImages s;
  s.width_ = std::max(0, width);
  s.height_ = std::max(0, height);
  s.tile_ = std::max(1, tile);
  s.max_half_ = std::max(0, max_half);
  s.tiles_x_ = (s.width_ + s.tile_ - 1) / s.tile_;
  s.tiles_y_ = (s.height_ + s.tile_ - 1) / s.tile_;
  // (cell, point) pairs grouped by cell.
  std::vector<std::pair<int32_t, int32_t>> pairs;
  size_t inside = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    const auto& p = points[i];
    if (p.u < 0 || p.v < 0 || p.u >= s.width_ || p.v >= s.height_) continue;
    ++inside;
    for (int k = 0; k < p.num_cells; ++k) pairs.emplace_back(p.cells[k], static_cast<int32_t>(i));
  }
  std::sort(pairs.begin(), pairs.end());
  s.wide_ = inside >= 65536;
  size_t total = 0;
  for (size_t a = 0; a < pairs.size();) {
    size_t b = a;
    Cell c;
    c.id = pairs[a].first;
    int u0 = s.width_, v0 = s.height_, u1 = -1, v1 = -1;
    for (; b < pairs.size() && pairs[b].first == c.id; ++b) {
      const auto& p = points[pairs[b].second];
      u0 = std::min(u0, p.u), v0 = std::min(v0, p.v), u1 = std::max(u1, p.u),
      v1 = std::max(v1, p.v);
    }
    c.u0 = int16_t(u0), c.v0 = int16_t(v0), c.u1 = int16_t(u1), c.v1 = int16_t(v1);
    c.offset = static_cast<uint32_t>(total);
    const int w = u1 - u0 + 1, h = v1 - v0 + 1;
    total += size_t(w) * h;
    std::vector<uint32_t> grid(size_t(w) * h, 0);
    for (size_t k = a; k < b; ++k) {
      const auto& p = points[pairs[k].second];
      ++grid[size_t(p.v - v0) * w + (p.u - u0)];
    }
    // Eq. (4): I(u, v) = number of the cell's points with u_i <= u and v_i <= v.
    for (int v = 0; v < h; ++v) {
      uint32_t row = 0;
      for (int u = 0; u < w; ++u) {
        row += grid[size_t(v) * w + u];
        grid[size_t(v) * w + u] = row + (v > 0 ? grid[size_t(v - 1) * w + u] : 0);
      }
    }
    if (s.wide_) {
      s.data32_.insert(s.data32_.end(), grid.begin(), grid.end());
    } else {
      for (uint32_t g : grid) s.data16_.push_back(static_cast<uint16_t>(g));
    }
    s.cells_.push_back(c);
    a = b;
  }
  // Candidate cells per tile: those whose box, grown by max_half, meets the tile.
  std::vector<std::vector<uint32_t>> lists(size_t(s.tiles_x_) * s.tiles_y_);
  for (uint32_t ci = 0; ci < s.cells_.size(); ++ci) {
    const Cell& c = s.cells_[ci];
    const int tx0 = std::max(0, (c.u0 - s.max_half_) / s.tile_),
              tx1 = std::min(s.tiles_x_ - 1, (c.u1 + s.max_half_) / s.tile_);
    const int ty0 = std::max(0, (c.v0 - s.max_half_) / s.tile_),
              ty1 = std::min(s.tiles_y_ - 1, (c.v1 + s.max_half_) / s.tile_);
    for (int ty = ty0; ty <= ty1; ++ty)
      for (int tx = tx0; tx <= tx1; ++tx) lists[size_t(ty) * s.tiles_x_ + tx].push_back(ci);
  }
  s.tile_start_.assign(lists.size() + 1, 0);
  for (size_t t = 0; t < lists.size(); ++t)
    s.tile_start_[t + 1] = s.tile_start_[t] + uint32_t(lists[t].size());
  s.tile_cells_.reserve(s.tile_start_.back());
  for (const auto& l : lists) s.tile_cells_.insert(s.tile_cells_.end(), l.begin(), l.end());
  return s;
}

uint32_t SparseIntegralImages::At(const Cell& c, int u, int v) const {
  if (u < c.u0 || v < c.v0) return 0;
  u = std::min<int>(u, c.u1);
  v = std::min<int>(v, c.v1);
  const size_t i = c.offset + size_t(v - c.v0) * (c.u1 - c.u0 + 1) + (u - c.u0);
  return wide_ ? data32_[i] : data16_[i];
}

void SparseIntegralImages::Pool(const PoolWindow& w_in, SparseCounts* out) const {
  out->clear();
  PoolWindow w = w_in;
  w.u0 = std::max(w.u0, 0), w.v0 = std::max(w.v0, 0);
  w.u1 = std::min(w.u1, width_ - 1), w.v1 = std::min(w.v1, height_ - 1);
  if (w.u0 > w.u1 || w.v0 > w.v1) return;
  auto visit = [&](uint32_t ci) {
    const Cell& c = cells_[ci];
    if (c.u1 < w.u0 || c.u0 > w.u1 || c.v1 < w.v0 || c.v0 > w.v1) return;
    // Eq. (5): four lookups.
    const uint32_t n = At(c, w.u1, w.v1) - At(c, w.u0 - 1, w.v1) - At(c, w.u1, w.v0 - 1) +
                       At(c, w.u0 - 1, w.v0 - 1);
    if (n > 0) out->emplace_back(c.id, n);
  };
  const int cu = (w.u0 + w.u1) / 2, cv = (w.v0 + w.v1) / 2;
  const bool fits = cu - w.u0 <= max_half_ && w.u1 - cu <= max_half_ && cv - w.v0 <= max_half_ &&
                    w.v1 - cv <= max_half_;
  if (!fits) {
    for (uint32_t ci = 0; ci < cells_.size(); ++ci) visit(ci);
    return;
  }
  // The centre's tile lists every cell whose box comes within max_half of it; the window
  // lies within max_half of its centre, so no cell that meets the window is missed.
  const size_t t = size_t(cv / tile_) * tiles_x_ + cu / tile_;
  for (uint32_t k = tile_start_[t]; k < tile_start_[t + 1]; ++k) visit(tile_cells_[k]);
}

size_t SparseIntegralImages::memory_bytes() const {
  return cells_.size() * sizeof(Cell) + data16_.size() * 2 + data32_.size() * 4 +
         (tile_start_.size() + tile_cells_.size()) * 4;
}

}  // namespace scenepose
