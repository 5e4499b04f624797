// The calibrated score: Detection.score = the estimated probability that the detection is
// correct by the seeds' criterion (ISRR'15 Eq. 8), from its verification features and raw
// recogniser score, by logistic regression fitted when the bundle is trained (on rendered
// validation frames of the bundle's own objects) and stored in the bundle. Also the
// measures of how well a score is calibrated: expected calibration error and the reliability
// diagram.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/image.h"
#include "verification/hypothesis_evidence.h"

namespace scenepose {

/// Every feature verification computes, in a fixed order (FeatureNames()); a calibration
/// uses those it was fitted on, by name.
std::vector<double> CalibrationFeatures(const VerificationFeatures& f,
                                        double raw_score,
                                        bool has_color);
const std::vector<std::string>& FeatureNames();
/// The features whose distribution for correct candidates does not move between rendered
/// Kinect-model frames and a real Kinect frame: the default of the candidate model.
const std::vector<std::string>& RobustFeatureNames();
/// +1 for a feature that is evidence for the pose, -1 against it (absent: either sign).
const std::map<std::string, int>& ExpectedSigns();

struct CalibrationOptions {
  double l2 = 1e-2;     ///< ridge penalty on the standardised weights, >= 0
  int iterations = 50;  ///< Newton steps at most, >= 1
  /// Platt's targets: (N+ + 1) / (N+ + 2) for correct and 1 / (N- + 2) for wrong samples
  /// instead of 1 and 0, so a validation set where every kept detection was right (or wrong)
  /// still gives a finite, cautious model. false: hard labels, both classes required.
  bool platt_targets = true;
  /// Standardise the features (zero mean, unit variance) before fitting; false: fit them as
  /// they are (the final model's single log-odds, whose identity is meaningful).
  bool standardise = true;
  /// The ridge penalty pulls the weights towards these (empty: towards 0) and, with
  /// penalise_bias, the bias towards 0: the final model shrinks towards the identity on the
  /// candidate's log-odds when the validation frames say little.
  std::vector<double> prior_weights;
  bool penalise_bias = false;
  /// The features the model uses, by name (empty: every one given to Fit).
  std::vector<std::string> features;
  /// Per feature, the sign its weight must have (ExpectedSigns()); a feature fitted with the
  /// other sign is left out and the model fitted again. Empty: no constraint.
  std::map<std::string, int> signs;
  absl::Status Validate() const;
};

struct CalibrationSample {
  std::vector<double> features;
  bool correct = false;
};

/// Logistic regression on standardised features (Newton / IRLS with a ridge penalty).
class LogisticModel {
 public:
  /// Fits on options.features of `names` (the samples' feature order; empty: all of them).
  /// INVALID_ARGUMENT without samples, with features that do not match `names`, or (hard
  /// labels) without both correct and wrong samples.
  static absl::StatusOr<LogisticModel> Fit(const std::vector<CalibrationSample>& samples,
                                           const std::vector<std::string>& names,
                                           const CalibrationOptions& options = {});
  /// sigma(weights . features + bias) on unstandardised features (e.g. the identity on
  /// log-odds: weights {1}, bias 0).
  static LogisticModel Linear(const std::vector<std::string>& names,
                              const std::vector<double>& weights,
                              double bias);
  /// P(correct) in (0, 1), from a vector in the order of the names it was fitted or read with.
  double Probability(const std::vector<double>& features) const;
  /// {"model": "logistic", "features": [...], "mean": [...], "scale": [...], "weights": [...],
  ///  "bias": b, "samples": n, "positives": k}
  std::string ToJson() const;
  /// INVALID_ARGUMENT for a malformed model or one using a feature not in `names`.
  static absl::StatusOr<LogisticModel> FromJson(const std::string& json_text,
                                                const std::vector<std::string>& names);
  int samples() const { return samples_; }
  int positives() const { return positives_; }

 private:
  absl::Status Select(const std::vector<std::string>& used,
                      const std::vector<std::string>& universe);
  std::vector<std::string> names_;  ///< the features used
  std::vector<int> index_;          ///< their positions in the vector Probability takes
  std::vector<double> mean_, scale_, weights_;
  double bias_ = 0.0;
  int samples_ = 0, positives_ = 0;
};

/// What a bundle holds per pipeline: the probability that a candidate is correct from its
/// verification features (it also weighs the candidate in the global selection), and the
/// final score of a kept detection from that probability (Platt scaling on its log-odds:
/// selection removes wrong candidates, so kept ones are right more often than candidates).
class ScoreCalibration {
 public:
  ScoreCalibration(LogisticModel candidate, LogisticModel final)
      : candidate_(std::move(candidate)), final_(std::move(final)) {}
  double Candidate(const std::vector<double>& features) const {
    return candidate_.Probability(features);
  }
  double Final(double candidate_probability) const {
    return final_.Probability(FinalFeatures(candidate_probability));
  }
  static std::vector<double> FinalFeatures(double candidate_probability);
  static const std::vector<std::string>& FinalNames();
  const LogisticModel& candidate() const { return candidate_; }
  const LogisticModel& final() const { return final_; }
  /// {"candidate": {...}, "final": {...}}
  std::string ToJson() const;
  static absl::StatusOr<ScoreCalibration> FromJson(const std::string& json_text);

 private:
  LogisticModel candidate_, final_;
};

struct ReliabilityBin {
  double lo = 0.0, hi = 0.0;  ///< score range [lo, hi)
  int count = 0;
  double mean_score = 0.0;  ///< mean predicted probability in the bin
  double accuracy = 0.0;    ///< share of correct detections in the bin
};

struct ReliabilityReport {
  std::vector<ReliabilityBin> bins;
  /// Expected calibration error: sum over bins of count / N * |accuracy - mean score|,
  /// lower is better.
  double ece = 0.0;
  int detections = 0;
};

/// (score, correct) pairs into `bins` equal-width bins over [0, 1].
ReliabilityReport Reliability(const std::vector<std::pair<double, bool>>& scored, int bins = 10);

/// The reliability diagram: accuracy per bin against its mean score, the diagonal, and the
/// bin counts; `title` on top.
ColorImage DrawReliabilityDiagram(const ReliabilityReport& report, const std::string& title);

}  // namespace scenepose
