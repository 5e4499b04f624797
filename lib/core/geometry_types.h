// Point sets and meshes in lib units (metres).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include "core/image.h"

namespace scenepose {

using Vec3f = Eigen::Vector3f;

/// Points with unit normals (and optional colours), all arrays the same length or empty.
struct OrientedPoints {
  std::vector<Vec3f> points;   ///< metres
  std::vector<Vec3f> normals;  ///< unit length; empty when unknown
  std::vector<Rgb8> colors;    ///< empty when unknown

  size_t size() const { return points.size(); }
  bool empty() const { return points.empty(); }
  bool has_normals() const { return !normals.empty() && normals.size() == points.size(); }
  bool has_colors() const { return !colors.empty() && colors.size() == points.size(); }
};

/// A triangle mesh with optional per-vertex normals and colours.
struct Mesh {
  std::vector<Vec3f> vertices;                    ///< metres
  std::vector<Vec3f> normals;                     ///< per vertex, or empty
  std::vector<Rgb8> colors;                       ///< per vertex, or empty
  std::vector<std::array<int32_t, 3>> triangles;  ///< counter-clockwise seen from outside
  /// Per-vertex texture coordinates into `texture` (OpenGL's convention: u to the right, v up
  /// from the image's bottom row; see SampleTexture), or empty.
  std::vector<Eigen::Vector2f> uvs;
  std::shared_ptr<const ColorImage> texture;  ///< the diffuse texture, or null

  bool has_colors() const { return !colors.empty() && colors.size() == vertices.size(); }
  bool has_texture() const {
    return texture != nullptr && !texture->empty() && !uvs.empty() && uvs.size() == vertices.size();
  }
  /// Appends `other` (indices shifted); colours are kept only if both have them, texture
  /// coordinates only if both sample the same texture.
  void Append(const Mesh& other);
  void Transform(const Eigen::Isometry3f& T);
  /// With a texture: each vertex's colour sampled at its uv (for what reads colours per point,
  /// such as surface samples and PLY readers that ignore textures).
  void BakeTextureColors();
};

/// Bilinear sample of `texture` at OpenGL texture coordinates (u right, v up from the bottom
/// row; repeated outside [0, 1], edge texels clamped inside), colour 0..255; black when empty.
Eigen::Vector3f SampleTexture(const ColorImage& texture, const Eigen::Vector2f& uv);

/// Axis-aligned box.
struct Box3 {
  Eigen::Vector3f min = Eigen::Vector3f::Constant(std::numeric_limits<float>::max());
  Eigen::Vector3f max = Eigen::Vector3f::Constant(std::numeric_limits<float>::lowest());
  void Extend(const Vec3f& p) {
    min = min.cwiseMin(p);
    max = max.cwiseMax(p);
  }
  bool Contains(const Vec3f& p) const {
    return (p.array() >= min.array()).all() && (p.array() <= max.array()).all();
  }
  Eigen::Vector3f Extent() const { return max - min; }
};

Box3 BoundingBox(const std::vector<Vec3f>& points);

/// floor(v) as an int clamped to [lo, hi] (NaN gives lo). A float-to-int cast of a value out
/// of the int's range is undefined behaviour, and a request can send any coordinates.
inline int FloorClamped(double v, int lo, int hi) {
  if (!(v >= lo)) return lo;
  if (v >= hi) return hi;
  return static_cast<int>(std::floor(v));
}
/// ceil(v) as an int clamped to [lo, hi] (NaN gives hi).
inline int CeilClamped(double v, int lo, int hi) { return -FloorClamped(-v, -hi, -lo); }
/// A grid coordinate floor(v), clamped to the +-2^20 that CellKey holds.
inline int GridCoord(double v) { return FloorClamped(v, -(1 << 20), (1 << 20) - 1); }

/// A hash key of an integer grid cell (each coordinate within +-2^20), for cell maps.
inline uint64_t CellKey(const Eigen::Vector3i& c) {
  return (static_cast<uint64_t>(c.x() + (1 << 20)) << 42) |
         (static_cast<uint64_t>(c.y() + (1 << 20)) << 21) |
         static_cast<uint64_t>(c.z() + (1 << 20));
}
/// The grid cell of edge 1 / `inv_cell` holding p.
inline Eigen::Vector3i CellOf(const Vec3f& p, float inv_cell) {
  return Eigen::Vector3i(GridCoord(p.x() * inv_cell), GridCoord(p.y() * inv_cell),
                         GridCoord(p.z() * inv_cell));
}
/// Largest distance between two points (exact for <= 4000 points, else over the convex
/// extremes of a subsample; error below 1 % for the project's models). Metres.
double Diameter(const std::vector<Vec3f>& points);

/// An even subsample of at most `n` of the points (every one when there are fewer), keeping
/// their normals and colours.
OrientedPoints EvenSubsample(const OrientedPoints& pts, int n);

}  // namespace scenepose
