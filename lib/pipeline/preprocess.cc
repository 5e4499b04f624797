#include "pipeline/preprocess.h"

#include <chrono>

#include "core/status_macros.h"
#include "core/timing.h"

namespace scenepose {
absl::Status PreprocessOptions::Validate() const {
  SP_RETURN_IF_ERROR(plane.Validate());
  SP_RETURN_IF_ERROR(voxel.Validate());
  SP_RETURN_IF_ERROR(normals.Validate());
  if (!(min_plane_image_fraction >= 0.0 && min_plane_image_fraction <= 1.0)) {
    return absl::InvalidArgumentError("min_plane_image_fraction must be in [0, 1]");
  }
  if (support_workspace) {
    SP_RETURN_IF_ERROR(support_workspace->Validate());
    if (!remove_support_plane)
      return absl::InvalidArgumentError("support workspace needs remove_support_plane");
  }
  if (workspace && !(workspace->min.array() < workspace->max.array()).all()) {
    return absl::InvalidArgumentError("workspace box: min must be below max on every axis");
  }
  return absl::OkStatus();
}

absl::StatusOr<PreparedScene> Preprocess(const Frame& frame, const PreprocessOptions& o) {
  SP_RETURN_IF_ERROR(o.Validate());
  SP_RETURN_IF_ERROR(frame.Validate());
  if (frame.ValidDepthCount() == 0) {
    return absl::InvalidArgumentError("frame: depth image has no valid measurement");
  }
  PreparedScene s;
  s.intrinsics = frame.intrinsics;
  s.depth = frame.depth;
  SP_ASSIGN_OR_RETURN(s.cloud, BackProject(frame.depth, frame.intrinsics));

  auto t = Now();
  std::vector<int> candidates;  // pixel indices inside the workspace
  for (size_t i = 0; i < s.cloud.points.size(); ++i) {
    if (!s.cloud.valid(i)) continue;
    if (o.workspace && !o.workspace->Contains(s.cloud.points[i])) continue;
    candidates.push_back(static_cast<int>(i));
  }
  s.explainable.assign(s.cloud.points.size(), 0);
  std::vector<int> kept_pixels = candidates;
  if (o.remove_support_plane && !candidates.empty()) {
    std::vector<Vec3f> pts;
    pts.reserve(candidates.size());
    for (int i : candidates) pts.push_back(s.cloud.points[i]);
    SP_ASSIGN_OR_RETURN(s.plane, FindSupportPlane(pts, o.plane));
    if (s.plane.found && s.plane.inliers < o.min_plane_image_fraction * s.cloud.points.size()) {
      s.plane = SupportPlaneResult{};  // too small to be the support: keep everything
    } else {
      kept_pixels.clear();
      for (int k : s.plane.kept) kept_pixels.push_back(candidates[k]);
    }
    if (o.support_workspace) {
      // Only what stands on the support; without one, nothing.
      s.outline = SupportOutline::Of(s.plane, pts, o.plane.inlier_distance_m);
      std::vector<int> on_support;
      for (int i : kept_pixels)
        if (s.outline.Contains(s.cloud.points[i], o.plane.keep_above_m, *o.support_workspace))
          on_support.push_back(i);
      kept_pixels = std::move(on_support);
    }
  }
  for (int i : kept_pixels) s.explainable[i] = 1;
  s.plane_ms = MsSince(t);

  if (!o.scene_points) return s;
  t = Now();
  OrientedPoints fg;
  fg.points.reserve(kept_pixels.size());
  for (int i : kept_pixels) fg.points.push_back(s.cloud.points[i]);
  SP_ASSIGN_OR_RETURN(VoxelGridResult vox, VoxelDownsample(fg, o.voxel));
  s.voxel_ms = MsSince(t);

  t = Now();
  s.points.points = std::move(vox.cloud.points);
  SP_ASSIGN_OR_RETURN(s.points.normals, EstimateNormals(s.points.points, o.normals));
  for (int k : KeepWithNormals(&s.points))
    s.point_pixels.push_back(kept_pixels[vox.representative[k]]);
  s.normals_ms = MsSince(t);
  return s;
}

PreparedScene::Region PreparedScene::Restrict(const std::vector<uint8_t>& keep) const {
  Region r;
  r.explainable.assign(explainable.size(), 0);
  for (size_t i = 0; i < explainable.size(); ++i) r.explainable[i] = explainable[i] && keep[i];
  for (size_t i = 0; i < points.size(); ++i) {
    if (!keep[point_pixels[i]]) continue;
    r.points.points.push_back(points.points[i]);
    r.points.normals.push_back(points.normals[i]);
  }
  return r;
}

}  // namespace scenepose
