#include "registration/recognizer.h"

namespace scenepose {

absl::Status RecognitionScene::Validate() const {
  if (intrinsics == nullptr || depth == nullptr || explainable == nullptr || points == nullptr) {
    return absl::InvalidArgumentError(
        "recognition scene: missing intrinsics, depth, mask or points");
  }
  if (depth->width != intrinsics->width || depth->height != intrinsics->height ||
      explainable->size() != depth->size()) {
    return absl::InvalidArgumentError(
        "recognition scene: depth, mask and intrinsics differ in size");
  }
  if (!points->has_normals() && !points->empty()) {
    return absl::InvalidArgumentError("recognition scene: points need normals");
  }
  return absl::OkStatus();
}

absl::StatusOr<double> Recognizer::RawScore(const RecognitionScene&,
                                            int,
                                            const Eigen::Isometry3d&) const {
  return absl::UnimplementedError("recognizer " + name() +
                                  " cannot score a given pose; name orr or ppf");
}

}  // namespace scenepose
