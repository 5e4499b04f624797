#include "textured/sorsac.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <unordered_map>

#include "absl/strings/str_cat.h"

namespace scenepose {

std::optional<Eigen::Isometry3d> EstimateRigid(const std::vector<Vec3f>& model,
                                               const std::vector<Vec3f>& scene,
                                               const std::vector<int>& indices) {
  const size_t n = indices.empty() ? std::min(model.size(), scene.size()) : indices.size();
  if (n < 3) return std::nullopt;
  Eigen::Matrix3Xd src(3, n), dst(3, n);
  for (size_t i = 0; i < n; ++i) {
    const int k = indices.empty() ? static_cast<int>(i) : indices[i];
    src.col(i) = model[k].cast<double>();
    dst.col(i) = scene[k].cast<double>();
  }
  // Collinear (or coincident) model points leave the rotation about their line free.
  const Eigen::Vector3d mean = src.rowwise().mean();
  const Eigen::Matrix3d cov =
      (src.colwise() - mean) * (src.colwise() - mean).transpose() / static_cast<double>(n);
  const Eigen::Vector3d sv = Eigen::JacobiSVD<Eigen::Matrix3d>(cov).singularValues();
  if (!(sv(0) > 1e-12) || sv(1) < 1e-8 * sv(0) || sv(1) < 1e-12) return std::nullopt;
  const Eigen::Matrix4d t = Eigen::umeyama(src, dst, /*with_scaling=*/false);
  if (!t.allFinite()) return std::nullopt;
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = t.topLeftCorner<3, 3>();
  out.translation() = t.topRightCorner<3, 1>();
  return out;
}

absl::Status MeanShiftOptions::Validate() const {
  if (!(bandwidth_m > 0) || !std::isfinite(bandwidth_m))
    return absl::InvalidArgumentError("mean shift bandwidth_m must be > 0");
  if (max_iterations < 1)
    return absl::InvalidArgumentError("mean shift max_iterations must be >= 1");
  if (!(convergence_m > 0))
    return absl::InvalidArgumentError("mean shift convergence_m must be > 0");
  if (min_cluster_size < 1)
    return absl::InvalidArgumentError("mean shift min_cluster_size must be >= 1");
  return absl::OkStatus();
}

namespace {

// Points bucketed by cells of one bandwidth: a ball of that radius touches 27 cells.
class CellGrid {
 public:
  CellGrid(const std::vector<Vec3f>& p, double cell) : inv_(1.0 / cell) {
    for (size_t i = 0; i < p.size(); ++i) cells_[Key(p[i])].push_back(static_cast<int>(i));
  }
  template <class F>
  void ForNear(const Eigen::Vector3d& q, F&& f) const {
    const Eigen::Vector3i c = Cell(q);
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          auto it = cells_.find(Pack(c + Eigen::Vector3i(dx, dy, dz)));
          if (it == cells_.end()) continue;
          for (int i : it->second) f(i);
        }
  }

 private:
  Eigen::Vector3i Cell(const Eigen::Vector3d& q) const {
    return Eigen::Vector3i(GridCoord(q.x() * inv_), GridCoord(q.y() * inv_),
                           GridCoord(q.z() * inv_));
  }
  static int64_t Pack(const Eigen::Vector3i& c) {
    return (int64_t(c.x() & 0x1fffff) << 42) | (int64_t(c.y() & 0x1fffff) << 21) |
           int64_t(c.z() & 0x1fffff);
  }
  int64_t Key(const Vec3f& p) const { return Pack(Cell(p.cast<double>())); }
  double inv_;
  std::unordered_map<int64_t, std::vector<int>> cells_;
};

}  // namespace

std::vector<std::vector<int>> MeanShiftClusters(const std::vector<Vec3f>& points,
                                                const MeanShiftOptions& o) {
  std::vector<std::vector<int>> out;
  if (points.empty() || !o.Validate().ok()) return out;
  const double h = o.bandwidth_m, h2 = h * h;
  const CellGrid grid(points, h);
  std::vector<Eigen::Vector3d> modes;
  std::vector<int> mode_of(points.size(), -1);
  for (size_t s = 0; s < points.size(); ++s) {
    Eigen::Vector3d x = points[s].cast<double>();
    for (int it = 0; it < o.max_iterations; ++it) {
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      int n = 0;
      grid.ForNear(x, [&](int i) {
        if ((points[i].cast<double>() - x).squaredNorm() <= h2) {
          sum += points[i].cast<double>();
          ++n;
        }
      });
      if (n == 0) break;
      const Eigen::Vector3d next = sum / n;
      const double step = (next - x).norm();
      x = next;
      if (step < o.convergence_m) break;
    }
    int m = -1;
    for (size_t k = 0; k < modes.size() && m < 0; ++k)
      if ((modes[k] - x).norm() < 0.5 * h) m = static_cast<int>(k);
    if (m < 0) {
      m = static_cast<int>(modes.size());
      modes.push_back(x);
    }
    mode_of[s] = m;
  }
  std::vector<std::vector<int>> members(modes.size());
  for (size_t i = 0; i < points.size(); ++i) members[mode_of[i]].push_back(static_cast<int>(i));
  for (auto& m : members)
    if (static_cast<int>(m.size()) >= o.min_cluster_size) out.push_back(std::move(m));
  std::stable_sort(out.begin(), out.end(),
                   [](const auto& a, const auto& b) { return a.size() > b.size(); });
  return out;
}

absl::Status SorsacOptions::Validate() const {
  if (!(epsilon_m > 0) || !std::isfinite(epsilon_m))
    return absl::InvalidArgumentError("sorsac epsilon_m must be > 0");
  if (!(tau > 0 && tau < 1))
    return absl::InvalidArgumentError(absl::StrCat("sorsac tau ", tau, "; expected (0, 1)"));
  if (drop_per_iteration < 1)
    return absl::InvalidArgumentError("sorsac drop_per_iteration must be >= 1");
  if (!(d_tau_m >= 0) || !std::isfinite(d_tau_m))
    return absl::InvalidArgumentError("sorsac d_tau_m must be >= 0");
  if (min_inliers < 4) return absl::InvalidArgumentError("sorsac min_inliers must be >= 4");
  if (ransac_iterations < 0)
    return absl::InvalidArgumentError(
        "sorsac ransac_iterations must be >= 0 (0 = SORSAC's budget)");
  return absl::OkStatus();
}

namespace {

double Residual(const Eigen::Isometry3d& t, const Vec3f& m, const Vec3f& c) {
  return (t * m.cast<double>() - c.cast<double>()).norm();
}

double Span(const std::vector<Vec3f>& p, const int* idx, int n) {
  double s = 0.0;
  for (int a = 0; a < n; ++a)
    for (int b = a + 1; b < n; ++b)
      s = std::max(s, static_cast<double>((p[idx[a]] - p[idx[b]]).norm()));
  return s;
}

// Consistent matches among `candidates` (all matches when null).
std::vector<int> Consistent(const Eigen::Isometry3d& t,
                            const std::vector<Vec3f>& model,
                            const std::vector<Vec3f>& scene,
                            const std::vector<int>* candidates,
                            double eps) {
  std::vector<int> out;
  const size_t n = candidates ? candidates->size() : model.size();
  for (size_t k = 0; k < n; ++k) {
    const int i = candidates ? (*candidates)[k] : static_cast<int>(k);
    if (Residual(t, model[i], scene[i]) < eps) out.push_back(i);
  }
  return out;
}

}  // namespace

PoseFit FitPose(const std::vector<Vec3f>& model,
                const std::vector<Vec3f>& scene,
                const SorsacOptions& o,
                PoseSampler sampler,
                uint64_t seed) {
  PoseFit fit;
  const int n = static_cast<int>(std::min(model.size(), scene.size()));
  if (n < 4 || !o.Validate().ok()) return fit;
  std::optional<Eigen::Isometry3d> pose;
  if (sampler == PoseSampler::kSorsac) {
    // Lines 1-2: distance of each scene point from the cluster's (per-axis) 3-D median.
    Eigen::Vector3f median;
    for (int a = 0; a < 3; ++a) {
      std::vector<float> v(n);
      for (int i = 0; i < n; ++i) v[i] = scene[i][a];
      std::nth_element(v.begin(), v.begin() + n / 2, v.end());
      median[a] = v[n / 2];
    }
    std::vector<int> order(n);
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
      return (scene[a] - median).squaredNorm() > (scene[b] - median).squaredNorm();
    });
    std::vector<double> dist(n);
    for (int i = 0; i < n; ++i) dist[i] = (scene[i] - median).norm();
    for (size_t start = 0; start + 4 <= order.size(); start += o.drop_per_iteration) {
      const int* sample = order.data() + start;
      // The remaining matches all lie within dist[order[start]] of the median: once that ball
      // is narrower than d_tau, no reliable pose can come from them.
      if (2.0 * dist[order[start]] < o.d_tau_m) break;
      ++fit.iterations;
      const std::vector<int> four(sample, sample + 4);
      const auto t = EstimateRigid(model, scene, four);
      if (!t) continue;
      const std::vector<int> remaining(order.begin() + start, order.end());
      const std::vector<int> agree = Consistent(*t, model, scene, &remaining, o.epsilon_m);
      if (static_cast<double>(agree.size()) / remaining.size() > o.tau) {
        pose = EstimateRigid(model, scene, agree);  // line 14
        if (!pose) pose = t;
        break;
      }
    }
  } else {
    const int budget =
        o.ransac_iterations > 0 ? o.ransac_iterations : (n - 4) / o.drop_per_iteration + 1;
    std::mt19937_64 rng(seed);
    size_t best = 0;
    for (int it = 0; it < budget; ++it) {
      int s[4];
      for (int k = 0; k < 4; ++k) {
        bool again = true;
        while (again) {
          s[k] = static_cast<int>(rng() % static_cast<uint64_t>(n));
          again = std::find(s, s + k, s[k]) != s + k;
        }
      }
      ++fit.iterations;
      if (Span(scene, s, 4) < o.d_tau_m) continue;
      const auto t = EstimateRigid(model, scene, std::vector<int>(s, s + 4));
      if (!t) continue;
      const std::vector<int> agree = Consistent(*t, model, scene, nullptr, o.epsilon_m);
      if (agree.size() > best) {
        best = agree.size();
        pose = EstimateRigid(model, scene, agree);
        if (!pose) pose = t;
      }
      if (o.ransac_stop_at_tau && static_cast<double>(agree.size()) / n > o.tau) break;
    }
  }
  if (!pose) return fit;
  PoseFit refined = RefinePose(model, scene, *pose, o);
  refined.iterations = fit.iterations;
  return refined;
}

PoseFit RefinePose(const std::vector<Vec3f>& model,
                   const std::vector<Vec3f>& scene,
                   const Eigen::Isometry3d& start,
                   const SorsacOptions& o) {
  PoseFit fit;
  Eigen::Isometry3d pose = start;
  // Lines 18-21: re-admit every consistent match (the outlier set included), re-estimate.
  std::vector<int> inliers = Consistent(pose, model, scene, nullptr, o.epsilon_m);
  if (static_cast<int>(inliers.size()) < o.min_inliers) return fit;
  if (auto final_pose = EstimateRigid(model, scene, inliers)) {
    std::vector<int> again = Consistent(*final_pose, model, scene, nullptr, o.epsilon_m);
    if (static_cast<int>(again.size()) >= o.min_inliers) {
      pose = *final_pose;
      inliers = std::move(again);
    }
  }
  double sum = 0.0;
  for (int i : inliers) sum += Residual(pose, model[i], scene[i]);
  fit.found = true;
  fit.pose = pose;
  fit.mean_residual_m = sum / inliers.size();
  fit.inliers = std::move(inliers);
  return fit;
}

}  // namespace scenepose
