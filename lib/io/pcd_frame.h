// Organised PCD frames (as PCL's OpenNI grabber writes them) read as lib Frames.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "core/frame.h"
#include "geometry/depth_cloud.h"

namespace scenepose {

struct PcdFrameOptions {
  /// Largest allowed mean reprojection error of the points under the given intrinsics,
  /// pixels, > 0. Guards against reading a frame with the wrong camera.
  double max_reprojection_px = 1.0;
};

/// Reads an organised PCD (width x height = intrinsics size, fields x y z and optionally
/// rgb/rgba, metres). Depth is the points' z; colour, when present, is registered.
/// INVALID_ARGUMENT when the cloud is unorganised, the wrong size, or does not fit the
/// intrinsics.
/// The points of an organised PCD as they are (NaN where invalid), metres, with colours
/// when the file has them.
struct OrganizedPcd {
  OrganizedCloud cloud;
  ColorImage color;  ///< empty without rgb / rgba fields
};
absl::StatusOr<OrganizedPcd> LoadOrganizedPcd(const std::string& path);

absl::StatusOr<Frame> LoadPcdFrame(const std::string& path,
                                   const Intrinsics& intrinsics,
                                   const PcdFrameOptions& options = {});

}  // namespace scenepose
