#include "verification/verification_object.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "geometry/voxel_grid.h"
#include "render/rasterizer.h"

namespace scenepose {
namespace {

/// The closest point of triangle abc to p as barycentric weights (Ericson, Real-Time
/// Collision Detection, 5.1.5).
Eigen::Vector3f ClosestBarycentric(const Vec3f& p, const Vec3f& a, const Vec3f& b, const Vec3f& c) {
  const Vec3f ab = b - a, ac = c - a, ap = p - a;
  const float d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {1, 0, 0};
  const Vec3f bp = p - b;
  const float d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {0, 1, 0};
  const float vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const float v = d1 / (d1 - d3);
    return {1 - v, v, 0};
  }
  const Vec3f cp = p - c;
  const float d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return {0, 0, 1};
  const float vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const float w = d2 / (d2 - d6);
    return {1 - w, 0, w};
  }
  const float va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const float w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {0, 1 - w, w};
  }
  const float denom = 1.0f / (va + vb + vc);
  const float v = vb * denom, w = vc * denom;
  return {1 - v - w, v, w};
}

/// Triangles binned by the cells their bounding boxes overlap, for nearest-triangle queries.
class TriangleGrid {
 public:
  TriangleGrid(const Mesh& m, float cell) : m_(m), inv_(1.0f / cell) {
    for (size_t t = 0; t < m.triangles.size(); ++t) {
      Box3 b;
      for (int k = 0; k < 3; ++k) b.Extend(m.vertices[m.triangles[t][k]]);
      const Eigen::Vector3i lo = Cell(b.min), hi = Cell(b.max);
      for (int x = lo.x(); x <= hi.x(); ++x)
        for (int y = lo.y(); y <= hi.y(); ++y)
          for (int z = lo.z(); z <= hi.z(); ++z)
            cells_[Key({x, y, z})].push_back(static_cast<int>(t));
    }
  }
  /// Colour at the closest point of the triangles in the 27 cells around p; false if none.
  bool ColorAt(const Vec3f& p, Rgb8* out) const {
    const Eigen::Vector3i c = Cell(p);
    float best = std::numeric_limits<float>::max();
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          auto it = cells_.find(Key(c + Eigen::Vector3i(dx, dy, dz)));
          if (it == cells_.end()) continue;
          for (int t : it->second) {
            const auto& tri = m_.triangles[t];
            const Vec3f &a = m_.vertices[tri[0]], &b = m_.vertices[tri[1]],
                        &cc = m_.vertices[tri[2]];
            const Eigen::Vector3f w = ClosestBarycentric(p, a, b, cc);
            const float d = (w.x() * a + w.y() * b + w.z() * cc - p).squaredNorm();
            if (d >= best) continue;
            best = d;
            Eigen::Vector3f col = Eigen::Vector3f::Zero();
            if (textured_) {  // the texture at the point's interpolated uv
              Eigen::Vector2f uv = Eigen::Vector2f::Zero();
              for (int k = 0; k < 3; ++k) uv += w[k] * m_.uvs[tri[k]];
              col = SampleTexture(*m_.texture, uv);
            } else {
              for (int k = 0; k < 3; ++k) {
                const Rgb8& q = m_.colors[tri[k]];
                col += w[k] * Eigen::Vector3f(q.r, q.g, q.b);
              }
            }
            *out = Rgb8{static_cast<uint8_t>(std::lround(col.x())),
                        static_cast<uint8_t>(std::lround(col.y())),
                        static_cast<uint8_t>(std::lround(col.z()))};
          }
        }
    return best < std::numeric_limits<float>::max();
  }

 private:
  Eigen::Vector3i Cell(const Vec3f& p) const { return CellOf(p, inv_); }
  static uint64_t Key(const Eigen::Vector3i& c) { return CellKey(c); }
  const Mesh& m_;
  const bool textured_ = m_.has_texture();
  float inv_;
  std::unordered_map<uint64_t, std::vector<int>> cells_;
};

}  // namespace

absl::Status VerificationObjectOptions::Validate() const {
  if (!(voxel_m > 0.0)) return absl::InvalidArgumentError("verification: voxel_m must be > 0");
  return absl::OkStatus();
}

absl::StatusOr<VerificationObject> BuildVerificationObject(int id,
                                                           const std::string& name,
                                                           const OrientedPoints& surface,
                                                           const Mesh& mesh,
                                                           const OrientedPoints& colored_points,
                                                           const VerificationObjectOptions& o) {
  SP_RETURN_IF_ERROR(o.Validate());
  if (!surface.has_normals() || surface.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("verification: object ", id, " has no surface points with normals"));
  }
  OrientedPoints plain;
  plain.points = surface.points;
  plain.normals = surface.normals;
  SP_ASSIGN_OR_RETURN(VoxelGridResult vox, VoxelDownsample(plain, {o.voxel_m}));
  VerificationObject v;
  v.id = id;
  v.name = name;
  v.points = std::move(vox.cloud);
  v.points.colors.clear();
  for (auto& n : v.points.normals) n.normalize();
  v.diameter_m = Diameter(v.points.points);
  v.extent = BoundingBox(v.points.points);
  v.spacing_m = MedianSpacing(v.points.points);
  v.splat_radius_m = 1.5 * v.spacing_m;
  if ((mesh.has_colors() || mesh.has_texture()) && !mesh.triangles.empty()) {
    const TriangleGrid grid(mesh, 0.01f);
    for (const auto& p : v.points.points) {
      Rgb8 c{128, 128, 128};
      grid.ColorAt(p, &c);
      v.points.colors.push_back(c);
    }
  } else if (colored_points.has_colors()) {
    // Nearest coloured point on a cell grid (point models: the points are the surface).
    const float cell = 0.004f;
    std::unordered_map<uint64_t, std::vector<int>> cells;
    auto key = [cell](const Vec3f& p, int dx, int dy, int dz) {
      return CellKey(Eigen::Vector3i(GridCoord(p.x() / cell) + dx, GridCoord(p.y() / cell) + dy,
                                     GridCoord(p.z() / cell) + dz));
    };
    for (size_t i = 0; i < colored_points.size(); ++i)
      cells[key(colored_points.points[i], 0, 0, 0)].push_back(static_cast<int>(i));
    for (const auto& p : v.points.points) {
      float best = std::numeric_limits<float>::max();
      Rgb8 c{128, 128, 128};
      for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dz = -1; dz <= 1; ++dz) {
            auto it = cells.find(key(p, dx, dy, dz));
            if (it == cells.end()) continue;
            for (int i : it->second) {
              const float d = (colored_points.points[i] - p).squaredNorm();
              if (d < best) best = d, c = colored_points.colors[i];
            }
          }
      v.points.colors.push_back(c);
    }
  }
  return v;
}

}  // namespace scenepose
