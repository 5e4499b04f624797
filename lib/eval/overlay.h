// Pictures for checking poses by eye: the colour frame with each detection's model rendered
// at its pose as a tinted silhouette with its outline and axes, its id and score beside it.
// In evaluation, correct detections are green, wrong ones red, and missed ground truth is a
// dashed outline; a label image, when given, is blended into a second panel beside it.
#pragma once

#include <Eigen/Geometry>
#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/frame.h"
#include "core/geometry_types.h"
#include "eval/model_points.h"

namespace scenepose {

struct OverlayItem {
  enum class Kind { kDetection, kCorrect, kWrong, kMissed };
  int object_id = 0;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  Kind kind = Kind::kDetection;
  std::string text;  ///< drawn beside the silhouette, e.g. "4 drill 0.87"
};

/// `models` supplies the meshes (or points) and diameters; items of unknown objects are drawn
/// as axes only. Without colour the depth is shown in grey.
absl::StatusOr<ColorImage> DrawOverlay(const Frame& frame,
                                       const std::vector<OverlayItem>& items,
                                       const std::map<int, EvalModel>& models,
                                       const LabelImage* labels = nullptr);

}  // namespace scenepose
