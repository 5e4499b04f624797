// The ObjRecRANSAC acceptance function (Papazov & Burschka, ACCV 2010, Sec. 3.3), measured in
// the camera's own perspective projection: model points at a hypothesised pose are projected
// into the depth image; a point is matched when the measured depth is within a tolerance,
// a penalty when it floats in front of the measured surface (it would have been seen), and
// neither when it lies behind it (occluded).
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "absl/status/status.h"
#include "core/detection.h"
#include "core/geometry_types.h"
#include "core/image.h"
#include "core/intrinsics.h"

namespace scenepose {

struct AcceptanceOptions {
  /// |z_model - z_measured| below this is a match, metres, > 0 (ISRR'15 T_d = 0.01).
  double match_tolerance_m = 0.01;
  /// Required score (matched / expected-visible points), in [0, 1].
  double min_score = 0.4;
  /// Required visible fraction (matched / all model points), Papazov's visibility, in [0, 1].
  double min_visible_fraction = 0.08;
  /// Largest share of expected-visible points in front of the measured surface, in [0, 1].
  double max_penalty_fraction = 0.15;

  absl::Status Validate() const;
};

/// Counts over the tested model points; fractions say which direction is better.
struct PoseEvaluation {
  int tested = 0;          ///< model points tested
  int expected = 0;        ///< facing the camera, in the image, measured, not behind the surface
  int matched = 0;         ///< expected points on an explainable measured surface
  int penalty = 0;         ///< expected points in front of the measured surface
  int occluded = 0;        ///< facing points behind the measured surface (not in `expected`)
  double sum_sq_m2 = 0.0;  ///< squared point-to-surface residuals of matched points
  bool rejected_early = false;  ///< stopped once the EarlyRejection bounds became unreachable

  /// Matched / expected, higher is better.
  double score() const { return expected > 0 ? static_cast<double>(matched) / expected : 0.0; }
  /// Matched / tested, higher is better.
  double visible_fraction() const {
    return tested > 0 ? static_cast<double>(matched) / tested : 0.0;
  }
  /// Penalty / expected, lower is better.
  double penalty_fraction() const {
    return expected > 0 ? static_cast<double>(penalty) / expected : 1.0;
  }
  /// RMS distance of matched points to the measured surface (along the model normal),
  /// metres, lower is better.
  double rms_m() const;
  bool Accepted(const AcceptanceOptions& o) const {
    return score() >= o.min_score && visible_fraction() >= o.min_visible_fraction &&
           penalty_fraction() <= o.max_penalty_fraction;
  }
};

/// Bounds that let Evaluate stop as soon as they can no longer be met (an exact test: the
/// best case assumes every remaining point matches).
struct EarlyRejection {
  double min_score = 0.0;             ///< score() must reach this
  double max_penalty_fraction = 1.0;  ///< penalty_fraction() must stay below this
  double min_visible_fraction = 0.0;  ///< visible_fraction() must reach this
};

/// The depth image and masks a hypothesis is judged against. Borrowed pointers.
class SceneView {
 public:
  /// `explainable[i]` = 1 when pixel i may be explained by an object; `explained` (optional)
  /// marks pixels already taken by earlier detections, which no longer count as matches.
  SceneView(const Intrinsics& k,
            const DepthImage& depth,
            const std::vector<uint8_t>& explainable,
            const std::vector<uint8_t>* explained,
            double match_tolerance_m);

  /// Evaluates the first `count` points of `model` at pose `T` (object-to-camera). When
  /// `matched_pixels` is given, the linear pixel index of every match is appended. With
  /// `reject`, stops early (rejected_early) once its bounds cannot be met.
  PoseEvaluation Evaluate(const OrientedPoints& model,
                          size_t count,
                          const Eigen::Isometry3f& T,
                          std::vector<int>* matched_pixels = nullptr,
                          const EarlyRejection* reject = nullptr) const;

  /// The RANSAC loop's test: continues `e` (from an earlier Screen of the same model and
  /// pose, or empty) from point e->tested up to point `count`, with the same counts and
  /// early rejection as Evaluate but without the residuals (sum_sq_m2 stays 0), so a quick
  /// test followed by a full one looks at every point once.
  void Screen(const OrientedPoints& model,
              size_t count,
              const Eigen::Isometry3f& T,
              PoseEvaluation* e,
              std::vector<int>* matched_pixels = nullptr,
              const EarlyRejection* reject = nullptr) const;

  /// Projective point-to-plane ICP on the matched points (model normals): a few Gauss-Newton
  /// steps from `T`. Returns the refined pose (T itself if there were too few matches).
  Eigen::Isometry3f Refine(const OrientedPoints& model,
                           const Eigen::Isometry3f& T,
                           int iterations) const;

  /// A detection of `model` at `T`: its evaluation on all points as score, fit and visible
  /// fraction, and the matched pixels with their box.
  Detection Describe(int object_id,
                     const std::string& name,
                     const OrientedPoints& model,
                     const Eigen::Isometry3f& T) const;

  const Intrinsics& intrinsics() const { return k_; }

 private:
  /// Column and row of the pixel whose centre is nearest the projection of q (z > 0); false
  /// outside the image. (Truncation of x + 0.5 on the checked range: lround costs ~15 % of
  /// recognition in callgrind.)
  bool PixelOf(const Eigen::Vector3f& q, int* u, int* v) const {
    const float iz = 1.0f / q.z();
    const float uf = fx_ * q.x() * iz + cx_ + 0.5f, vf = fy_ * q.y() * iz + cy_ + 0.5f;
    if (!(uf >= 0.0f && uf < static_cast<float>(depth_.width) && vf >= 0.0f &&
          vf < static_cast<float>(depth_.height))) {
      return false;
    }
    *u = static_cast<int>(uf), *v = static_cast<int>(vf);
    return true;
  }
  template <bool kResiduals>
  void Run(const OrientedPoints& model,
           size_t count,
           const Eigen::Isometry3f& T,
           PoseEvaluation* e,
           std::vector<int>* matched_pixels,
           const EarlyRejection* reject) const;
  bool Matchable(int idx) const {
    return explainable_[idx] && (explained_ == nullptr || !(*explained_)[idx]);
  }
  Intrinsics k_;
  float fx_, fy_, cx_, cy_;
  const DepthImage& depth_;
  const std::vector<uint8_t>& explainable_;
  const std::vector<uint8_t>* explained_;
  float tol_;
};

}  // namespace scenepose
