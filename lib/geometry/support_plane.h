// The dominant support plane (table, floor) by RANSAC, and the points above it.
#pragma once

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry_types.h"

namespace scenepose {

struct SupportPlaneOptions {
  double inlier_distance_m = 0.01;  ///< RANSAC inlier band half-width, metres, > 0
  int iterations = 200;             ///< RANSAC samples, >= 1
  /// A plane must hold at least this fraction of the points to count, in (0, 1].
  double min_inlier_fraction = 0.1;
  /// Points kept when their signed distance above the plane (towards the camera) exceeds
  /// this, metres (ICARCV'14 Eq. 1 uses v_tau = 0.005).
  double keep_above_m = 0.01;
  /// At most this many points score each hypothesis (a deterministic subsample), >= 100.
  int max_scoring_points = 4000;
  uint64_t seed = 1;  ///< RANSAC sampling seed

  absl::Status Validate() const;
};

struct SupportPlaneResult {
  bool found = false;
  /// Plane n . p + d = 0 with unit n pointing towards the camera (n . (0 - p) > 0).
  Eigen::Vector3f normal = Eigen::Vector3f::UnitZ();
  float d = 0.0f;
  int inliers = 0;            ///< points within inlier_distance_m, higher is better
  std::vector<int> kept;      ///< indices of points above the plane (all points if !found)
  float SignedDistance(const Vec3f& p) const { return normal.dot(p) + d; }
};

/// Finds the plane with most inliers among `points` (finite points only) and refines it by
/// least squares on its inliers. Finding no plane is a result (found = false), not an error.
absl::StatusOr<SupportPlaneResult> FindSupportPlane(const std::vector<Vec3f>& points,
                                                    const SupportPlaneOptions& options);

}  // namespace scenepose
