#include "core/geometry_types.h"

#include <algorithm>

namespace scenepose {

void Mesh::Append(const Mesh& other) {
  const bool keep_colors = (vertices.empty() || has_colors()) && other.has_colors();
  const bool keep_normals = (vertices.empty() || normals.size() == vertices.size()) &&
                            other.normals.size() == other.vertices.size() && !other.normals.empty();
  const bool keep_uvs =
      (vertices.empty() || (has_texture() && texture == other.texture)) && other.has_texture();
  const int32_t offset = static_cast<int32_t>(vertices.size());
  vertices.insert(vertices.end(), other.vertices.begin(), other.vertices.end());
  if (keep_uvs) {
    uvs.insert(uvs.end(), other.uvs.begin(), other.uvs.end());
    texture = other.texture;
  } else {
    uvs.clear();
    texture = nullptr;
  }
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

Eigen::Vector3f SampleTexture(const ColorImage& tex, const Eigen::Vector2f& uv) {
  if (!uv.allFinite() || tex.empty()) return Eigen::Vector3f::Zero();
  // Coordinates outside [0, 1] repeat (tiled textures); inside, the edge texels are clamped
  // (an atlas's charts do not bleed into the opposite border).
  auto wrap = [](float t) { return t >= 0.0f && t <= 1.0f ? t : t - std::floor(t); };
  const float x = wrap(uv.x()) * tex.width - 0.5f;
  const float y = (1.0f - wrap(uv.y())) * tex.height - 0.5f;
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  const float fx = x - x0, fy = y - y0;
  auto px = [&](int u, int v) {
    u = std::clamp(u, 0, tex.width - 1);
    v = std::clamp(v, 0, tex.height - 1);
    const Rgb8& c = tex.data[static_cast<size_t>(v) * tex.width + u];
    return Eigen::Vector3f(c.r, c.g, c.b);
  };
  return (1 - fy) * ((1 - fx) * px(x0, y0) + fx * px(x0 + 1, y0)) +
         fy * ((1 - fx) * px(x0, y0 + 1) + fx * px(x0 + 1, y0 + 1));
}

void Mesh::BakeTextureColors() {
  if (!has_texture()) return;
  colors.resize(vertices.size());
  auto q = [](float x) { return static_cast<uint8_t>(std::clamp(x + 0.5f, 0.0f, 255.0f)); };
  for (size_t i = 0; i < vertices.size(); ++i) {
    const Eigen::Vector3f c = SampleTexture(*texture, uvs[i]);
    colors[i] = Rgb8{q(c.x()), q(c.y()), q(c.z())};
  }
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
