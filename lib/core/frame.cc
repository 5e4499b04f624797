#include "core/frame.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"

namespace scenepose {

absl::Status Frame::Validate() const {
  SP_RETURN_IF_ERROR(intrinsics.Validate());
  if (depth.empty()) {
    return absl::InvalidArgumentError("frame: depth image is empty; expected " +
                                      std::to_string(intrinsics.width) + " x " +
                                      std::to_string(intrinsics.height) + " pixels");
  }
  if (depth.width != intrinsics.width || depth.height != intrinsics.height ||
      depth.data.size() != static_cast<size_t>(depth.width) * depth.height) {
    return absl::InvalidArgumentError(absl::StrCat("frame: depth is ", depth.width, " x ",
                                                   depth.height, "; intrinsics say ",
                                                   intrinsics.width, " x ", intrinsics.height));
  }
  for (float z : depth.data) {
    if (!std::isfinite(z) || z < 0.0f) {
      return absl::InvalidArgumentError(
          absl::StrCat("frame: depth holds ", z, "; expected finite values >= 0 metres"));
    }
  }
  if (!color.empty() && (color.width != depth.width || color.height != depth.height)) {
    return absl::InvalidArgumentError(absl::StrCat("frame: colour is ", color.width, " x ",
                                                   color.height, "; expected the depth size ",
                                                   depth.width, " x ", depth.height));
  }
  if (camera_to_world.has_value())
    SP_RETURN_IF_ERROR(ValidateRigid(*camera_to_world, "frame: camera_to_world"));
  return absl::OkStatus();
}

absl::Status ValidateRigid(const Eigen::Isometry3d& T, const std::string& what) {
  if (!T.matrix().allFinite()) return absl::InvalidArgumentError(what + " holds non-finite values");
  const Eigen::Matrix3d R = T.linear();
  const double off = (R * R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (off > 1e-4 || R.determinant() < 0.0) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": rotation is not orthonormal with determinant +1 (|R R^T - I| = ", off,
                     ", det ", R.determinant(), ")"));
  }
  if (T.translation().cwiseAbs().maxCoeff() > 1e4) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": translation beyond 10 km"));
  }
  return absl::OkStatus();
}

size_t Frame::ValidDepthCount() const {
  size_t n = 0;
  for (float z : depth.data) n += z > 0.0f;
  return n;
}

}  // namespace scenepose
