#include "core/geometry_types.h"

#include <algorithm>

namespace scenepose {

void Mesh::Append(const Mesh& other) {
  const bool keep_colors = (vertices.empty() || has_colors()) && other.has_colors();
  const bool keep_normals = (vertices.empty() || normals.size() == vertices.size()) &&
                            other.normals.size() == other.vertices.size() && !other.normals.empty();
  const int32_t offset = static_cast<int32_t>(vertices.size());
  vertices.insert(vertices.end(), other.vertices.begin(), other.vertices.end());
  if (keep_colors) {
    colors.insert(colors.end(), other.colors.begin(), other.colors.end());
  } else {
    colors.clear();
  }
  if (keep_normals) {
    normals.insert(normals.end(), other.normals.begin(), other.normals.end());
  } else {
    normals.clear();
  }
  for (const auto& t : other.triangles)
    triangles.push_back({t[0] + offset, t[1] + offset, t[2] + offset});
}

void Mesh::Transform(const Eigen::Isometry3f& T) {
  for (auto& v : vertices) v = T * v;
  for (auto& n : normals) n = T.linear() * n;
}

Box3 BoundingBox(const std::vector<Vec3f>& points) {
  Box3 b;
  for (const auto& p : points) b.Extend(p);
  return b;
}

double Diameter(const std::vector<Vec3f>& points) {
  constexpr size_t kExactLimit = 4000;
  std::vector<Vec3f> pts;
  if (points.size() <= kExactLimit) {
    pts = points;
  } else {
    // Points that are extreme along many directions contain the diameter's end points.
    std::vector<char> keep(points.size(), 0);
    for (int i = 0; i < 26 * 20; ++i) {
      // Deterministic directions on a sphere (Fibonacci lattice).
      const double z = 1.0 - 2.0 * (i + 0.5) / 520.0;
      const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
      const double phi = i * 2.399963229728653;
      const Vec3f d(static_cast<float>(r * std::cos(phi)), static_cast<float>(r * std::sin(phi)),
                    static_cast<float>(z));
      size_t best = 0;
      float best_v = std::numeric_limits<float>::lowest();
      for (size_t k = 0; k < points.size(); ++k) {
        const float v = points[k].dot(d);
        if (v > best_v) {
          best_v = v;
          best = k;
        }
      }
      keep[best] = 1;
    }
    for (size_t k = 0; k < points.size(); ++k)
      if (keep[k]) pts.push_back(points[k]);
  }
  double best = 0.0;
  for (size_t i = 0; i < pts.size(); ++i)
    for (size_t j = i + 1; j < pts.size(); ++j)
      best = std::max(best, static_cast<double>((pts[i] - pts[j]).squaredNorm()));
  return std::sqrt(best);
}

OrientedPoints EvenSubsample(const OrientedPoints& pts, int n) {
  if (n < 0 || pts.size() <= static_cast<size_t>(n)) return pts;
  OrientedPoints out;
  const double step = static_cast<double>(pts.size()) / n;
  for (int i = 0; i < n; ++i) {
    const size_t k = static_cast<size_t>(i * step);
    out.points.push_back(pts.points[k]);
    if (pts.has_normals()) out.normals.push_back(pts.normals[k]);
    if (pts.has_colors()) out.colors.push_back(pts.colors[k]);
  }
  return out;
}

}  // namespace scenepose
