#include "geometry/depth_normals.h"

#include <omp.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"

namespace scenepose {

absl::Status DepthNormalOptions::Validate() const {
  if (!(radius_m > 0.0) || !std::isfinite(radius_m))
    return absl::InvalidArgumentError("depth normals: radius_m must be > 0");
  if (stride_px < 1 || max_samples_per_side < 3 || min_neighbours < 3 || threads < 1)
    return absl::InvalidArgumentError(
        "depth normals: need stride_px >= 1, max_samples_per_side >= 3, min_neighbours >= 3, "
        "threads >= 1");
  return absl::OkStatus();
}

absl::StatusOr<DepthNormalsResult> DepthNormals(const DepthImage& depth,
                                                const Intrinsics& k,
                                                const std::vector<uint8_t>& mask,
                                                const DepthNormalOptions& o) {
  if (auto s = o.Validate(); !s.ok()) return s;
  if (auto s = k.Validate(); !s.ok()) return s;
  if (depth.width != k.width || depth.height != k.height ||
      depth.data.size() != size_t(k.width) * k.height)
    return absl::InvalidArgumentError(absl::StrCat("depth normals: depth is ", depth.width, " x ",
                                                   depth.height, ", intrinsics say ", k.width,
                                                   " x ", k.height));
  if (!mask.empty() && mask.size() != depth.data.size())
    return absl::InvalidArgumentError("depth normals: mask size differs from the depth image");
  const int W = depth.width, H = depth.height;
  const float fx = static_cast<float>(k.fx), fy = static_cast<float>(k.fy);
  const float cx = static_cast<float>(k.cx), cy = static_cast<float>(k.cy);
  const float r = static_cast<float>(o.radius_m), r2 = r * r;
  auto point = [&](int u, int v, float z) {
    return Vec3f((u - cx) * z / fx, (v - cy) * z / fy, z);
  };
  std::vector<int> centres;
  for (int v = 0; v < H; v += o.stride_px)
    for (int u = 0; u < W; u += o.stride_px) {
      const int i = v * W + u;
      if ((mask.empty() || mask[i]) && depth.data[i] > 0.0f && std::isfinite(depth.data[i]))
        centres.push_back(i);
    }
  std::vector<Vec3f> normals(centres.size(), Vec3f::Zero());
  std::vector<float> residual(centres.size(), 0.0f);
#pragma omp parallel for num_threads(o.threads) schedule(dynamic, 256)
  for (size_t c = 0; c < centres.size(); ++c) {
    const int u0 = centres[c] % W, v0 = centres[c] / W;
    const float z0 = depth.data[centres[c]];
    const Vec3f p0 = point(u0, v0, z0);
    // A depth near zero (a corrupt frame) would ask for a window beyond int: the image bounds it.
    // (In float, as before the bound: the same windows for every depth in range.)
    const float reach = std::ceil(r * std::min(fx, fy) / z0);
    const int half = static_cast<int>(std::clamp(reach, 1.0f, static_cast<float>(std::max(W, H))));
    const int step = std::max(1, (2 * half + o.max_samples_per_side - 1) / o.max_samples_per_side);
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    Eigen::Matrix3d sq = Eigen::Matrix3d::Zero();
    int n = 0;
    for (int v = std::max(0, v0 - half); v <= std::min(H - 1, v0 + half); v += step)
      for (int u = std::max(0, u0 - half); u <= std::min(W - 1, u0 + half); u += step) {
        const float z = depth.data[v * W + u];
        if (!(z > 0.0f)) continue;
        const Vec3f q = point(u, v, z);
        const Vec3f d = q - p0;  // relative to the centre: better conditioned sums
        if (d.squaredNorm() > r2) continue;
        const Eigen::Vector3d e = d.cast<double>();
        sum += e;
        sq += e * e.transpose();
        ++n;
      }
    if (n < o.min_neighbours) continue;
    const Eigen::Vector3d mean = sum / n;
    const Eigen::Matrix3d cov = sq / n - mean * mean.transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
    es.computeDirect(cov);
    Vec3f nrm = es.eigenvectors().col(0).cast<float>();
    if (!nrm.allFinite() || nrm.norm() < 0.5f) continue;
    nrm.normalize();
    if (nrm.dot(p0) > 0.0f) nrm = -nrm;  // towards the camera at the origin
    normals[c] = nrm;
    residual[c] = static_cast<float>(std::sqrt(std::max(0.0, es.eigenvalues()(0))));
  }
  DepthNormalsResult out;
  for (size_t c = 0; c < centres.size(); ++c) {
    if (normals[c].squaredNorm() == 0.0f) continue;
    const int u = centres[c] % W, v = centres[c] / W;
    out.points.points.push_back(point(u, v, depth.data[centres[c]]));
    out.points.normals.push_back(normals[c]);
    out.pixels.push_back(centres[c]);
    out.residual_m.push_back(residual[c]);
  }
  return out;
}

double NoiseAt1m(const DepthNormalsResult& r) {
  std::vector<float> s;
  s.reserve(r.residual_m.size());
  for (size_t i = 0; i < r.residual_m.size(); ++i) {
    const float z = r.points.points[i].z();
    s.push_back(r.residual_m[i] / (z * z));
  }
  if (s.empty()) return 0.0;
  std::nth_element(s.begin(), s.begin() + s.size() / 2, s.end());
  return s[s.size() / 2];
}

}  // namespace scenepose
