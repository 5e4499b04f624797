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
#include "segmentation/midlevel.h"
#include "textured/textured.h"
#include "verification/verifier.h"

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

/// The `midlevel` pipeline (ISRR'15): the baseline's preprocessing and registration, after
/// the sliding-window SVM segmentation; registration runs per predicted class region.
struct MidlevelSettings {
  MidlevelOptions segmentation;
  /// Strategy when the request names none: "B", "GB" or "GO" (ISRR'15 Sec. 3.2).
  std::string default_registration = "GO";
  /// Each class region is grown by this many pixels (within the explainable pixels) before
  /// registration, so that a part's border that windows gave to its neighbour still reaches
  /// its own class. 0 = the paper (registration on exactly the points labelled c). >= 0.
  int region_dilation_px = 0;
  std::string color_codebook = "midlevel/codebook_color.bin";  ///< relative to the bundle
  std::string shape_codebook = "midlevel/codebook_shape.bin";  ///< relative to the bundle
  std::string svm = "midlevel/svm.bin";                        ///< relative to the bundle
};

/// The `textured` pipeline (ICARCV'14): its options and the trained 3-D SIFT model file.
struct TexturedSettings {
  TexturedOptions options;
  /// Pose estimation per cluster when the request names none: "SORSAC" (Alg. 1) or "RANSAC"
  /// (the paper's comparison: uniform samples, same inlier test and budget).
  std::string default_registration = "SORSAC";
  std::string features = "textured/features.bin";  ///< relative to the bundle
};

/// Hypothesis verification and the calibrated score, the same for every pipeline (manifest
/// "verification"; its "calibration" object holds one ScoreCalibration per pipeline).
struct VerificationSettings {
  VerifierOptions options;
  VerificationObjectOptions objects;
  /// Verification when the request names none: "none", "local", "global", "pcl-go",
  /// "pcl-papazov" (verifier.h).
  std::string default_mode = "global";
};

/// "SORSAC" or "RANSAC"; INVALID_ARGUMENT otherwise.
absl::StatusOr<PoseSampler> ParsePoseSampler(const std::string& name);

std::string SettingsToJson(const BaselineSettings& s);
std::string TexturedSettingsToJson(const TexturedSettings& s);
absl::StatusOr<TexturedSettings> TexturedSettingsFromJson(const std::string& json_text);
std::string MidlevelSettingsToJson(const MidlevelSettings& s);
/// Missing keys keep their defaults; unknown keys are INVALID_ARGUMENT.
absl::StatusOr<MidlevelSettings> MidlevelSettingsFromJson(const std::string& json_text);
/// Missing keys keep their defaults; unknown keys are INVALID_ARGUMENT (typos stay visible).
absl::StatusOr<BaselineSettings> SettingsFromJson(const std::string& json_text);
std::string VerificationSettingsToJson(const VerificationSettings& s);
/// Missing keys keep their defaults; unknown keys are INVALID_ARGUMENT.
absl::StatusOr<VerificationSettings> VerificationSettingsFromJson(const std::string& json_text);

}  // namespace scenepose
