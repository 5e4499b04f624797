// The seeds' pose criterion and detection scoring (ISRR'15 Eq. 8; ICRA'16 Sec. V):
// a pose T is correct for ground truth Tg when D(T, Tg; P_M) >= R_D, where D is the fraction
// of model points p whose T(p) has a point of Tg(P_M) within delta_D. Symmetry-aware by
// construction: a pose moved by a symmetry of the model maps P_M onto itself.
#pragma once

#include <Eigen/Geometry>
#include <map>
#include <vector>

#include "core/detection.h"
#include "core/geometry_types.h"
#include "io/bop_dataset.h"

namespace scenepose {

struct PoseCriterionOptions {
  double delta_d_m = 0.01;  ///< delta_D in Eq. (8) of ISRR'15, metres
  double r_d = 0.7;         ///< R_D in Eq. (8) of ISRR'15, fraction in (0, 1]
};

/// D(T, Tg; P_M) in [0, 1], higher is better.
double PoseOverlap(const Eigen::Isometry3d& T,
                   const Eigen::Isometry3d& Tg,
                   const std::vector<Vec3f>& model_points,
                   double delta_d_m);

bool PoseCorrect(const Eigen::Isometry3d& T,
                 const Eigen::Isometry3d& Tg,
                 const std::vector<Vec3f>& model_points,
                 const PoseCriterionOptions& o = {});

/// ADD (or ADD-S when `symmetric`): mean distance between T(p) and Tg(p) (nearest Tg(P_M)
/// point for ADD-S), metres, lower is better.
double AddError(const Eigen::Isometry3d& T,
                const Eigen::Isometry3d& Tg,
                const std::vector<Vec3f>& model_points,
                bool symmetric);

struct FrameMatch {
  int predictions = 0;
  int gt = 0;
  int tp = 0;
  /// For each prediction (input order): index of the matched ground truth or -1.
  std::vector<int> matched_gt;
  /// Filled by the evaluator when candidates are kept: for each candidate, a ground truth
  /// instance its pose is correct for (the most visible one), or -1.
  std::vector<int> candidate_gt;
};

/// Greedy matching by descending score: each ground truth instance matches at most one
/// prediction of the same object for which the criterion holds. `model_points` maps object
/// id to P_M; predictions of objects missing from it count as wrong.
FrameMatch MatchFrame(const std::vector<Detection>& predictions,
                      const std::vector<GtInstance>& gt,
                      const std::map<int, std::vector<Vec3f>>& model_points,
                      const PoseCriterionOptions& o = {});

struct PrecisionRecall {
  int tp = 0, predictions = 0, gt = 0;
  void Add(const FrameMatch& m) {
    tp += m.tp;
    predictions += m.predictions;
    gt += m.gt;
  }
  /// TP / predictions (1 when there are none), higher is better.
  double precision() const { return predictions > 0 ? static_cast<double>(tp) / predictions : 1.0; }
  /// TP / ground truth (1 when there is none), higher is better.
  double recall() const { return gt > 0 ? static_cast<double>(tp) / gt : 1.0; }
  double f1() const {
    const double p = precision(), r = recall();
    return p + r > 0 ? 2 * p * r / (p + r) : 0.0;
  }
};

}  // namespace scenepose
