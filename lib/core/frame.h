// One RGB-D frame in lib units (depth in metres).
#pragma once

#include <Eigen/Geometry>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "core/image.h"
#include "core/intrinsics.h"

namespace scenepose {

struct Frame {
  std::string frame_id;
  double timestamp_s = 0.0;  ///< capture time, seconds since the epoch (0 = unknown)
  Intrinsics intrinsics;     ///< of the depth image
  DepthImage depth;          ///< metres, 0 = no measurement; size = intrinsics size
  /// Colour registered to the depth image (same size), or empty. Frames whose colour camera
  /// differs are registered at the io/server boundary.
  ColorImage color;
  /// The camera's pose in the robot's base (or a map) frame, p_world = T * p_camera, metres;
  /// from the robot's kinematics. Unset: poses are answered in the camera frame only.
  std::optional<Eigen::Isometry3d> camera_to_world;

  /// INVALID_ARGUMENT when intrinsics are bad, depth is missing or has the wrong size,
  /// holds negative or non-finite values, colour has the wrong size, or camera_to_world is not a
  /// finite rigid transform (rotation orthonormal within 1e-4, determinant +1).
  absl::Status Validate() const;
  /// Number of pixels with a depth measurement.
  size_t ValidDepthCount() const;
};

/// OK when `T` is a finite rigid transform (rotation orthonormal within 1e-4, det +1,
/// translation within 10 km); INVALID_ARGUMENT naming `what` otherwise.
absl::Status ValidateRigid(const Eigen::Isometry3d& T, const std::string& what);

}  // namespace scenepose
