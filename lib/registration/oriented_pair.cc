#include "registration/oriented_pair.h"

#include <algorithm>
#include <cmath>

namespace scenepose {
namespace {
float Angle(const Vec3f& a, const Vec3f& b) { return std::acos(std::clamp(a.dot(b), -1.0f, 1.0f)); }
}  // namespace

bool DescribePair(const Vec3f& pu,
                  const Vec3f& nu,
                  const Vec3f& pv,
                  const Vec3f& nv,
                  const PairLimits& limits,
                  PairDescriptor* desc,
                  PairFrame* frame) {
  Vec3f d = pv - pu;
  const float len = d.norm();
  if (len < 1e-9f) return false;
  d /= len;
  const float a0 = Angle(nu, nv), a1 = Angle(nu, d), a2 = Angle(nv, -d);
  const float half_pi = static_cast<float>(M_PI / 2);
  if (a0 < limits.max_coplanarity_rad && std::abs(a1 - half_pi) < limits.max_coplanarity_rad &&
      std::abs(a2 - half_pi) < limits.max_coplanarity_rad) {
    return false;
  }
  if (a1 < limits.min_normal_line_rad ||
      a1 > static_cast<float>(M_PI) - limits.min_normal_line_rad) {
    return false;
  }
  desc->a[0] = a0;
  desc->a[1] = a1;
  desc->a[2] = a2;
  const Vec3f y = (nu - nu.dot(d) * d).normalized();
  frame->R.col(0) = d;
  frame->R.col(1) = y;
  frame->R.col(2) = d.cross(y);
  frame->origin = 0.5f * (pu + pv);
  return true;
}

}  // namespace scenepose
