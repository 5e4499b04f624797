#include "geometry/support_plane.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "absl/strings/str_cat.h"

namespace scenepose {
namespace {

struct Plane {
  Eigen::Vector3f n;
  float d;
};

/// Least-squares plane through `pts` (smallest eigenvector of the scatter matrix).
Plane FitLeastSquares(const std::vector<Vec3f>& points, const std::vector<int>& idx) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (int i : idx) mean += points[i].cast<double>();
  mean /= static_cast<double>(idx.size());
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (int i : idx) {
    const Eigen::Vector3d q = points[i].cast<double>() - mean;
    C += q * q.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
  const Eigen::Vector3d n = es.eigenvectors().col(0);
  return {n.cast<float>(), static_cast<float>(-n.dot(mean))};
}

/// The smaller of the inliers' two in-plane extents (2nd to 98th percentile), metres.
double MinExtent(const std::vector<Vec3f>& points,
                 const std::vector<int>& idx,
                 const Eigen::Vector3f& n) {
  const Eigen::Vector3f a = n.unitOrthogonal(), b = n.cross(a);
  // In-plane principal axes from the 2-D scatter of the inliers.
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  std::vector<Eigen::Vector2d> q;
  q.reserve(idx.size());
  for (int i : idx) {
    q.emplace_back(a.dot(points[i]), b.dot(points[i]));
    mean += q.back();
  }
  mean /= static_cast<double>(q.size());
  Eigen::Matrix2d C = Eigen::Matrix2d::Zero();
  for (const auto& p : q) C += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(C);
  double extent = std::numeric_limits<double>::max();
  for (int k = 0; k < 2; ++k) {
    std::vector<double> t;
    t.reserve(q.size());
    for (const auto& p : q) t.push_back(es.eigenvectors().col(k).dot(p - mean));
    // The two order statistics by selection (linear) rather than a full sort.
    const auto lo = t.begin() + static_cast<long>(0.02 * (t.size() - 1));
    const auto hi = t.begin() + static_cast<long>(0.98 * (t.size() - 1));
    std::nth_element(t.begin(), hi, t.end());
    std::nth_element(t.begin(), lo, hi);
    extent = std::min(extent, *hi - *lo);
  }
  return extent;
}

}  // namespace

absl::Status SupportPlaneOptions::Validate() const {
  if (!(inlier_distance_m > 0.0) || !std::isfinite(inlier_distance_m))
    return absl::InvalidArgumentError("plane inlier_distance_m must be > 0");
  if (iterations < 1) return absl::InvalidArgumentError("plane iterations must be >= 1");
  if (!(min_inlier_fraction > 0.0 && min_inlier_fraction <= 1.0))
    return absl::InvalidArgumentError("plane min_inlier_fraction must be in (0, 1]");
  if (!std::isfinite(keep_above_m))
    return absl::InvalidArgumentError("plane keep_above_m must be finite");
  if (!(min_extent_m >= 0.0)) return absl::InvalidArgumentError("plane min_extent_m must be >= 0");
  if (!(max_behind_fraction >= 0.0 && max_behind_fraction <= 1.0))
    return absl::InvalidArgumentError("plane max_behind_fraction must be in [0, 1]");
  if (max_scoring_points < 100)
    return absl::InvalidArgumentError("plane max_scoring_points must be >= 100");
  if (max_fit_points != 0 && max_fit_points < 100)
    return absl::InvalidArgumentError("plane max_fit_points must be 0 (all) or >= 100");
  return absl::OkStatus();
}

absl::StatusOr<SupportPlaneResult> FindSupportPlane(const std::vector<Vec3f>& points,
                                                    const SupportPlaneOptions& o) {
  if (auto s = o.Validate(); !s.ok()) return s;
  SupportPlaneResult r;
  std::vector<int> finite;
  for (size_t i = 0; i < points.size(); ++i)
    if (points[i].allFinite()) finite.push_back(static_cast<int>(i));
  r.kept = finite;
  if (finite.size() < 3) return r;

  const size_t step = std::max<size_t>(1, finite.size() / o.max_scoring_points);
  std::vector<int> scoring;
  for (size_t i = 0; i < finite.size(); i += step) scoring.push_back(finite[i]);

  std::mt19937_64 rng(o.seed);
  std::uniform_int_distribution<size_t> pick(0, finite.size() - 1);
  const float band = static_cast<float>(o.inlier_distance_m);
  Plane best{Eigen::Vector3f::UnitZ(), 0.0f};
  int best_count = -1;
  for (int it = 0; it < o.iterations; ++it) {
    const Vec3f& a = points[finite[pick(rng)]];
    const Vec3f& b = points[finite[pick(rng)]];
    const Vec3f& c = points[finite[pick(rng)]];
    Eigen::Vector3f n = (b - a).cross(c - a);
    const float len = n.norm();
    if (len < 1e-9f) continue;  // degenerate sample
    n /= len;
    float d = -n.dot(a);
    if (d < 0.0f) {  // orient towards the camera at the origin, so "behind" is negative
      n = -n;
      d = -d;
    }
    int count = 0, behind = 0;
    for (int i : scoring) {
      const float sd = n.dot(points[i]) + d;
      count += std::abs(sd) < band;
      behind += sd < -band;
    }
    if (behind > o.max_behind_fraction * scoring.size()) continue;  // not a support
    if (count > best_count) {
      best_count = count;
      best = {n, d};
    }
  }
  if (best_count < 0) return r;
  // Refine on the inliers twice (the second pass uses the refined plane's band), on every
  // fit_step-th finite point.
  const size_t fit_step =
      o.max_fit_points == 0 ? 1 : std::max<size_t>(1, finite.size() / o.max_fit_points);
  size_t fit_points = 0;
  for (size_t i = 0; i < finite.size(); i += fit_step) ++fit_points;
  std::vector<int> inliers;
  for (int pass = 0; pass < 2; ++pass) {
    inliers.clear();
    for (size_t k = 0; k < finite.size(); k += fit_step) {
      const int i = finite[k];
      if (std::abs(best.n.dot(points[i]) + best.d) < band) inliers.push_back(i);
    }
    if (inliers.size() < 3) return r;
    best = FitLeastSquares(points, inliers);
  }
  if (inliers.size() < o.min_inlier_fraction * fit_points) return r;
  if (MinExtent(points, inliers, best.n) < o.min_extent_m) return r;
  // Orient the normal towards the camera at the origin: n . (0 - p) > 0 <=> d > 0.
  if (best.d < 0.0f) {
    best.n = -best.n;
    best.d = -best.d;
  }
  r.found = true;
  r.normal = best.n;
  r.d = best.d;
  r.kept.clear();
  int count = 0;
  for (int i : finite) {
    const float sd = r.SignedDistance(points[i]);
    count += std::abs(sd) < band;
    if (sd > o.keep_above_m) r.kept.push_back(i);
  }
  r.inliers = count;
  return r;
}

}  // namespace scenepose
