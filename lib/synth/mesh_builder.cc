#include "synth/mesh_builder.h"

#include <cmath>

namespace scenepose {

Mesh MakeBox(const Eigen::Vector3f& size, const Eigen::Isometry3f& pose, Rgb8 color) {
  Mesh m;
  const Eigen::Vector3f h = size / 2.0f;
  // Each face: outward normal axis a with sign s; two tangent axes.
  for (int a = 0; a < 3; ++a) {
    for (int s = -1; s <= 1; s += 2) {
      const int b = (a + 1) % 3, c = (a + 2) % 3;
      Eigen::Vector3f n = Eigen::Vector3f::Zero();
      n[a] = static_cast<float>(s);
      const int base = static_cast<int>(m.vertices.size());
      const float corners[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
      for (const auto& cr : corners) {
        Eigen::Vector3f p;
        p[a] = s * h[a];
        p[b] = cr[0] * h[b];
        p[c] = cr[1] * h[c];
        m.vertices.push_back(pose * p);
        m.normals.push_back(pose.linear() * n);
        m.colors.push_back(color);
      }
      // (b, c, a) is right-handed, so corners in (b, c) order are counter-clockwise seen
      // from +a; flip for the -a face.
      if (s > 0) {
        m.triangles.push_back({base, base + 1, base + 2});
        m.triangles.push_back({base, base + 2, base + 3});
      } else {
        m.triangles.push_back({base, base + 2, base + 1});
        m.triangles.push_back({base, base + 3, base + 2});
      }
    }
  }
  return m;
}

Mesh MakePrintedBox(const Eigen::Vector3f& size,
                    const Eigen::Isometry3f& pose,
                    std::shared_ptr<const ColorImage> print) {
  Mesh m = MakeBox(size, pose, Rgb8{255, 255, 255});
  // MakeBox's corner order per face: (-1,-1), (1,-1), (1,1), (-1,1) in its tangent axes (b, c),
  // faces -x, +x, -y, +y, -z, +z. Seen from outside, b points right on a + face and left on a -
  // face, so the - faces take u mirrored.
  const float corners[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  for (int face = 0; face < 6; ++face) {
    const bool negative = face % 2 == 0;
    for (const auto& c : corners) m.uvs.emplace_back(negative ? 1.0f - c[0] : c[0], c[1]);
  }
  m.texture = std::move(print);
  m.BakeTextureColors();
  return m;
}

Mesh MakeCylinder(
    float radius, float length, const Eigen::Isometry3f& pose, Rgb8 color, int segments) {
  Mesh m;
  const float h = length / 2.0f;
  auto add = [&](const Eigen::Vector3f& p, const Eigen::Vector3f& n) {
    m.vertices.push_back(pose * p);
    m.normals.push_back(pose.linear() * n);
    m.colors.push_back(color);
    return static_cast<int>(m.vertices.size()) - 1;
  };
  // Side.
  for (int i = 0; i < segments; ++i) {
    const float a0 = 2.0f * static_cast<float>(M_PI) * i / segments;
    const float a1 = 2.0f * static_cast<float>(M_PI) * (i + 1) / segments;
    const Eigen::Vector3f d0(std::cos(a0), std::sin(a0), 0), d1(std::cos(a1), std::sin(a1), 0);
    const int v0 = add(radius * d0 + Eigen::Vector3f(0, 0, -h), d0);
    const int v1 = add(radius * d1 + Eigen::Vector3f(0, 0, -h), d1);
    const int v2 = add(radius * d1 + Eigen::Vector3f(0, 0, h), d1);
    const int v3 = add(radius * d0 + Eigen::Vector3f(0, 0, h), d0);
    m.triangles.push_back({v0, v1, v2});
    m.triangles.push_back({v0, v2, v3});
  }
  // Caps.
  for (int s = -1; s <= 1; s += 2) {
    const Eigen::Vector3f n(0, 0, static_cast<float>(s));
    const int c = add(Eigen::Vector3f(0, 0, s * h), n);
    std::vector<int> ring;
    for (int i = 0; i < segments; ++i) {
      const float a = 2.0f * static_cast<float>(M_PI) * i / segments;
      ring.push_back(add(Eigen::Vector3f(radius * std::cos(a), radius * std::sin(a), s * h), n));
    }
    for (int i = 0; i < segments; ++i) {
      const int a = ring[i], b = ring[(i + 1) % segments];
      if (s > 0) {
        m.triangles.push_back({c, a, b});
      } else {
        m.triangles.push_back({c, b, a});
      }
    }
  }
  return m;
}

Mesh MakeSphere(float radius, const Eigen::Isometry3f& pose, Rgb8 color, int segments) {
  Mesh m;
  const int rings = segments / 2;
  for (int r = 0; r <= rings; ++r) {
    const float th = static_cast<float>(M_PI) * r / rings;
    for (int s = 0; s <= segments; ++s) {
      const float ph = 2.0f * static_cast<float>(M_PI) * s / segments;
      const Eigen::Vector3f n(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph),
                              std::cos(th));
      m.vertices.push_back(pose * (radius * n));
      m.normals.push_back(pose.linear() * n);
      m.colors.push_back(color);
    }
  }
  const int w = segments + 1;
  for (int r = 0; r < rings; ++r) {
    for (int s = 0; s < segments; ++s) {
      const int a = r * w + s, b = a + 1, c = a + w, d = c + 1;
      if (r > 0) m.triangles.push_back({a, c, b});
      if (r < rings - 1) m.triangles.push_back({b, c, d});
    }
  }
  return m;
}

Eigen::Isometry3f Along(const Eigen::Vector3f& axis, const Eigen::Vector3f& origin) {
  Eigen::Isometry3f T = Eigen::Isometry3f::Identity();
  T.linear() =
      Eigen::Quaternionf::FromTwoVectors(Eigen::Vector3f::UnitZ(), axis).toRotationMatrix();
  T.translation() = origin;
  return T;
}

}  // namespace scenepose
