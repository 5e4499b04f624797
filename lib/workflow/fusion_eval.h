// scenepose-eval --fuse: every scene of a BOP dataset is one camera sequence (its frames in
// im_id order, each with cam_R_w2c / cam_t_w2c). The frames run through the pipeline one by
// one and into one SceneFusion per scene; after 1, 2, 4, 8 ... views the fused instances
// scoring >= the operating threshold are matched (ISRR'15 criterion, greedy by probability)
// against the ground truth in the world frame: each placed object seen (visib_fract >=
// min_visib) in at least one of those views, its world pose from the camera's true pose
// (cam_R_w2c_true when the reported one carries a simulated error). The same frames' own
// detections at the same threshold are scored against each frame's ground truth: the
// single-view figures beside them.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "eval/model_points.h"
#include "io/bop_dataset.h"
#include "pipeline/fusion.h"
#include "pipeline/pipeline.h"
#include "workflow/evaluator.h"

namespace scenepose {

struct FusionEvaluationOptions {
  /// Fused scenes are scored after this many views (ascending, each >= 1); a sequence shorter
  /// than a count is scored at its last view for it.
  std::vector<int> views = {1, 2, 4, 8};
  FusionOptions fusion;
};

struct FusionReport {
  int sequences = 0, frames = 0;
  double operating_threshold = 0.5;
  std::vector<int> views;
  /// Parallel to views: over every sequence, precision and recall of the fused instances at
  /// the operating threshold, and the median translation error of the matched ones, metres.
  std::vector<double> precision, recall, translation_error_m;
  std::vector<int> gt_instances, predictions, tp;
  /// The same frames one at a time (their own detections at the operating threshold).
  double single_view_precision = 0.0, single_view_recall = 0.0,
         single_view_translation_error_m = 0.0;
  /// The fusion's own time per frame, ms (median and p90), and instances removed on
  /// free-space evidence over all sequences (and how many of them were correct, by the
  /// criterion, when removed).
  double fusion_ms_median = 0.0, fusion_ms_p90 = 0.0;
  int removed_free_space = 0, removed_free_space_correct = 0;
  double pipeline_ms_median = 0.0;
  /// Fused instances after the last count of views: probability against correctness.
  ReliabilityReport reliability;
  /// Every fused instance at every count of views: its features (FusionFeatureNames()) and
  /// whether it is correct, to fit FusionOptions::calibration on.
  std::vector<CalibrationSample> samples;

  /// {"fusion": {...}} with views, precision, recall, translation_error_m (lists parallel
  /// to views) and single_view_recall, as the README's Benchmarks section lists.
  std::string ToJson() const;
};

absl::StatusOr<FusionReport> EvaluateFusion(const Pipeline& pipeline,
                                            const BopDataset& dataset,
                                            const std::map<int, EvalModel>& models,
                                            const EvaluationOptions& options,
                                            const FusionEvaluationOptions& fusion);

}  // namespace scenepose
