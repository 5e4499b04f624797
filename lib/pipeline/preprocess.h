// Scene preparation shared by every pipeline: depth -> organised cloud (metres) -> workspace
// crop -> support-plane removal -> voxel grid -> normals.
#pragma once

#include <optional>
#include <vector>

#include "absl/status/statusor.h"
#include "core/frame.h"
#include "geometry/depth_cloud.h"
#include "geometry/normals.h"
#include "geometry/support_plane.h"
#include "geometry/support_workspace.h"
#include "geometry/voxel_grid.h"
#include "registration/recognizer.h"

namespace scenepose {

struct PreprocessOptions {
  std::optional<Box3> workspace;  ///< camera-frame crop, metres; none = whole frame
  /// Keep only what stands on the support (above it, inside its outline plus a margin); no
  /// support found then means nothing to explain. Needs remove_support_plane.
  std::optional<SupportWorkspaceOptions> support_workspace;
  bool remove_support_plane = true;
  SupportPlaneOptions plane;
  /// The support must cover at least this fraction of the image's pixels to be removed, in
  /// [0, 1]. A table fills much of a table-top view; in a background-removed pile (LN-66) the
  /// largest plane is a few coplanar faces of parts and must be kept.
  double min_plane_image_fraction = 0.1;
  VoxelGridOptions voxel{0.004};   ///< scene sampling leaf, metres
  NormalOptions normals{0.01, 1};  ///< radius 0.01 m
  /// Build `points` (voxel grid and normals), which ObjRecRANSAC samples; the ppf recogniser
  /// samples the depth image itself and needs only the explainable pixels.
  bool scene_points = true;

  absl::Status Validate() const;
};

struct PreparedScene {
  Intrinsics intrinsics;
  DepthImage depth;  ///< measured depth, metres
  OrganizedCloud cloud;
  std::vector<uint8_t> explainable;  ///< per pixel: in workspace, above the plane, with depth
  SupportPlaneResult plane;
  SupportOutline outline;         ///< with support_workspace: the support's outline
  OrientedPoints points;          ///< downsampled explainable points with normals
  std::vector<int> point_pixels;  ///< per point: the linear index of a pixel it came from
  double plane_ms = 0.0, voxel_ms = 0.0, normals_ms = 0.0;

  /// A view for a recognizer over the whole prepared scene.
  RecognitionScene View() const {
    return RecognitionScene{&intrinsics, &depth, &explainable, &points};
  }
  /// The part of the scene whose pixels `keep` accepts (a class region of a segmentation):
  /// explainable pixels and points restricted to it.
  struct Region {
    std::vector<uint8_t> explainable;
    OrientedPoints points;
  };
  Region Restrict(const std::vector<uint8_t>& keep) const;
};

/// INVALID_ARGUMENT for an invalid frame (bad intrinsics, wrong sizes, no depth at all).
absl::StatusOr<PreparedScene> Preprocess(const Frame& frame, const PreprocessOptions& options);

}  // namespace scenepose
