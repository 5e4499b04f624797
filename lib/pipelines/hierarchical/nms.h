// ICRA'16 Sec. V: non-maximum suppression of ObjRecRANSAC's hypotheses. The confidence of a
// pose q of model M in scene P is Q(q, M, P) = number of model vertices v with
// min_p |T(v, q) - p| < delta_D (Eq. 6, voxel-grid lookups); of two hypotheses whose
// projected 2-D masks intersect by more than half their union, the lower Q is dropped.
#pragma once

#include <vector>

#include "absl/status/statusor.h"
#include "core/detection.h"
#include "core/geometry_types.h"
#include "core/image.h"
#include "core/intrinsics.h"
#include "model/model_bundle.h"

namespace scenepose {

struct NmsOptions {
  double delta_d_m = 0.01;  ///< delta_D of Eq. 6, metres, > 0
  double max_iou = 0.5;  ///< projected-mask IoU above which the lower Q goes (Sec. V: 50 %), (0, 1]
  int max_vertices = 2000;  ///< model vertices tested per hypothesis (evenly subsampled), >= 1
  /// Ours (ICRA'16 has no such test): a hypothesis is dropped before the suppression when less
  /// than this share of its visible pixels (rendered depth within delta_D of the frame's) lie in
  /// its own class region of the segmentation. In [0, 1]; 0 = off.
  double min_class_share = 0.0;
  absl::Status Validate() const;
};

/// Q(q, M, P) of Eq. 6 for `model_points` at `pose` against `scene` (camera frame, metres).
class SceneGrid {
 public:
  SceneGrid(const std::vector<Vec3f>& scene, double delta_d_m);
  /// Whether some scene point lies within delta_D of p.
  bool Near(const Vec3f& p) const;
  int Q(const std::vector<Vec3f>& model_points,
        const Eigen::Isometry3d& pose,
        int max_vertices) const;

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
  int inconsistent = 0;  ///< dropped by min_class_share
};

/// The share of a hypothesis' visible pixels (its rendered depth within `delta_d_m` of
/// `depth`'s) whose label is its object id; 0 when no pixel is visible.
double ClassShare(const DepthImage& rendered,
                  const DepthImage& depth,
                  const LabelImage& labels,
                  int object_id,
                  double delta_d_m);

/// Keeps the hypotheses that survive Sec. V's suppression (their scores unchanged). With
/// `options.min_class_share` > 0, `depth` and `labels` (the frame's, the segmentation's class
/// regions) must be given and the same size as `k`.
absl::StatusOr<NmsResult> SuppressNonMaxima(const ModelBundle& bundle,
                                            std::vector<Detection> detections,
                                            const std::vector<Vec3f>& scene,
                                            const Intrinsics& k,
                                            const NmsOptions& options,
                                            const DepthImage* depth = nullptr,
                                            const LabelImage* labels = nullptr);

}  // namespace scenepose
