// One RGB-D frame in lib units (depth in metres).
#pragma once

#include <string>

#include <Eigen/Geometry>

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

  /// INVALID_ARGUMENT when intrinsics are bad, depth is missing or has the wrong size,
  /// holds negative or non-finite values, or colour has the wrong size.
  absl::Status Validate() const;
  /// Number of pixels with a depth measurement.
  size_t ValidDepthCount() const;
};

}  // namespace scenepose
