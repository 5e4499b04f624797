// Depth image -> organised point cloud in the camera frame (metres).
#pragma once

#include <vector>

#include "absl/status/statusor.h"
#include "core/frame.h"
#include "core/geometry_types.h"

namespace scenepose {

/// One point per pixel, row-major; pixels without depth hold NaN.
struct OrganizedCloud {
  int width = 0;
  int height = 0;
  std::vector<Vec3f> points;

  bool valid(size_t i) const { return points[i].z() > 0.0f; }  // NaN compares false
  const Vec3f& at(int u, int v) const { return points[static_cast<size_t>(v) * width + u]; }
};

/// Back-projects every pixel with depth: p = ((u - cx) z / fx, (v - cy) z / fy, z).
/// INVALID_ARGUMENT when the depth size differs from the intrinsics or they are invalid.
absl::StatusOr<OrganizedCloud> BackProject(const DepthImage& depth, const Intrinsics& k);

/// Every `stride`-th pixel of every `stride`-th row of `depth` (of camera `k`, stride >= 1) as
/// a small image: its pixel (x, y) is the full image's (stride x, stride y), and `*small_k`
/// its camera (focal lengths and principal point divided by the stride).
DepthImage SubsampleDepth(const DepthImage& depth,
                          const Intrinsics& k,
                          int stride,
                          Intrinsics* small_k);

}  // namespace scenepose
