// Settings of the pipelines as stored in a bundle's manifest.json ("pipelines" object), so a
// trained bundle carries the settings it was trained with.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "pipeline/preprocess.h"
#include "pipeline/registration_strategy.h"
#include "registration/model_library.h"
#include "registration/obj_rec_ransac.h"
#include "registration/pcl_obj_rec_ransac.h"

namespace scenepose {

/// The `baseline` pipeline (ISRR'15 Table 1 NS+B): no segmentation, ObjRecRANSAC once over
/// the cloud left after support-plane removal.
struct BaselineSettings {
  PreprocessOptions preprocess;
  ModelLibraryOptions library;
  ObjRecRansacOptions orr;
  PclObjRecRansacOptions pcl;
  StrategyOptions strategy;  ///< GB / GO (ISRR'15 Eq. 7)
  /// Pixels whose measured depth is within this of a detection's rendered surface are
  /// labelled with its object id, metres.
  double label_tolerance_m = 0.01;
};

std::string SettingsToJson(const BaselineSettings& s);
/// Missing keys keep their defaults; unknown keys are INVALID_ARGUMENT (typos stay visible).
absl::StatusOr<BaselineSettings> SettingsFromJson(const std::string& json_text);

}  // namespace scenepose
