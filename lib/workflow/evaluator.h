// scenepose-eval's library side: run a pipeline in-process over every frame of a BOP
// dataset, several seeded trials, and score it with the seeds' protocol (ISRR'15 Eq. 8
// criterion, greedy matching, precision / recall / F per object and overall, mean and std
// over trials), ADD(-S) recall at 0.1 x diameter as BOP does, and time per frame and stage.
#pragma once

#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "eval/model_points.h"
#include "eval/pose_metric.h"
#include "eval/segmentation_score.h"
#include "io/bop_dataset.h"
#include "pipeline/pipeline.h"
#include "verification/calibration.h"

namespace scenepose {

struct EvaluationOptions {
  std::string pipeline;  ///< "" = the bundle's default
  SegmentationChoice segmentation = SegmentationChoice::kDefault;
  std::string registration;  ///< "" = the pipeline's default (PipelineRequest::registration)
  RecognizerChoice recognizer = RecognizerChoice::kDefault;  ///< kDefault = the pipeline's
  std::optional<VerificationMode> verification;              ///< unset = the bundle's default
  /// Pipelines with per-environment models: "" = chosen by the pipeline, "dataset" = each
  /// scene's scene_info.json "environment" (what the robot is told), else this name.
  std::string environment;
  /// Keep only what stands on the support (PipelineRequest::support_workspace); none = all.
  std::optional<SupportWorkspaceOptions> support_workspace;
  int region_dilation_px = -1;  ///< see PipelineRequest::region_dilation_px
  int trials = 1;               ///< seeded repetitions, >= 1 (the papers report means of trials)
  uint64_t seed = 1;            ///< trial t uses seed + t
  int threads = 1;              ///< data-parallel threads per frame, >= 1
  /// Ground truth counted: instances with visib_fract >= this (0 = every labelled pose).
  double min_visib = 0.0;
  PoseCriterionOptions criterion;
  double add_fraction = 0.1;  ///< ADD(-S) threshold as a fraction of the object diameter
  /// Segmentation "predicted" is deterministic: trial 0 segments each frame, later trials
  /// reuse its labels (and report its segmentation times). With a folder here the labels and
  /// times are also stored there (keyed by bundle id and version, pipeline and frame) and
  /// reused by later runs that change only the registration seed or strategy.
  std::string segmentation_cache_dir;
  /// BOP's "which objects are present" hint: per frame (scene_id, im_id) the objects and
  /// their instance counts; when given, only these frames are run, each asked for its
  /// objects with those counts (PipelineRequest::object_ids, instance_limits).
  std::map<std::pair<int, int>, std::map<int, int>> targets;
  /// Precision, recall and F are also reported for the detections scoring at least this
  /// (the calibrated score's operating point: more likely right than wrong), in [0, 1].
  double operating_threshold = 0.5;
  /// Keep every candidate before verification and score them too: how many ground truth
  /// instances any candidate finds (did the search propose it?), FrameMatch::candidate_gt.
  bool candidates = false;
  /// Called after every frame: (trial, frames done in this trial, frames per trial).
  std::function<void(int, size_t, size_t)> progress;
  /// Called once per frame of the first trial, for overlays and CSV rows.
  std::function<void(const BopFrame&,
                     const PipelineResult&,
                     const FrameMatch&,
                     const std::vector<GtInstance>&,
                     double ms)>
      on_frame;
};

struct MeanStd {
  double mean = 0.0, std = 0.0;
};

struct ObjectReport {
  std::string name;
  int gt = 0;           ///< per trial (the same in every trial)
  int predictions = 0;  ///< over all trials (0: precision is undefined, printed "-")
  MeanStd precision, recall, f1;
  /// Pooled over all trials (per object only): detections scoring >= the operating threshold
  /// and the correct ones among them, ADD(-S) hits, and (with candidates) ground truth
  /// instances some candidate was correct for.
  int predictions_at = 0, tp_at = 0, add_hits = 0, candidate_found = 0;
  int trials = 0;  ///< trials counted (gt x trials ground truth instances in all)
};

struct EvaluationReport {
  std::string pipeline, segmentation, registration, recognizer, verification;
  int frames = 0;
  int gt_instances = 0;  ///< per trial
  int trials = 0;
  MeanStd precision, recall, f1;
  MeanStd add_recall;  ///< ADD(-S) < add_fraction x diameter, over ground truth
  /// The same for the detections scoring >= operating_threshold.
  double operating_threshold = 0.5;
  MeanStd precision_at, recall_at, f1_at;
  /// Over the detections of every trial: score against correctness (ECE, reliability
  /// diagram), and whether the scores were calibrated probabilities.
  ReliabilityReport reliability;
  bool calibrated = false;
  std::vector<int> tp_per_trial, predictions_per_trial;
  /// Over the true positives of all trials: mean |t_est - t_gt|, and mean fit_error_m (for
  /// the textured pipeline the ICARCV'14 Eq. 2 mean inlier residual, the paper's "error"), cm.
  double translation_error_cm = 0.0, fit_error_cm = 0.0;
  /// Mean over frames of RecognitionStats::hypotheses (textured: SORSAC / RANSAC 4-point poses).
  double hypotheses_per_frame = 0.0;
  /// textured: 4-point poses per cluster that gave a pose (0 for the other pipelines).
  double hypotheses_per_accepted_cluster = 0.0;
  double ms_median = 0.0, ms_p90 = 0.0;  ///< pipeline time per frame, all trials
  /// With `candidates`: candidates per frame, and the share of ground truth instances some
  /// candidate of the frame is correct for (recall if verification chose perfectly).
  double candidates_per_frame = 0.0, candidate_recall = 0.0;
  std::map<std::string, double> stages_ms;  ///< median per stage
  std::map<int, ObjectReport> per_object;
  /// The same overall figures per environment of the frames (scene_info.json "environment"
  /// of each scene; empty when the dataset names none), ObjectReport::name = the environment.
  std::map<std::string, ObjectReport> per_environment;
  /// Per-point segmentation scores over all trials, when the pipeline segments (predicted
  /// labels against the dataset's labels/); empty otherwise.
  bool has_segmentation_scores = false;
  SegmentationCounts segmentation_scores;  ///< first trial (later trials reuse its labels)
  /// ISRR'15 Sec. 4 segmentation accuracy: per frame, correctly labelled points (pixels with
  /// depth) over all of them, averaged over frames.
  double segmentation_accuracy = 0.0;
  int segmentation_cache_hits = 0;
  /// Per-request scratch of the segmentation over the frames segmented here, MB: median and
  /// maximum of descriptors + integral images, and of the integral images alone.
  double segmentation_mb_median = 0.0, segmentation_mb_max = 0.0, integral_mb_median = 0.0,
         integral_mb_max = 0.0;  ///< frames whose labels came from segmentation_cache_dir

  /// The JSON scenepose-eval writes (keys listed in the README's Benchmarks section).
  std::string ToJson() const;
};

/// The request the evaluation sends for frame `f` of scene environment `environment` (its
/// scene_info.json "environment"): the options' choices, BOP targets of the frame, the
/// dataset's labels for segmentation "groundtruth", `seed`.
PipelineRequest EvaluationRequest(const EvaluationOptions& o,
                                  const BopFrame& f,
                                  const std::string& environment,
                                  uint64_t seed);

/// The nearest-rank p-quantile of `v` (p in [0, 1]; 0 for an empty v): the figures the report
/// calls median (p = 0.5) and p90.
double Percentile(std::vector<double> v, double p);

absl::StatusOr<EvaluationReport> EvaluateDataset(const Pipeline& pipeline,
                                                 const BopDataset& dataset,
                                                 const std::map<int, EvalModel>& models,
                                                 const EvaluationOptions& options);

}  // namespace scenepose
