// A workspace from the support itself: keep only what stands on the dominant support plane,
// i.e. above it (up to a height) and inside its outline plus a margin, so clutter beside or
// behind a table (shelves, walls, the floor) cannot produce objects.
#pragma once

#include <vector>

#include "absl/status/status.h"
#include "core/geometry_types.h"
#include "geometry/support_plane.h"

namespace scenepose {

struct SupportWorkspaceOptions {
  double margin_m = 0.03;     ///< the outline grows by this, metres, >= 0
  double max_height_m = 0.5;  ///< points higher above the support are outside, metres, > 0

  absl::Status Validate() const;
};

/// The convex outline of the support's inlier points, in the plane's own 2-D frame.
class SupportOutline {
 public:
  /// `points` are the candidate points the plane was found among; its inliers (within
  /// `inlier_distance_m`) form the outline. Empty (Contains() false) without a plane.
  static SupportOutline Of(const SupportPlaneResult& plane,
                           const std::vector<Vec3f>& points,
                           double inlier_distance_m);

  /// Above the plane by more than `above_m` and at most max_height_m, and within margin_m of
  /// the outline (measured in the plane).
  bool Contains(const Vec3f& p, double above_m, const SupportWorkspaceOptions& o) const;
  bool empty() const { return hull_.size() < 3; }
  /// Area inside the outline, m^2.
  double area_m2() const;
  /// Corners of the outline, counter-clockwise, plane coordinates (metres).
  const std::vector<Eigen::Vector2f>& hull() const { return hull_; }

 private:
  Eigen::Vector2f InPlane(const Vec3f& p) const { return {u_.dot(p), v_.dot(p)}; }
  Eigen::Vector3f normal_ = Eigen::Vector3f::UnitZ();
  float d_ = 0.0f;
  Eigen::Vector3f u_ = Eigen::Vector3f::UnitX(), v_ = Eigen::Vector3f::UnitY();
  std::vector<Eigen::Vector2f> hull_;
};

}  // namespace scenepose
