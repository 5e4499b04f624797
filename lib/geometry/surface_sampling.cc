#include "geometry/surface_sampling.h"

#include <algorithm>
#include <random>

namespace scenepose {

absl::StatusOr<OrientedPoints> SampleSurface(const Mesh& mesh,
                                             const SurfaceSamplingOptions& options) {
  if (options.num_points < 1) return absl::InvalidArgumentError("num_points must be >= 1");
  std::vector<double> cdf;
  cdf.reserve(mesh.triangles.size());
  double total = 0.0;
  const int nv = static_cast<int>(mesh.vertices.size());
  for (const auto& t : mesh.triangles) {
    if (t[0] < 0 || t[1] < 0 || t[2] < 0 || t[0] >= nv || t[1] >= nv || t[2] >= nv) {
      return absl::InvalidArgumentError("mesh triangle index out of range");
    }
    const Vec3f& a = mesh.vertices[t[0]];
    total += 0.5 * (mesh.vertices[t[1]] - a).cross(mesh.vertices[t[2]] - a).norm();
    cdf.push_back(total);
  }
  if (!(total > 0.0)) return absl::InvalidArgumentError("mesh has no surface area");
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  OrientedPoints out;
  const bool colors = mesh.has_colors();
  for (int i = 0; i < options.num_points; ++i) {
    const double x = uni(rng) * total;
    const size_t f =
        std::min<size_t>(std::lower_bound(cdf.begin(), cdf.end(), x) - cdf.begin(), cdf.size() - 1);
    const auto& t = mesh.triangles[f];
    double r1 = std::sqrt(uni(rng)), r2 = uni(rng);
    const float wa = static_cast<float>(1.0 - r1), wb = static_cast<float>(r1 * (1.0 - r2)),
                wc = static_cast<float>(r1 * r2);
    const Vec3f &a = mesh.vertices[t[0]], &b = mesh.vertices[t[1]], &c = mesh.vertices[t[2]];
    out.points.push_back(wa * a + wb * b + wc * c);
    Vec3f n = (b - a).cross(c - a);
    out.normals.push_back(n.norm() > 0 ? Vec3f(n.normalized()) : Vec3f(0, 0, 1));
    if (colors) {
      const Rgb8 &ca = mesh.colors[t[0]], &cb = mesh.colors[t[1]], &cc = mesh.colors[t[2]];
      auto mix = [&](uint8_t x0, uint8_t x1, uint8_t x2) {
        return static_cast<uint8_t>(std::clamp(wa * x0 + wb * x1 + wc * x2 + 0.5f, 0.0f, 255.0f));
      };
      out.colors.push_back(
          Rgb8{mix(ca.r, cb.r, cc.r), mix(ca.g, cb.g, cc.g), mix(ca.b, cb.b, cc.b)});
    }
  }
  return out;
}

}  // namespace scenepose
