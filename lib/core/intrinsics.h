// Pinhole camera intrinsics.
#pragma once

#include <Eigen/Core>

#include "absl/status/status.h"

namespace scenepose {

struct Intrinsics {
  double fx = 525.0;  ///< focal length along x, pixels, > 0
  double fy = 525.0;  ///< focal length along y, pixels, > 0
  double cx = 319.5;  ///< principal point x, pixels, in [0, width)
  double cy = 239.5;  ///< principal point y, pixels, in [0, height)
  int width = 640;    ///< pixels, > 0
  int height = 480;   ///< pixels, > 0

  /// The project's default camera (Kinect-like): 640 x 480, f = 525, c = (319.5, 239.5).
  static Intrinsics Default() { return Intrinsics{}; }

  /// INVALID_ARGUMENT for zero, negative or non-finite values, or a size above 8192 pixels.
  absl::Status Validate() const;

  /// Pixel coordinates (u, v) of a camera-frame point with z > 0.
  Eigen::Vector2d Project(const Eigen::Vector3d& p) const {
    return {fx * p.x() / p.z() + cx, fy * p.y() / p.z() + cy};
  }
  /// Camera-frame point at pixel (u, v) and depth z (metres).
  Eigen::Vector3d BackProject(double u, double v, double z) const {
    return {(u - cx) * z / fx, (v - cy) * z / fy, z};
  }
  /// The same camera with the image scaled by `s` (e.g. 0.2 for 1/5 resolution).
  Intrinsics Scaled(double s) const;
};

}  // namespace scenepose
