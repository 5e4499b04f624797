// Sum pooling of hard-coded local features over image windows (ISRR'15 Sec. 3.1.2).
//
// Each point of the scene projects to a pixel (u, v) of the integral-image grid (1/5 of the
// frame) and adds one to a few cells (pooling region r, code c): with 4 LAB levels and two
// CSHOT codes (colour, shape) that is 8 of the 100 x 400 = 40,000 cells. Eq. (4) builds one
// integral image per cell; Eq. (5) reads a window's count of a cell with four lookups.
//
// Dense float integral images for every cell would need 40,000 x 129 x 97 x 4 B = 2 GB. Here
// only occupied cells get one, stored over the cell's own bounding box (outside it the
// integral is 0 below/left and constant above/right), with 16-bit counts when the frame has
// fewer than 65,536 points. A window visits only the cells whose box can reach it, listed per
// tile of the grid.
#pragma once

#include <array>
#include <cstdint>
#include <utility>
#include <vector>

#include "pooling/lab_pooling.h"

namespace scenepose {

struct PoolingPoint {
  int u = 0, v = 0;                                ///< integral-image pixel
  int num_cells = 0;                               ///< valid entries of `cells`
  std::array<int32_t, 2 * kMaxLabLevels> cells{};  ///< region * codes_per_region + code
};

/// Inclusive pixel rectangle of the integral-image grid.
struct PoolWindow {
  int u0 = 0, v0 = 0, u1 = -1, v1 = -1;
};

/// (cell, count) pairs sorted by cell, counts > 0.
using SparseCounts = std::vector<std::pair<int32_t, uint32_t>>;

/// Reference pooling: every point inside `w` adds its cells (what Eq. 3 says directly).
SparseCounts DirectPool(const std::vector<PoolingPoint>& points, const PoolWindow& w);

class SparseIntegralImages {
 public:
  /// `max_half` bounds the half-size of the windows Pool() will be asked for (larger windows
  /// are still exact, only slower). Points outside width x height are ignored.
  static SparseIntegralImages Build(
      const std::vector<PoolingPoint>& points, int width, int height, int max_half, int tile = 8);

  /// The window's counts, read from the integral images (Eq. 5): equal to DirectPool.
  void Pool(const PoolWindow& w, SparseCounts* out) const;

  int width() const { return width_; }
  int height() const { return height_; }
  int occupied_cells() const { return static_cast<int>(cells_.size()); }
  size_t memory_bytes() const;

 private:
  struct Cell {
    int32_t id = 0;
    int16_t u0 = 0, v0 = 0, u1 = 0, v1 = 0;
    uint32_t offset = 0;  ///< into data16_ / data32_
  };
  uint32_t At(const Cell& c, int u, int v) const;  // integral value I(u, v) of the cell

  int width_ = 0, height_ = 0, tile_ = 8, tiles_x_ = 0, tiles_y_ = 0, max_half_ = 0;
  bool wide_ = false;
  std::vector<Cell> cells_;  ///< sorted by id
  std::vector<uint16_t> data16_;
  std::vector<uint32_t> data32_;
  std::vector<uint32_t> tile_start_, tile_cells_;  ///< per tile, the candidate cells (CSR)
};

}  // namespace scenepose
