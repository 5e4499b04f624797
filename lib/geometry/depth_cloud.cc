#include "geometry/depth_cloud.h"

#include <algorithm>
#include <limits>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"

namespace scenepose {

absl::StatusOr<OrganizedCloud> BackProject(const DepthImage& depth, const Intrinsics& k) {
  SP_RETURN_IF_ERROR(k.Validate());
  if (depth.width != k.width || depth.height != k.height) {
    return absl::InvalidArgumentError(absl::StrCat("depth is ", depth.width, " x ", depth.height,
                                                   "; intrinsics say ", k.width, " x ", k.height));
  }
  OrganizedCloud c;
  c.width = depth.width;
  c.height = depth.height;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  c.points.assign(depth.size(), Vec3f(nan, nan, nan));
  const float ifx = static_cast<float>(1.0 / k.fx), ify = static_cast<float>(1.0 / k.fy);
  const float cx = static_cast<float>(k.cx), cy = static_cast<float>(k.cy);
  for (int v = 0; v < depth.height; ++v) {
    for (int u = 0; u < depth.width; ++u) {
      const float z = depth.at(u, v);
      if (!(z > 0.0f)) continue;
      c.points[static_cast<size_t>(v) * c.width + u] =
          Vec3f((u - cx) * z * ifx, (v - cy) * z * ify, z);
    }
  }
  return c;
}

DepthImage SubsampleDepth(const DepthImage& depth,
                          const Intrinsics& k,
                          int stride,
                          Intrinsics* small_k) {
  const int s = std::max(1, stride);
  Intrinsics& q = *small_k;
  q = k;
  q.width = (k.width + s - 1) / s;
  q.height = (k.height + s - 1) / s;
  q.fx /= s, q.fy /= s, q.cx /= s, q.cy /= s;
  DepthImage out(q.width, q.height, 0.0f);
  for (int y = 0; y < q.height; ++y)
    for (int x = 0; x < q.width; ++x) out.at(x, y) = depth.at(x * s, y * s);
  return out;
}

}  // namespace scenepose
