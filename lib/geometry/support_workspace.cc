#include "geometry/support_workspace.h"

#include <algorithm>
#include <cmath>

namespace scenepose {
namespace {

float Cross(const Eigen::Vector2f& o, const Eigen::Vector2f& a, const Eigen::Vector2f& b) {
  return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
}

/// Andrew's monotone chain: the convex hull, counter-clockwise, no repeated end point.
std::vector<Eigen::Vector2f> ConvexHull(std::vector<Eigen::Vector2f> p) {
  std::sort(p.begin(), p.end(), [](const Eigen::Vector2f& a, const Eigen::Vector2f& b) {
    return a.x() != b.x() ? a.x() < b.x() : a.y() < b.y();
  });
  p.erase(std::unique(p.begin(), p.end()), p.end());
  if (p.size() < 3) return p;
  std::vector<Eigen::Vector2f> h(2 * p.size());
  size_t k = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    while (k >= 2 && Cross(h[k - 2], h[k - 1], p[i]) <= 0) --k;
    h[k++] = p[i];
  }
  for (size_t i = p.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && Cross(h[k - 2], h[k - 1], p[i - 1]) <= 0) --k;
    h[k++] = p[i - 1];
  }
  h.resize(k - 1);
  return h;
}

}  // namespace

absl::Status SupportWorkspaceOptions::Validate() const {
  if (!(margin_m >= 0.0) || !(max_height_m > 0.0))
    return absl::InvalidArgumentError(
        "support workspace: margin_m must be >= 0 and max_height_m > 0");
  return absl::OkStatus();
}

SupportOutline SupportOutline::Of(const SupportPlaneResult& plane,
                                  const std::vector<Vec3f>& points,
                                  double inlier_distance_m) {
  SupportOutline o;
  if (!plane.found) return o;
  o.normal_ = plane.normal.normalized();
  o.d_ = plane.d;
  // An in-plane basis.
  const Eigen::Vector3f a =
      std::abs(o.normal_.x()) < 0.9f ? Eigen::Vector3f::UnitX() : Eigen::Vector3f::UnitY();
  o.u_ = o.normal_.cross(a).normalized();
  o.v_ = o.normal_.cross(o.u_);
  std::vector<Eigen::Vector2f> pts;
  for (const auto& p : points) {
    if (!p.allFinite() || std::abs(plane.SignedDistance(p)) > inlier_distance_m) continue;
    pts.push_back(o.InPlane(p));
  }
  if (pts.size() < 3) return o;
  o.hull_ = ConvexHull(std::move(pts));
  return o;
}

bool SupportOutline::Contains(const Vec3f& p,
                              double above_m,
                              const SupportWorkspaceOptions& opt) const {
  if (empty()) return false;
  const float h = normal_.dot(p) + d_;
  if (!(h > above_m) || h > opt.max_height_m) return false;
  const Eigen::Vector2f q = InPlane(p);
  // Inside the hull grown by the margin: no edge has q farther than the margin outside it.
  const float margin = static_cast<float>(opt.margin_m);
  for (size_t i = 0; i < hull_.size(); ++i) {
    const Eigen::Vector2f& a = hull_[i];
    const Eigen::Vector2f& b = hull_[(i + 1) % hull_.size()];
    const Eigen::Vector2f e = b - a;
    const float len = e.norm();
    if (len <= 0.0f) continue;
    // Counter-clockwise: the outside of edge a->b is to its right.
    const float outside = (e.x() * (q.y() - a.y()) - e.y() * (q.x() - a.x())) / -len;
    if (outside > margin) return false;
  }
  return true;
}

double SupportOutline::area_m2() const {
  double a = 0.0;
  for (size_t i = 0; i < hull_.size(); ++i) {
    const Eigen::Vector2f& p = hull_[i];
    const Eigen::Vector2f& q = hull_[(i + 1) % hull_.size()];
    a += p.x() * q.y() - q.x() * p.y();
  }
  return 0.5 * std::abs(a);
}

}  // namespace scenepose
