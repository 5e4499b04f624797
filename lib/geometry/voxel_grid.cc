#include "geometry/voxel_grid.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "absl/strings/str_cat.h"

namespace scenepose {

absl::Status VoxelGridOptions::Validate() const {
  if (!std::isfinite(leaf_m) || leaf_m <= 0.0) {
    return absl::InvalidArgumentError(absl::StrCat("voxel leaf ", leaf_m, " m; expected > 0"));
  }
  return absl::OkStatus();
}

absl::StatusOr<VoxelGridResult> VoxelDownsample(const OrientedPoints& in,
                                                const VoxelGridOptions& options) {
  if (auto s = options.Validate(); !s.ok()) return s;
  const double inv = 1.0 / options.leaf_m;
  // Key every finite point by its cell; 21 bits per axis covers +-4 km at 4 mm.
  struct Item {
    uint64_t key;
    int index;
  };
  std::vector<Item> items;
  items.reserve(in.size());
  for (size_t i = 0; i < in.size(); ++i) {
    const Vec3f& p = in.points[i];
    if (!p.allFinite()) continue;
    const auto cell = [&](float x) {
      return static_cast<uint64_t>(GridCoord(static_cast<double>(x) * inv) + (1 << 20)) & 0x1FFFFF;
    };
    items.push_back({(cell(p.x()) << 42) | (cell(p.y()) << 21) | cell(p.z()), static_cast<int>(i)});
  }
  std::sort(items.begin(), items.end(), [](const Item& a, const Item& b) {
    return a.key != b.key ? a.key < b.key : a.index < b.index;
  });
  VoxelGridResult out;
  const bool normals = in.has_normals(), colors = in.has_colors();
  for (size_t b = 0; b < items.size();) {
    size_t e = b;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero(), nsum = Eigen::Vector3d::Zero(),
                    csum = Eigen::Vector3d::Zero();
    while (e < items.size() && items[e].key == items[b].key) {
      const int i = items[e].index;
      sum += in.points[i].cast<double>();
      if (normals) nsum += in.normals[i].cast<double>();
      if (colors) csum += Eigen::Vector3d(in.colors[i].r, in.colors[i].g, in.colors[i].b);
      ++e;
    }
    const double n = static_cast<double>(e - b);
    const Vec3f centroid = (sum / n).cast<float>();
    int rep = items[b].index;
    float best = std::numeric_limits<float>::max();
    for (size_t k = b; k < e; ++k) {
      const float d = (in.points[items[k].index] - centroid).squaredNorm();
      if (d < best) {
        best = d;
        rep = items[k].index;
      }
    }
    out.cloud.points.push_back(centroid);
    if (normals) {
      const double len = nsum.norm();
      out.cloud.normals.push_back(len > 1e-9 ? Vec3f((nsum / len).cast<float>()) : in.normals[rep]);
    }
    if (colors) {
      const Eigen::Vector3d c = csum / n;
      out.cloud.colors.push_back(Rgb8{static_cast<uint8_t>(std::lround(c.x())),
                                      static_cast<uint8_t>(std::lround(c.y())),
                                      static_cast<uint8_t>(std::lround(c.z()))});
    }
    out.representative.push_back(rep);
    b = e;
  }
  return out;
}

}  // namespace scenepose
