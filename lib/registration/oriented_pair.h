// Oriented point pairs: the ISRR'15 Eq. (1) descriptor and the local frame that turns a
// matched model/scene pair into a rigid transform (Papazov & Burschka, ACCV 2010, Sec. 3).
#pragma once

#include <Eigen/Geometry>

#include "core/geometry_types.h"

namespace scenepose {

/// f(u, v) = (angle(n_u, n_v), angle(n_u, p_v - p_u), angle(n_v, p_u - p_v)), radians; the
/// fourth component, |p_u - p_v|, is fixed to the pair width by sampling.
struct PairDescriptor {
  float a[3];
};

/// A right-handed frame: x along p_v - p_u, y the part of n_u orthogonal to x, origin at the
/// pair's midpoint. R's columns are the axes.
struct PairFrame {
  Eigen::Matrix3f R;
  Vec3f origin;
};

struct PairLimits {
  /// Pairs whose normals are both within this angle of being parallel to each other and
  /// perpendicular to the connecting line lie in one plane and say little; they are skipped.
  float max_coplanarity_rad = 0.0524f;  // 3 degrees
  /// n_u must make at least this angle with the connecting line, or y is undefined.
  float min_normal_line_rad = 0.2f;
};

/// False for degenerate pairs (coincident points, coplanar, n_u along the line).
bool DescribePair(const Vec3f& pu,
                  const Vec3f& nu,
                  const Vec3f& pv,
                  const Vec3f& nv,
                  const PairLimits& limits,
                  PairDescriptor* desc,
                  PairFrame* frame);

/// The transform taking the model pair's frame onto the scene pair's frame.
inline Eigen::Isometry3f AlignFrames(const PairFrame& model, const PairFrame& scene) {
  Eigen::Isometry3f T = Eigen::Isometry3f::Identity();
  T.linear() = scene.R * model.R.transpose();
  T.translation() = scene.origin - T.linear() * model.origin;
  return T;
}

}  // namespace scenepose
