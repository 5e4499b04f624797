// Hypothesis verification, the same for every pipeline: each candidate pose is rendered into
// the frame and compared with the sensor's data (hypothesis_evidence.h); candidates that
// contradict the data (free-space violations) or that nothing supports are dropped; then the
// set that explains the scene best is chosen (global_selection.h, after Aldoma et al., ECCV
// 2012), or PCL's verifiers for comparison (pcl::GlobalHypothesesVerification, Aldoma's own
// implementation, and pcl::PapazovHV, the conflict graph of Papazov & Burschka); and each
// kept detection's score becomes the calibrated probability that it is correct.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/detection.h"
#include "core/frame.h"
#include "verification/calibration.h"
#include "verification/global_selection.h"
#include "verification/hypothesis_evidence.h"
#include "verification/verification_object.h"

namespace scenepose {

/// none: the recogniser's own output, raw scores (the papers' pipelines as published);
/// local: evidence, contradicting candidates dropped, calibrated scores, no selection;
/// global: local + the global selection (the default); pcl-go / pcl-papazov: PCL's
/// verifiers choose the set instead (comparison), scores calibrated as in global.
enum class VerificationMode { kNone, kLocal, kGlobal, kPclGo, kPclPapazov };
absl::StatusOr<VerificationMode> ParseVerificationMode(const std::string& name);
std::string VerificationModeName(VerificationMode m);

/// Parameters of PCL's verifiers (their units: metres).
struct PclVerifierOptions {
  double resolution_m = 0.005;          ///< scene and model voxel grid
  double inlier_threshold_m = 0.01;     ///< model point explained by a scene point this near
  double occlusion_threshold_m = 0.01;  ///< occlusion reasoning against the organised cloud
  double go_regularizer = 3.0;          ///< GO: outlier weight
  double go_clutter_regularizer = 5.0;  ///< GO: clutter weight
  double go_clutter_radius_m = 0.03;    ///< GO: clutter radius
  double papazov_support = 0.1;         ///< Papazov: least share of visible model points explained
  double papazov_penalty = 0.2;         ///< Papazov: largest share of outliers
  double papazov_conflict = 0.05;  ///< Papazov: shared points that make two hypotheses conflict
};

struct VerifierOptions {
  EvidenceOptions evidence;
  SelectionOptions selection;
  PclVerifierOptions pcl;
  /// Candidates with more of their observed pixels in free-space violation contradict the
  /// data and are dropped, in [0, 1].
  double max_violation_fraction = 0.3;
  int min_inlier_px = 30;  ///< candidates with fewer supporting pixels are dropped, >= 1
  int max_candidates =
      400;  ///< at most this many candidates (highest raw score) are rendered, >= 1
  absl::Status Validate() const;
};

struct VerificationInput {
  const Frame* frame = nullptr;
  /// Pixels objects may explain (workspace, above the support plane); empty = all.
  std::vector<uint8_t> explainable;
  std::map<int, const VerificationObject*> objects;  ///< by object id
  /// Scores become its probabilities (and candidates are weighed by them in the global
  /// selection); null: scores stay raw, every candidate weighs the same.
  const ScoreCalibration* calibration = nullptr;
  /// Per recogniser (Detection::recognizer), a calibration of its own, used instead of
  /// `calibration` for its candidates: one recogniser's raw score and features mean what its
  /// own validation candidates showed.
  std::map<std::string, const ScoreCalibration*> by_recognizer;
  /// The calibration of candidate `d` (null: none).
  const ScoreCalibration* CalibrationOf(const Detection& d) const {
    auto it = by_recognizer.find(d.recognizer);
    return it != by_recognizer.end() ? it->second : calibration;
  }
  int threads = 1;               ///< >= 1
  bool keep_candidates = false;  ///< also return every candidate with its features and verdict
};

struct VerificationOutput {
  /// Kept detections, highest score first: score = calibrated probability (or raw),
  /// raw_score = the recogniser's, verification_features filled, pixels = inliers.
  std::vector<Detection> detections;
  int candidates = 0;  ///< candidates rendered
  /// Every candidate's score is a calibrated probability (each had a calibration).
  bool calibrated = false;
  int contradicted = 0;  ///< dropped for violations or no support
  /// With keep_candidates: every candidate rendered (features, score = its candidate
  /// probability or raw score, no pixels) and its verdict: "kept", "contradicted" or "not
  /// selected".
  std::vector<Detection> all;
  std::vector<std::string> verdicts;
  double ms = 0.0;
};

/// INVALID_ARGUMENT for a candidate of an object without a VerificationObject or bad input.
absl::StatusOr<VerificationOutput> VerifyCandidates(const VerificationInput& input,
                                                    std::vector<Detection> candidates,
                                                    VerificationMode mode,
                                                    const VerifierOptions& options);

}  // namespace scenepose
