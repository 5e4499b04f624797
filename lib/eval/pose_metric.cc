#include "eval/pose_metric.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <unordered_map>

namespace scenepose {
namespace {

/// Hash grid over a point set for radius queries with radius <= cell.
class RadiusGrid {
 public:
  RadiusGrid(const std::vector<Eigen::Vector3d>& pts, double cell) : pts_(pts), inv_(1.0 / cell) {
    for (size_t i = 0; i < pts.size(); ++i)
      cells_[Key(Cell(pts[i]))].push_back(static_cast<int>(i));
  }
  /// Squared distance to the nearest point within the 27 neighbouring cells (inf if none).
  double NearestSq(const Eigen::Vector3d& p) const {
    const Eigen::Vector3i c = Cell(p);
    double best = std::numeric_limits<double>::infinity();
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          auto it = cells_.find(Key(c + Eigen::Vector3i(dx, dy, dz)));
          if (it == cells_.end()) continue;
          for (int j : it->second) best = std::min(best, (pts_[j] - p).squaredNorm());
        }
    return best;
  }

 private:
  Eigen::Vector3i Cell(const Eigen::Vector3d& p) const {
    return (p * inv_).array().floor().cast<int>();
  }
  static uint64_t Key(const Eigen::Vector3i& c) { return CellKey(c); }
  const std::vector<Eigen::Vector3d>& pts_;
  double inv_;
  std::unordered_map<uint64_t, std::vector<int>> cells_;
};

std::vector<Eigen::Vector3d> Apply(const Eigen::Isometry3d& T, const std::vector<Vec3f>& pts) {
  std::vector<Eigen::Vector3d> out;
  out.reserve(pts.size());
  for (const auto& p : pts) out.push_back(T * p.cast<double>());
  return out;
}

}  // namespace

double PoseOverlap(const Eigen::Isometry3d& T,
                   const Eigen::Isometry3d& Tg,
                   const std::vector<Vec3f>& model_points,
                   double delta_d_m) {
  if (model_points.empty()) return 0.0;
  const auto gt = Apply(Tg, model_points);
  const RadiusGrid grid(gt, delta_d_m);
  size_t hits = 0;
  const double d2 = delta_d_m * delta_d_m;
  for (const auto& p : model_points) hits += grid.NearestSq(T * p.cast<double>()) <= d2;
  return static_cast<double>(hits) / model_points.size();
}

bool PoseCorrect(const Eigen::Isometry3d& T,
                 const Eigen::Isometry3d& Tg,
                 const std::vector<Vec3f>& model_points,
                 const PoseCriterionOptions& o) {
  return PoseOverlap(T, Tg, model_points, o.delta_d_m) >= o.r_d;
}

double AddError(const Eigen::Isometry3d& T,
                const Eigen::Isometry3d& Tg,
                const std::vector<Vec3f>& model_points,
                bool symmetric) {
  if (model_points.empty()) return std::numeric_limits<double>::infinity();
  double sum = 0.0;
  if (!symmetric) {
    for (const auto& p : model_points) sum += (T * p.cast<double>() - Tg * p.cast<double>()).norm();
    return sum / model_points.size();
  }
  const auto gt = Apply(Tg, model_points);
  for (const auto& p : model_points) {
    const Eigen::Vector3d q = T * p.cast<double>();
    double best = std::numeric_limits<double>::infinity();
    for (const auto& g : gt) best = std::min(best, (g - q).squaredNorm());
    sum += std::sqrt(best);
  }
  return sum / model_points.size();
}

FrameMatch MatchFrame(const std::vector<Detection>& preds,
                      const std::vector<GtInstance>& gt,
                      const std::map<int, std::vector<Vec3f>>& model_points,
                      const PoseCriterionOptions& o) {
  FrameMatch m;
  m.predictions = static_cast<int>(preds.size());
  m.gt = static_cast<int>(gt.size());
  m.matched_gt.assign(preds.size(), -1);
  std::vector<size_t> order(preds.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return preds[a].score > preds[b].score; });
  std::vector<char> taken(gt.size(), 0);
  for (size_t i : order) {
    auto it = model_points.find(preds[i].object_id);
    if (it == model_points.end()) continue;
    int best = -1;
    double best_overlap = -1.0;
    for (size_t g = 0; g < gt.size(); ++g) {
      if (taken[g] || gt[g].object_id != preds[i].object_id) continue;
      const double ov = PoseOverlap(preds[i].pose, gt[g].pose, it->second, o.delta_d_m);
      if (ov >= o.r_d && ov > best_overlap) {
        best = static_cast<int>(g);
        best_overlap = ov;
      }
    }
    if (best >= 0) {
      taken[best] = 1;
      m.matched_gt[i] = best;
      ++m.tp;
    }
  }
  return m;
}

}  // namespace scenepose
