// Pipeline = preprocess -> segment -> register, built from a ModelBundle (the `textured`
// pipeline has its own stages, lib/textured: SIFT -> matching -> mean shift -> SORSAC). The `baseline`
// pipeline (ISRR'15 Table 1 NS+B) has no segmenter: registration runs over the points left
// after support-plane removal, or per class region of a ground-truth label image (GS rows),
// with strategy B, GB or GO. Run() is const and thread-safe; per-call scratch lives on the
// caller's stack.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/detection.h"
#include "core/frame.h"
#include "geometry/support_workspace.h"
#include "model/model_bundle.h"

namespace scenepose {

struct PipelineRequest {
  std::string pipeline;          ///< "" = the bundle's default
  std::string recognizer;        ///< "" or "orr" (ours), "pcl" (comparison backend)
  /// "" = the pipeline's default (baseline: "none", midlevel: "predicted"); "groundtruth" runs
  /// registration per class region of `ground_truth_labels` (the papers' GS rows);
  /// "predicted" per class region of the pipeline's own segmentation (S rows).
  std::string segmentation;
  const LabelImage* ground_truth_labels = nullptr;  ///< object id per pixel, for "groundtruth"
  /// For "predicted": a segmentation this pipeline computed earlier for this very frame, used
  /// instead of segmenting again (evaluation trials that change only seed or strategy).
  const LabelImage* precomputed_labels = nullptr;
  /// "" = the pipeline's default (baseline: "B", midlevel: the bundle's, "GO" unless trained
  /// otherwise; textured: the bundle's, "SORSAC"); "B", "GB", "GO" (ObjRecRANSAC pipelines),
  /// "SORSAC", "RANSAC" (textured).
  std::string registration;
  /// Growth of predicted class regions before registration, pixels: -1 = the bundle's
  /// setting (midlevel region_dilation_px), 0 = none (the paper), > 0 = this many.
  int region_dilation_px = -1;
  /// Hypothesis verification (verification/verifier.h): "" = the bundle's default ("global"),
  /// "none" (the recogniser's own output, raw scores: the papers' pipelines as published),
  /// "local", "global", "pcl-go", "pcl-papazov".
  std::string verification;
  /// Also return every candidate before verification (PipelineResult::candidates).
  bool keep_candidates = false;
  std::vector<int> object_ids;   ///< empty = all objects; duplicates run once
  /// Drop detections scoring below, in [0, 1]. With a calibrated bundle the score is the
  /// probability of being correct, so 0.5 keeps the detections more likely right than wrong.
  double score_threshold = 0.0;
  int max_instances_per_object = 0;  ///< 0 = no limit
  /// Per object id, at most this many instances (BOP's target counts; 0 = no limit); objects
  /// not listed keep max_instances_per_object.
  std::map<int, int> instance_limits;
  std::optional<Box3> workspace;     ///< camera frame, metres
  /// Keep only what stands on the dominant support plane: above it (up to max_height_m) and
  /// inside its outline plus margin_m. Frames without a support then yield no detections.
  std::optional<SupportWorkspaceOptions> support_workspace;
  bool want_labels = false;
  uint64_t seed = 0;  ///< 0 = the fixed default seed
  int threads = 1;    ///< data-parallel threads for this request, >= 1
  /// Working memory this request may take, bytes (0 = unlimited): stages that allocate in
  /// proportion to the frame check their estimate first and stop with RESOURCE_EXHAUSTED.
  size_t scratch_budget_bytes = 0;
  /// Checked between stages (and between class regions); when it says true the run stops
  /// with CANCELLED (the server's deadline / cancellation check). May be empty.
  std::function<bool()> cancelled;

  absl::Status Validate() const;
};

struct StageTime {
  std::string stage;
  double ms = 0.0;
};

struct PipelineResult {
  std::string pipeline;
  std::string segmentation;  ///< as run: "none", "groundtruth" or "predicted"
  std::string registration;  ///< as run: "B", "GB" or "GO"
  std::string verification;  ///< as run: "none", "local", "global", "pcl-go", "pcl-papazov"
  /// Scores are calibrated probabilities (the bundle has a calibration for this pipeline and
  /// verification ran); otherwise they are raw.
  bool calibrated = false;
  std::vector<Detection> detections;  ///< highest score first
  /// With keep_candidates: every candidate of the recogniser (raw scores, no pixels), and
  /// after verification its features, score and verdict ("kept", "contradicted", "not
  /// selected"; empty without verification).
  std::vector<Detection> candidates;
  std::vector<std::string> candidate_verdicts;
  /// With keep_candidates: the pixels objects could explain (what verification saw).
  std::vector<uint8_t> explainable;
  int contradicted = 0;  ///< candidates verification dropped for contradicting the data
  /// When asked: object id per pixel, 0 = none. With segmentation "predicted" the segmenter's
  /// labels, otherwise the pixels the detections explain.
  LabelImage labels;
  Image<float> confidence;            ///< with "predicted" and labels: per pixel, in [0, 1]
  std::vector<StageTime> timings;
  RecognitionStats stats;
  /// Scratch of the segmentation (CSHOT descriptors + integral images), bytes; 0 when none ran.
  size_t segmentation_bytes = 0;
  size_t integral_image_bytes = 0;
};

class Pipeline {
 public:
  explicit Pipeline(std::shared_ptr<const ModelBundle> bundle) : bundle_(std::move(bundle)) {}

  /// INVALID_ARGUMENT for bad frames or options, including unknown object ids, pipelines
  /// and recognizers; RESOURCE_EXHAUSTED when the frame needs more than the request's
  /// scratch budget.
  absl::StatusOr<PipelineResult> Run(const Frame& frame, const PipelineRequest& request) const;

  const ModelBundle& bundle() const { return *bundle_; }

  static constexpr uint64_t kDefaultSeed = 0x5ce9e05eull;
  /// Working memory of preprocessing per pixel of the frame, bytes: an upper bound over its
  /// per-pixel arrays (depth copy, organised cloud, workspace and plane candidates, the
  /// foreground cloud and the voxel grid's keys), used for the scratch budget. Measured: a
  /// 1920 x 1080 baseline request raises the server's peak RSS by about 190 MB (92 B / px).
  static constexpr size_t kPreprocessBytesPerPixel = 96;
  /// Working memory of the textured pipeline per pixel (grey image, SIFT's Gaussian and DoG
  /// pyramids of floats, the support plane's cloud), bytes. Measured: about 520 MB for a
  /// 1920 x 1080 frame (250 B / px).
  static constexpr size_t kTexturedBytesPerPixel = 256;

 private:
  std::shared_ptr<const ModelBundle> bundle_;
};

/// Pixels where a detection's model, rendered at its pose, lies within `tolerance_m` of the
/// measured depth get the detection's object id (higher-scored detections first).
absl::StatusOr<LabelImage> LabelsFromDetections(const ModelBundle& bundle,
                                                const std::vector<Detection>& detections,
                                                const Intrinsics& k, const DepthImage& depth,
                                                double tolerance_m);

}  // namespace scenepose
