// Scoring given poses with a pipeline's verification and calibration, without a recogniser:
// each pose (from a BOP results file, or a dataset's ground truth and perturbations of it) is
// given the recogniser's raw score for that pose and verified like a candidate. It asks
// whether the calibrated probability means on a real sensor what it means on rendered
// frames: a true pose should score high, the same pose moved by 2 cm or turned by 15 degrees
// low.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "eval/model_points.h"
#include "eval/pose_metric.h"
#include "io/bop_dataset.h"
#include "pipeline/pipeline.h"

namespace scenepose {

/// A pose to score in frame (scene_id, im_id), with what it is ("gt", "moved", "turned",
/// "given") and, for a perturbation, the index of the ground-truth pose it came from.
struct PoseToScore {
  int scene_id = 0, im_id = 0;
  int object_id = 0;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  std::string kind = "given";
  int gt_index = -1;  ///< into the frame's ground truth, -1 for given poses
};

struct PerturbationOptions {
  int moved_per_pose = 4;  ///< translations by shift_m in random directions, >= 0
  int turned_per_pose =
      4;  ///< rotations by turn_deg about random axes through the model origin, >= 0
  double shift_m = 0.02;   ///< metres, > 0
  double turn_deg = 15.0;  ///< degrees, in (0, 180]
  double min_visib = 0.0;  ///< ground truth with visib_fract below this is left out
  uint64_t seed = 1;
  absl::Status Validate() const;
};

/// Every ground-truth pose of `dataset` (visib_fract >= min_visib) and its perturbations.
absl::StatusOr<std::vector<PoseToScore>> GroundTruthAndPerturbations(
    const BopDataset& dataset, const PerturbationOptions& options);
/// The rows of a BOP results file as poses to score (kind "given").
absl::StatusOr<std::vector<PoseToScore>> PosesFromResults(const std::string& csv_path);

struct ScoredPose {
  PoseToScore input;
  Detection candidate;       ///< raw score, verification features, score = candidate probability
  std::string verdict;       ///< "kept" or "contradicted" (no selection runs)
  double probability = 0.0;  ///< the detection score it would get (the final calibration), or raw
  bool calibrated = false;
  bool correct = false;    ///< by the criterion against the frame's ground truth
  double gt_visib = -1.0;  ///< of the ground truth it is correct for (or came from)
};

struct PoseScoringOptions {
  std::string pipeline;                                      ///< "" = the bundle's default
  RecognizerChoice recognizer = RecognizerChoice::kDefault;  ///< whose raw score and calibration
  int threads = 1;
  PoseCriterionOptions criterion;
};

/// Scores `poses` frame by frame (local verification: each pose on its own).
absl::StatusOr<std::vector<ScoredPose>> ScorePoses(const Pipeline& pipeline,
                                                   const BopDataset& dataset,
                                                   const std::map<int, EvalModel>& models,
                                                   const std::vector<PoseToScore>& poses,
                                                   const PoseScoringOptions& options);

}  // namespace scenepose
