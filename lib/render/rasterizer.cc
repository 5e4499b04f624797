#include "render/rasterizer.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"

namespace scenepose {
namespace {

struct ClipVertex {
  Vec3f p;                                       // camera frame
  Eigen::Vector3f c;                             // colour 0..255
  Eigen::Vector2f uv = Eigen::Vector2f::Zero();  // texture coordinates, with a texture
};

class Canvas {
 public:
  Canvas(const Intrinsics& k, const RenderOptions& o) : k_(k), o_(o) {
    r_.depth = DepthImage(k.width, k.height);
    r_.color = ColorImage(k.width, k.height, o.background);
    r_.instance = Image<int32_t>(k.width, k.height);
    r_.normal = Image<Vec3f>(k.width, k.height, Vec3f::Zero());
  }

  /// The viewing rays' x and y at unit depth per column and row, the values the splat loop
  /// would compute per pixel (same expressions, computed once).
  void RayTables() {
    if (!ray_x_.empty()) return;
    ray_x_.resize(k_.width);
    ray_y_.resize(k_.height);
    for (int u = 0; u < k_.width; ++u) ray_x_[u] = static_cast<float>((u - k_.cx) / k_.fx);
    for (int v = 0; v < k_.height; ++v) ray_y_[v] = static_cast<float>((v - k_.cy) / k_.fy);
  }

  Rgb8 Shade(const Eigen::Vector3f& c, const Vec3f& n) const {
    float s = 1.0f;
    if (o_.shade) s = o_.ambient + (1.0f - o_.ambient) * std::max(0.0f, n.dot(o_.light_dir));
    auto q = [&](float x) { return static_cast<uint8_t>(std::clamp(x * s + 0.5f, 0.0f, 255.0f)); };
    return Rgb8{q(c.x()), q(c.y()), q(c.z())};
  }

  void Write(int u, int v, float z, const Rgb8& c, const Vec3f& n, int id) {
    float& zb = r_.depth.at(u, v);
    if (z > o_.far_m || (zb > 0.0f && zb <= z)) return;
    zb = z;
    r_.color.at(u, v) = c;
    r_.instance.at(u, v) = id;
    r_.normal.at(u, v) = n;
  }

  /// Rasterises a triangle fully in front of the near plane (perspective-correct).
  void Triangle(const std::array<ClipVertex, 3>& t, int id) {
    Vec3f n = (t[1].p - t[0].p).cross(t[2].p - t[0].p);
    if (n.norm() < 1e-12f) return;
    n.normalize();
    if (n.dot(t[0].p) > 0.0f) n = -n;  // face the camera (two-sided surfaces)
    std::array<Eigen::Vector2f, 3> s;
    for (int i = 0; i < 3; ++i) {
      s[i] = Eigen::Vector2f(k_.fx * t[i].p.x() / t[i].p.z() + k_.cx,
                             k_.fy * t[i].p.y() / t[i].p.z() + k_.cy);
    }
    const float area =
        (s[1] - s[0]).x() * (s[2] - s[0]).y() - (s[1] - s[0]).y() * (s[2] - s[0]).x();
    if (std::abs(area) < 1e-12f) return;
    const int u0 =
        std::max(0, static_cast<int>(std::ceil(std::min({s[0].x(), s[1].x(), s[2].x()}))));
    const int u1 = std::min(k_.width - 1,
                            static_cast<int>(std::floor(std::max({s[0].x(), s[1].x(), s[2].x()}))));
    const int v0 =
        std::max(0, static_cast<int>(std::ceil(std::min({s[0].y(), s[1].y(), s[2].y()}))));
    const int v1 = std::min(k_.height - 1,
                            static_cast<int>(std::floor(std::max({s[0].y(), s[1].y(), s[2].y()}))));
    const float iz[3] = {1.0f / t[0].p.z(), 1.0f / t[1].p.z(), 1.0f / t[2].p.z()};
    for (int v = v0; v <= v1; ++v) {
      for (int u = u0; u <= u1; ++u) {
        const Eigen::Vector2f q(static_cast<float>(u), static_cast<float>(v));
        float w[3];
        for (int i = 0; i < 3; ++i) {
          const Eigen::Vector2f& a = s[(i + 1) % 3];
          const Eigen::Vector2f& b = s[(i + 2) % 3];
          w[i] = ((b - a).x() * (q - a).y() - (b - a).y() * (q - a).x()) / area;
        }
        if (w[0] < 0.0f || w[1] < 0.0f || w[2] < 0.0f) continue;
        const float inv_z = w[0] * iz[0] + w[1] * iz[1] + w[2] * iz[2];
        const float z = 1.0f / inv_z;
        if (z > o_.far_m) continue;
        Eigen::Vector3f c;
        if (texture_ != nullptr) {
          const Eigen::Vector2f uv =
              (w[0] * iz[0] * t[0].uv + w[1] * iz[1] * t[1].uv + w[2] * iz[2] * t[2].uv) * z;
          c = SampleTexture(*texture_, uv);
        } else {
          c = (w[0] * iz[0] * t[0].c + w[1] * iz[1] * t[1].c + w[2] * iz[2] * t[2].c) * z;
        }
        Write(u, v, z, Shade(c, n), n, id);
      }
    }
  }

  /// Clips a triangle against z >= near and rasterises the pieces.
  void ClippedTriangle(const std::array<ClipVertex, 3>& t, int id) {
    const float nz = static_cast<float>(o_.near_m);
    std::vector<ClipVertex> poly;
    for (int i = 0; i < 3; ++i) {
      const ClipVertex& a = t[i];
      const ClipVertex& b = t[(i + 1) % 3];
      const bool ain = a.p.z() >= nz, bin = b.p.z() >= nz;
      if (ain) poly.push_back(a);
      if (ain != bin) {
        const float s = (nz - a.p.z()) / (b.p.z() - a.p.z());
        poly.push_back({a.p + s * (b.p - a.p), a.c + s * (b.c - a.c), a.uv + s * (b.uv - a.uv)});
      }
    }
    for (size_t i = 2; i < poly.size(); ++i) Triangle({poly[0], poly[i - 1], poly[i]}, id);
  }

  void Splats(const RenderObject& obj) {
    const OrientedPoints& pts = *obj.points;
    const double radius =
        obj.splat_radius_m > 0.0 ? obj.splat_radius_m : 1.5 * MedianSpacing(pts.points);
    const float r = static_cast<float>(radius), r2 = r * r;
    const Eigen::Matrix3f R = obj.pose.linear().cast<float>();
    const Vec3f t = obj.pose.translation().cast<float>();
    const Eigen::Vector3f dc(obj.default_color.r, obj.default_color.g, obj.default_color.b);
    RayTables();
    for (size_t i = 0; i < pts.size(); ++i) {
      const Vec3f p = R * pts.points[i] + t;
      if (p.z() < o_.near_m) continue;
      Vec3f n = pts.has_normals() ? Vec3f(R * pts.normals[i]) : Vec3f(-p.normalized());
      if (n.dot(p) > 0.0f) {
        if (o_.cull_backfacing_splats && pts.has_normals()) continue;
        n = -n;
      }
      const Eigen::Vector3f c =
          pts.has_colors() ? Eigen::Vector3f(pts.colors[i].r, pts.colors[i].g, pts.colors[i].b)
                           : dc;
      const Rgb8 shaded = Shade(c, n);
      const float pu = k_.fx * p.x() / p.z() + k_.cx, pv = k_.fy * p.y() / p.z() + k_.cy;
      const float rad_px = std::max(k_.fx, k_.fy) * r / p.z() + 1.0f;
      const int u0 = std::max(0, static_cast<int>(std::floor(pu - rad_px)));
      const int u1 = std::min(k_.width - 1, static_cast<int>(std::ceil(pu + rad_px)));
      const int v0 = std::max(0, static_cast<int>(std::floor(pv - rad_px)));
      const int v1 = std::min(k_.height - 1, static_cast<int>(std::ceil(pv + rad_px)));
      const float np = n.dot(p);
      for (int v = v0; v <= v1; ++v) {
        const float ry = ray_y_[v];
        // The row's pixels whose rays meet the splat inside its disk: with the ray
        // (x, ry, 1), denom = n . ray = d1 x + d0 and w = ray np - p denom = w1 x + w0, the
        // point ray np / denom lies within r of p exactly when |w|^2 <= r^2 denom^2, a
        // quadratic in x. Only the columns between its roots (one more either side, for
        // rounding) get the per-pixel test below, which alone decides as before. A row that
        // only grazes the disk can round to a slightly negative discriminant: its vertex
        // column is still tested, so only rows clearly off the disk are skipped.
        int ua = u0, ub = u1;
        const double d1 = n.x(), d0 = n.y() * ry + n.z();
        const Eigen::Vector3d w1(np - p.x() * d1, -p.y() * d1, -p.z() * d1);
        const Eigen::Vector3d w0(-p.x() * d0, ry * np - p.y() * d0, np - p.z() * d0);
        const double qa = w1.squaredNorm() - r2 * d1 * d1, qb = 2.0 * (w0.dot(w1) - r2 * d0 * d1),
                     qc = w0.squaredNorm() - r2 * d0 * d0;
        if (qa > 1e-12) {
          const double disc = qb * qb - 4.0 * qa * qc;
          if (disc < -1e-9 * (qb * qb + std::abs(4.0 * qa * qc))) continue;
          const double sq = std::sqrt(std::max(0.0, disc));
          const double xa = (-qb - sq) / (2.0 * qa), xb = (-qb + sq) / (2.0 * qa);
          ua = std::max(u0, static_cast<int>(std::floor(std::max(xa * k_.fx + k_.cx, -1e6))) - 1);
          ub = std::min(u1, static_cast<int>(std::ceil(std::min(xb * k_.fx + k_.cx, 1e6))) + 1);
        }
        for (int u = ua; u <= ub; ++u) {
          const Vec3f ray(ray_x_[u], ry, 1.0f);
          const float denom = n.dot(ray);
          if (std::abs(denom) < 1e-6f) continue;
          const float z = np / denom;  // ray * z lies on the splat plane
          if (z <= 0.0f) continue;
          if ((ray * z - p).squaredNorm() > r2) continue;
          Write(u, v, z, shaded, n, obj.instance_id);
        }
      }
    }
  }

  RenderResult Take() { return std::move(r_); }
  /// The texture the next triangles sample (their vertices' uv), or null: vertex colours.
  void SetTexture(const ColorImage* texture) { texture_ = texture; }

 private:
  const Intrinsics& k_;
  const RenderOptions& o_;
  RenderResult r_;
  std::vector<float> ray_x_, ray_y_;
  const ColorImage* texture_ = nullptr;
};

}  // namespace

absl::Status RenderOptions::Validate() const {
  if (!(near_m > 0.0) || !(far_m > near_m)) {
    return absl::InvalidArgumentError(
        absl::StrCat("render: need 0 < near (", near_m, ") < far (", far_m, ")"));
  }
  if (!(ambient >= 0.0f && ambient <= 1.0f))
    return absl::InvalidArgumentError("render: ambient outside [0, 1]");
  return absl::OkStatus();
}

absl::StatusOr<RenderResult> Render(const std::vector<RenderObject>& objects,
                                    const Intrinsics& k,
                                    const RenderOptions& options) {
  SP_RETURN_IF_ERROR(k.Validate());
  SP_RETURN_IF_ERROR(options.Validate());
  Canvas canvas(k, options);
  for (const RenderObject& obj : objects) {
    if (obj.instance_id <= 0) return absl::InvalidArgumentError("render: instance_id must be > 0");
    if (obj.mesh != nullptr && !obj.mesh->triangles.empty()) {
      const Mesh& m = *obj.mesh;
      const Eigen::Isometry3f T = obj.pose.cast<float>();
      const bool colors = m.has_colors(), textured = m.has_texture();
      const Eigen::Vector3f dc(obj.default_color.r, obj.default_color.g, obj.default_color.b);
      std::vector<ClipVertex> cam(m.vertices.size());
      for (size_t i = 0; i < m.vertices.size(); ++i) {
        cam[i].p = T * m.vertices[i];
        cam[i].c = colors ? Eigen::Vector3f(m.colors[i].r, m.colors[i].g, m.colors[i].b) : dc;
        if (textured) cam[i].uv = m.uvs[i];
      }
      canvas.SetTexture(textured ? m.texture.get() : nullptr);
      const int nv = static_cast<int>(cam.size());
      for (const auto& tri : m.triangles) {
        if (tri[0] < 0 || tri[1] < 0 || tri[2] < 0 || tri[0] >= nv || tri[1] >= nv || tri[2] >= nv)
          return absl::InvalidArgumentError("render: triangle index out of range");
        canvas.ClippedTriangle({cam[tri[0]], cam[tri[1]], cam[tri[2]]}, obj.instance_id);
      }
    } else if (obj.points != nullptr && !obj.points->empty()) {
      canvas.Splats(obj);
    } else {
      return absl::InvalidArgumentError("render: object has neither triangles nor points");
    }
  }
  return canvas.Take();
}

double MedianSpacing(const std::vector<Vec3f>& points) {
  if (points.size() < 2) return 0.0;
  const size_t probes = std::min<size_t>(200, points.size());
  const size_t step = points.size() / probes;
  std::vector<float> nn;
  for (size_t k = 0; k < probes; ++k) {
    const Vec3f& p = points[k * step];
    float best = std::numeric_limits<float>::max();
    for (size_t j = 0; j < points.size(); ++j) {
      if (j == k * step) continue;
      const float d = (points[j] - p).squaredNorm();
      if (d > 0.0f) best = std::min(best, d);
    }
    nn.push_back(best);
  }
  std::nth_element(nn.begin(), nn.begin() + nn.size() / 2, nn.end());
  return std::sqrt(nn[nn.size() / 2]);
}

}  // namespace scenepose
