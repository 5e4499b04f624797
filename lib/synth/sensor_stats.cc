#include "synth/sensor_stats.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "core/status_macros.h"
#include "render/rasterizer.h"

namespace scenepose {
namespace {

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

/// Plane-fit RMS of a patch whose pixels all have depth: 1 / z is affine in (u, v) for a
/// plane, so the fit is linear least squares in inverse depth; residuals are in depth.
bool PatchRms(const DepthImage& d, int u0, int v0, int n, double* rms, double* z_mean) {
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  double zs = 0.0;
  for (int v = v0; v < v0 + n; ++v)
    for (int u = u0; u < u0 + n; ++u) {
      const float z = d.at(u, v);
      if (!(z > 0.0f)) return false;
      const Eigen::Vector3d x(1.0, u - u0, v - v0);
      A += x * x.transpose();
      b += x / z;
      zs += z;
    }
  const Eigen::Vector3d c = A.ldlt().solve(b);
  double ss = 0.0;
  for (int v = v0; v < v0 + n; ++v)
    for (int u = u0; u < u0 + n; ++u) {
      const double w = c.dot(Eigen::Vector3d(1.0, u - u0, v - v0));
      if (!(w > 0.0)) return false;
      const double r = d.at(u, v) - 1.0 / w;
      ss += r * r;
    }
  *rms = std::sqrt(ss / (n * n));
  *z_mean = zs / (n * n);
  return true;
}

}  // namespace

absl::Status SensorStatsOptions::Validate() const {
  if (patch_px < 3 || patch_px % 2 == 0)
    return absl::InvalidArgumentError("sensor stats: patch_px must be odd and >= 3");
  if (!(max_patch_rms_at_1m > 0) || !(edge_jump_m > 0))
    return absl::InvalidArgumentError(
        "sensor stats: max_patch_rms_at_1m and edge_jump_m must be > 0");
  if (!(min_depth_m >= 0 && max_depth_m > min_depth_m))
    return absl::InvalidArgumentError("sensor stats: need 0 <= min_depth_m < max_depth_m");
  if (edge_band_px < 1)
    return absl::InvalidArgumentError("sensor stats: edge_band_px must be >= 1");
  return absl::OkStatus();
}

DepthImage FillDepthHoles(const DepthImage& depth) {
  DepthImage out = depth;
  for (int v = 0; v < depth.height; ++v) {
    int last = -1;  // last valid column
    for (int u = 0; u <= depth.width; ++u) {
      const bool valid = u < depth.width && depth.at(u, v) > 0.0f;
      if (u < depth.width && !valid) continue;
      // Columns last+1 .. u-1 are a hole (possibly touching a border).
      if (u - last > 1) {
        float fill = 0.0f;
        if (last >= 0) fill = depth.at(last, v);
        if (u < depth.width) fill = std::max(fill, depth.at(u, v));
        for (int x = last + 1; x < u; ++x) out.at(x, v) = fill;
      }
      last = u;
    }
  }
  return out;
}

absl::StatusOr<SensorStats> MeasureSensorStats(const DepthImage& depth,
                                               const Intrinsics& k,
                                               const SensorStatsOptions& o) {
  SP_RETURN_IF_ERROR(o.Validate());
  SP_RETURN_IF_ERROR(k.Validate());
  if (depth.width != k.width || depth.height != k.height) {
    return absl::InvalidArgumentError("sensor stats: depth and intrinsics differ in size");
  }
  SensorStats s;
  const int w = depth.width, h = depth.height;
  size_t missing = 0;
  for (float z : depth.data) missing += !(z > 0.0f);
  s.missing_fraction = depth.empty() ? 0.0 : static_cast<double>(missing) / depth.size();

  // Planar noise: non-overlapping patches on a grid.
  std::vector<double> noise;
  for (int v0 = 0; v0 + o.patch_px <= h; v0 += o.patch_px)
    for (int u0 = 0; u0 + o.patch_px <= w; u0 += o.patch_px) {
      double rms, z;
      if (!PatchRms(depth, u0, v0, o.patch_px, &rms, &z)) continue;
      if (z < o.min_depth_m || z > o.max_depth_m) continue;
      const double n = rms / (z * z);
      if (n <= o.max_patch_rms_at_1m) noise.push_back(n);
    }
  s.planar_patches = static_cast<int>(noise.size());
  s.planar_noise_at_1m = Median(noise);

  // Quantisation: gaps between neighbouring distinct depth values (0.1 mm resolution).
  std::vector<int64_t> levels;
  for (float z : depth.data)
    if (z >= o.min_depth_m && z <= o.max_depth_m) levels.push_back(std::llround(z * 1e4));
  std::sort(levels.begin(), levels.end());
  levels.erase(std::unique(levels.begin(), levels.end()), levels.end());
  std::vector<double> steps;
  for (size_t i = 1; i < levels.size(); ++i) {
    const double a = levels[i - 1] * 1e-4, b = levels[i] * 1e-4, zm = 0.5 * (a + b);
    if (b - a < 0.02 * zm * zm) steps.push_back((b - a) / (zm * zm));
  }
  s.quantum_at_1m = Median(steps);

  // Depth edges on the hole-filled image, and the band around them.
  const DepthImage filled = FillDepthHoles(depth);
  Image<uint8_t> edge(w, h, 0);
  const float jump = static_cast<float>(o.edge_jump_m);
  int64_t left_missing = 0, right_missing = 0;
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const float z = filled.at(u, v);
      if (!(z > 0.0f)) continue;
      if (u + 1 < w && filled.at(u + 1, v) > 0.0f && std::abs(filled.at(u + 1, v) - z) > jump) {
        edge.at(u, v) = edge.at(u + 1, v) = 1;
        const bool near_right = filled.at(u + 1, v) < z;
        for (int d = 0; d < o.edge_band_px; ++d) {
          const int x = near_right ? u - d : u + 1 + d;  // the far side of the jump
          if (x < 0 || x >= w) break;
          if (!(depth.at(x, v) > 0.0f)) (near_right ? left_missing : right_missing)++;
        }
      }
      if (v + 1 < h && filled.at(u, v + 1) > 0.0f && std::abs(filled.at(u, v + 1) - z) > jump) {
        edge.at(u, v) = edge.at(u, v + 1) = 1;
      }
    }
  // Band = edges dilated by edge_band_px (prefix sums over the edge map).
  std::vector<int32_t> sum(static_cast<size_t>(w + 1) * (h + 1), 0);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u)
      sum[size_t(v + 1) * (w + 1) + u + 1] = edge.at(u, v) + sum[size_t(v) * (w + 1) + u + 1] +
                                             sum[size_t(v + 1) * (w + 1) + u] -
                                             sum[size_t(v) * (w + 1) + u];
  int64_t band = 0, band_missing = 0;
  const int r = o.edge_band_px;
  for (int v = 0; v < h; ++v) {
    const int y0 = std::max(0, v - r), y1 = std::min(h, v + r + 1);
    for (int u = 0; u < w; ++u) {
      if (!(filled.at(u, v) > 0.0f)) continue;
      const int x0 = std::max(0, u - r), x1 = std::min(w, u + r + 1);
      const int32_t n = sum[size_t(y1) * (w + 1) + x1] - sum[size_t(y0) * (w + 1) + x1] -
                        sum[size_t(y1) * (w + 1) + x0] + sum[size_t(y0) * (w + 1) + x0];
      if (n == 0) continue;
      ++band;
      band_missing += !(depth.at(u, v) > 0.0f);
    }
  }
  s.edge_band_pixels = static_cast<int>(band);
  s.edge_missing_fraction = band > 0 ? static_cast<double>(band_missing) / band : 0.0;
  s.shadow_left_share = left_missing + right_missing > 0
                            ? static_cast<double>(left_missing) / (left_missing + right_missing)
                            : 0.0;
  return s;
}

absl::StatusOr<Mesh> MeshFromDepth(const DepthImage& depth,
                                   const Intrinsics& k,
                                   const ColorImage* color,
                                   int smooth_px) {
  SP_RETURN_IF_ERROR(k.Validate());
  if (depth.width != k.width || depth.height != k.height) {
    return absl::InvalidArgumentError("mesh from depth: depth and intrinsics differ in size");
  }
  if (color != nullptr && !color->empty() &&
      (color->width != k.width || color->height != k.height)) {
    return absl::InvalidArgumentError("mesh from depth: colour and intrinsics differ in size");
  }
  if (smooth_px < 0) return absl::InvalidArgumentError("mesh from depth: smooth_px must be >= 0");
  const int w = depth.width, h = depth.height;
  const DepthImage filled = FillDepthHoles(depth);
  // Edge-preserving smoothing: a plane fitted in inverse depth (exact for planes) to the
  // window's depths within a few noise steps, evaluated at the centre. Unlike a mean it also
  // removes the quantisation terraces of surfaces seen at grazing angles.
  DepthImage smooth = filled;
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const float z = filled.at(u, v);
      if (!(z > 0.0f)) continue;
      const float tol = 0.004f + 0.01f * z * z;
      Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
      Eigen::Vector3d b = Eigen::Vector3d::Zero();
      for (int y = std::max(0, v - smooth_px); y <= std::min(h - 1, v + smooth_px); ++y)
        for (int x = std::max(0, u - smooth_px); x <= std::min(w - 1, u + smooth_px); ++x) {
          const float zn = filled.at(x, y);
          if (!(zn > 0.0f) || std::abs(zn - z) >= tol) continue;
          const Eigen::Vector3d q(1.0, x - u, y - v);
          A += q * q.transpose();
          b += q / zn;
        }
      const Eigen::Vector3d c = A.ldlt().solve(b);
      if (std::abs(A.determinant()) > 1e-6 && c.x() > 0.0 && std::abs(1.0 / c.x() - z) < tol) {
        smooth.at(u, v) = static_cast<float>(1.0 / c.x());
      }
    }
  Mesh m;
  std::vector<int32_t> index(depth.size(), -1);
  const bool with_color = color != nullptr && !color->empty();
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const float z = smooth.at(u, v);
      if (!(z > 0.0f)) continue;
      index[size_t(v) * w + u] = static_cast<int32_t>(m.vertices.size());
      m.vertices.push_back(k.BackProject(u, v, z).cast<float>());
      if (with_color) m.colors.push_back(color->at(u, v));
    }
  // Triangles seen nearly edge-on bridge depth jumps: leaving them out keeps the near and the
  // far surface apart, as they are (the sensor model finds occlusions on the depth image).
  const float cos_edge_on = static_cast<float>(std::cos(87.0 * M_PI / 180.0));
  auto add = [&](int32_t a, int32_t b, int32_t c) {
    const Vec3f& p = m.vertices[a];
    const Vec3f n = (m.vertices[b] - p).cross(m.vertices[c] - p);
    if (n.norm() > 0.0f && std::abs(n.normalized().dot(p.normalized())) > cos_edge_on)
      m.triangles.push_back({a, b, c});
  };
  for (int v = 0; v + 1 < h; ++v)
    for (int u = 0; u + 1 < w; ++u) {
      const int32_t a = index[size_t(v) * w + u], b = index[size_t(v) * w + u + 1];
      const int32_t c = index[size_t(v + 1) * w + u], d = index[size_t(v + 1) * w + u + 1];
      if (a < 0 || b < 0 || c < 0 || d < 0) continue;
      add(a, c, b);
      add(b, c, d);
    }
  return m;
}

absl::StatusOr<Frame> ResimulateFrame(const Frame& frame,
                                      const SensorOptions& sensor,
                                      uint64_t seed) {
  SP_RETURN_IF_ERROR(frame.Validate());
  SP_ASSIGN_OR_RETURN(Mesh mesh, MeshFromDepth(frame.depth, frame.intrinsics,
                                               frame.color.empty() ? nullptr : &frame.color));
  RenderOptions ro;
  ro.shade = false;  // the frame's colours already carry its lighting
  SP_ASSIGN_OR_RETURN(RenderResult r,
                      Render({RenderObject{&mesh, nullptr, Eigen::Isometry3d::Identity(), 1}},
                             frame.intrinsics, ro));
  SP_ASSIGN_OR_RETURN(Frame out, SimulateSensor(r, frame.intrinsics, sensor, seed));
  out.frame_id = frame.frame_id + "-simulated";
  return out;
}

}  // namespace scenepose
