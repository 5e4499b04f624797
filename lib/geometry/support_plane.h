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
  /// A support has (almost) nothing behind it: a plane with more than this fraction of the
  /// points beyond it (seen through it) is not a support, e.g. the top face of one part in a
  /// background-removed pile (LN-66), in [0, 1].
  double max_behind_fraction = 0.3;
  /// A support is wide: its inliers must span at least this along both in-plane axes
  /// (2nd to 98th percentile), metres, >= 0. A 24 x 5.5 cm face of a part does not.
  double min_extent_m = 0.15;
  /// Points kept when their signed distance above the plane (towards the camera) exceeds
  /// this, metres (ICARCV'14 Eq. 1 uses v_tau = 0.005).
  double keep_above_m = 0.01;
  /// At most this many points score each hypothesis (a deterministic subsample), >= 100.
  int max_scoring_points = 4000;
  /// At most this many points (a deterministic subsample) refine the best plane by least
  /// squares and measure its extent; the inlier count and the kept points use all. 0 = all
  /// points, else >= 100. (The textured pipeline uses 40,000; on the clutter preset baseline
  /// lost 1.2 F with it, 0.243 +- 0.012 against 0.255 +- 0.014 over 4 trials, so 0 stays the
  /// default.)
  int max_fit_points = 0;
  uint64_t seed = 1;  ///< RANSAC sampling seed

  absl::Status Validate() const;
};

struct SupportPlaneResult {
  bool found = false;
  /// Plane n . p + d = 0 with unit n pointing towards the camera (n . (0 - p) > 0).
  Eigen::Vector3f normal = Eigen::Vector3f::UnitZ();
  float d = 0.0f;
  int inliers = 0;        ///< points within inlier_distance_m, higher is better
  std::vector<int> kept;  ///< indices of points above the plane (all points if !found)
  float SignedDistance(const Vec3f& p) const { return normal.dot(p) + d; }
};

/// Finds the plane with most inliers among `points` (finite points only) and refines it by
/// least squares on its inliers. Finding no plane is a result (found = false), not an error.
absl::StatusOr<SupportPlaneResult> FindSupportPlane(const std::vector<Vec3f>& points,
                                                    const SupportPlaneOptions& options);

}  // namespace scenepose
