// ICRA'16 Sec. V: non-maximum suppression of ObjRecRANSAC's hypotheses. The confidence of a
// pose q of model M in scene P is Q(q, M, P) = number of model vertices v with
// min_p |T(v, q) - p| < delta_D (Eq. 6, voxel-grid lookups); of two hypotheses whose
// projected 2-D masks intersect by more than half their union, the lower Q is dropped.
#pragma once

#include <vector>

#include "absl/status/statusor.h"
#include "core/detection.h"
#include "core/geometry_types.h"
#include "core/intrinsics.h"
#include "model/model_bundle.h"

namespace scenepose {

struct NmsOptions {
  double delta_d_m = 0.01;     ///< delta_D of Eq. 6, metres, > 0
  double max_iou = 0.5;        ///< projected-mask IoU above which the lower Q goes (Sec. V: 50 %), (0, 1]
  int max_vertices = 2000;     ///< model vertices tested per hypothesis (evenly subsampled), >= 1
  absl::Status Validate() const;
};

/// Q(q, M, P) of Eq. 6 for `model_points` at `pose` against `scene` (camera frame, metres).
class SceneGrid {
 public:
  SceneGrid(const std::vector<Vec3f>& scene, double delta_d_m);
  /// Whether some scene point lies within delta_D of p.
  bool Near(const Vec3f& p) const;
  int Q(const std::vector<Vec3f>& model_points, const Eigen::Isometry3d& pose, int max_vertices) const;

 private:
  double cell_;
  std::vector<std::vector<Vec3f>> cells_;
  std::vector<int64_t> keys_;  ///< sorted, parallel to cells_
  int64_t Key(int x, int y, int z) const;
};

struct NmsResult {
  std::vector<Detection> kept;  ///< by Q, highest first
  std::vector<int> q;           ///< Q of each kept detection
  int suppressed = 0;
};

/// Keeps the hypotheses that survive Sec. V's suppression (their scores unchanged).
absl::StatusOr<NmsResult> SuppressNonMaxima(const ModelBundle& bundle, std::vector<Detection> detections,
                                            const std::vector<Vec3f>& scene, const Intrinsics& k,
                                            const NmsOptions& options);

}  // namespace scenepose
