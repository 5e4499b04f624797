// Hypothesis verification and the calibrated score, the same for every pipeline: the
// manifest's "verification" object (its "calibration" object holds one ScoreCalibration per
// pipeline, keyed by the pipeline's name).
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "verification/verification_object.h"
#include "verification/verifier.h"

namespace scenepose {

struct VerificationSettings {
  VerifierOptions options;
  VerificationObjectOptions objects;
  /// Verification when the request names none (verifier.h): none, local, global, pcl-go,
  /// pcl-papazov.
  VerificationMode default_mode = VerificationMode::kGlobal;
};

std::string VerificationSettingsToJson(const VerificationSettings& s);
/// Missing keys keep their defaults; unknown keys are INVALID_ARGUMENT.
absl::StatusOr<VerificationSettings> VerificationSettingsFromJson(const std::string& json_text);

}  // namespace scenepose
