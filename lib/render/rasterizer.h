// CPU z-buffer renderer: meshes (with per-vertex colours, or a UV texture sampled bilinearly)
// and point models (as oriented splats) at given poses -> depth (metres), colour and per-pixel
// instance ids.
#pragma once

#include <Eigen/Geometry>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry_types.h"
#include "core/image.h"
#include "core/intrinsics.h"

namespace scenepose {

struct RenderObject {
  const Mesh* mesh = nullptr;              ///< triangles; or
  const OrientedPoints* points = nullptr;  ///< a point model, drawn as oriented discs
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  ///< object-to-camera, metres
  int instance_id = 1;  ///< written to RenderResult::instance, > 0
  /// Splat disc radius, metres; 0 = 1.5 x the median spacing of the points.
  double splat_radius_m = 0.0;
  Rgb8 default_color{180, 180, 180};  ///< where the model has no colours
};

struct RenderOptions {
  double near_m = 0.05;  ///< near clipping plane, metres, > 0
  double far_m = 20.0;   ///< farther surfaces are not drawn, metres, > near_m
  Rgb8 background{0, 0, 0};
  /// Lambertian shading with a light in the camera frame (direction towards the light).
  bool shade = true;
  Eigen::Vector3f light_dir = Eigen::Vector3f(-0.3f, -0.6f, -1.0f).normalized();
  float ambient = 0.35f;  ///< ambient share of the shading, in [0, 1]
  /// Skip splats whose normal faces away from the camera (closed, outward-oriented models).
  bool cull_backfacing_splats = true;

  absl::Status Validate() const;
};

struct RenderResult {
  DepthImage depth;  ///< metres, 0 where nothing was drawn
  ColorImage color;
  Image<int32_t> instance;  ///< instance_id of the nearest surface, 0 = none
  Image<Vec3f> normal;      ///< camera-frame unit normal of the nearest surface
};

absl::StatusOr<RenderResult> Render(const std::vector<RenderObject>& objects,
                                    const Intrinsics& intrinsics,
                                    const RenderOptions& options = {});

/// Median nearest-neighbour spacing of a point set (over a deterministic subsample), metres.
double MedianSpacing(const std::vector<Vec3f>& points);

}  // namespace scenepose
