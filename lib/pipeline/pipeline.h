// The pipeline interface. A pipeline is one unit (lib/pipelines/NAME/): a PipelineKind,
// registered by name (pipeline/pipeline_kind.h), that parses, validates and writes its settings
// (the manifest's "pipelines"."NAME" object), trains its artefacts into a bundle and loads
// them back as a LoadedPipeline, whose Run(frame, request) gives a PipelineResult. `Pipeline`
// is the entry point of every caller: it checks what every pipeline shares (object ids, the
// request's own bounds) and dispatches by name to the bundle's loaded pipeline. Run() is const
// and thread-safe; per-call scratch lives on the caller's stack.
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
#include "core/image.h"
#include "geometry/support_plane.h"
#include "geometry/support_workspace.h"
#include "model/model_bundle.h"
#include "pipeline/preprocess.h"
#include "registration/recognizer.h"
#include "verification/verifier.h"

namespace scenepose {

/// Which segmentation a request runs (parsed once at the boundary: the wire, the tools).
enum class SegmentationChoice {
  kDefault,      ///< the pipeline's own default
  kNone,         ///< registration over the whole prepared scene (NS rows)
  kGroundTruth,  ///< per class region of the request's ground-truth labels (GS rows)
  kPredicted,    ///< per class region of the pipeline's own segmentation (S rows)
  /// Every requested class over the foreground of a pipeline with a foreground / background
  /// stage (ICRA'16 Table III "foreground seg + ORR"); others refuse it.
  kForeground,
};
/// "" = kDefault, "none", "groundtruth", "predicted", "foreground"; INVALID_ARGUMENT otherwise.
absl::StatusOr<SegmentationChoice> ParseSegmentation(const std::string& name);
std::string SegmentationName(SegmentationChoice s);  ///< "" for kDefault

/// Which recogniser proposes the candidate poses of the depth pipelines: ObjRecRANSAC (ours,
/// or PCL 1.13's port, loaded on request), the point-pair-feature voting recogniser, or the
/// union of ours and the point-pair one (every candidate of both goes to verification).
enum class RecognizerChoice { kDefault, kOrr, kPcl, kPpf, kUnion };
/// "" = kDefault (the bundle's), "orr", "pcl", "ppf", "union"; INVALID_ARGUMENT otherwise.
absl::StatusOr<RecognizerChoice> ParseRecognizer(const std::string& name);
std::string RecognizerName(RecognizerChoice r);  ///< "" for kDefault

struct PipelineRequest {
  std::string pipeline;  ///< "" = the bundle's default
  /// kDefault = the pipeline's setting (the manifest's "recognizer"); the textured pipeline
  /// has none and refuses any other choice.
  RecognizerChoice recognizer = RecognizerChoice::kDefault;
  /// kDefault = the pipeline's default (baseline: none, midlevel: predicted); kGroundTruth runs
  /// registration per class region of `ground_truth_labels` (the papers' GS rows);
  /// kPredicted per class region of the pipeline's own segmentation (S rows).
  SegmentationChoice segmentation = SegmentationChoice::kDefault;
  const LabelImage* ground_truth_labels = nullptr;  ///< object id per pixel, for "groundtruth"
  /// For "predicted": a segmentation this pipeline computed earlier for this very frame, used
  /// instead of segmenting again (evaluation trials that change only seed or strategy).
  const LabelImage* precomputed_labels = nullptr;
  /// "" = the pipeline's default (baseline: B, midlevel: the bundle's, GO unless trained
  /// otherwise; textured: the bundle's, SORSAC); otherwise one of the names its PipelineKind
  /// declares (PipelineKind::registrations(): B, GB, GO for the ObjRecRANSAC pipelines, SORSAC,
  /// RANSAC for textured). The pipeline parses it into its own enum; Pipeline::Check refuses a
  /// name it does not declare.
  std::string registration;
  /// Growth of predicted class regions before registration, pixels: -1 = the bundle's
  /// setting (midlevel region_dilation_px), 0 = none (the paper), > 0 = this many.
  int region_dilation_px = -1;
  /// Hypothesis verification (verification/verifier.h): unset = the bundle's default
  /// (global); none (the recogniser's own output, raw scores: the papers' pipelines as
  /// published), local, global, pcl-go, pcl-papazov.
  std::optional<VerificationMode> verification;
  /// Also return every candidate before verification (PipelineResult::candidates).
  bool keep_candidates = false;
  /// Score these poses (object id and object-to-camera pose of each) instead of recognising:
  /// registration is skipped, each gets the recogniser's raw score for its pose
  /// (Recognizer::RawScore) and goes through the same verification and calibration (depth
  /// pipelines only). With keep_candidates every one comes back with its features, candidate
  /// probability and verdict (highest raw score first). May be null.
  const std::vector<Detection>* given_poses = nullptr;
  std::vector<int> object_ids;  ///< empty = all objects; duplicates run once
  /// Pipelines with per-environment models (hierarchical): the environment the frame was
  /// taken in; "" = the bundle's default, or the one whose colours the frame matches best.
  std::string environment;
  /// Drop detections scoring below, in [0, 1]. With a calibrated bundle the score is the
  /// probability of being correct, so 0.5 keeps the detections more likely right than wrong.
  double score_threshold = 0.0;
  int max_instances_per_object = 0;  ///< 0 = no limit
  /// Per object id, at most this many instances (BOP's target counts; 0 = no limit); objects
  /// not listed keep max_instances_per_object.
  std::map<int, int> instance_limits;
  std::optional<Box3> workspace;  ///< camera frame, metres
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
  /// A stage of the segmentation ("segment" and what the segmenter reports inside it): what
  /// reusing a segmentation (PipelineRequest::precomputed_labels) skips.
  bool segmentation = false;
};

struct PipelineResult {
  std::string pipeline;
  /// As run: kNone, kGroundTruth, kPredicted or kForeground (never kDefault).
  SegmentationChoice segmentation = SegmentationChoice::kNone;
  /// As run: one of the pipeline's registrations (PipelineKind::registrations()), or "track"
  /// for a tracked frame.
  std::string registration;
  /// As run: its recognition stage's name (RecognizeStage::name(), a plug-in's own word like
  /// the registration): "orr", "pcl", "ppf", "union"; "" for textured.
  std::string recognizer;
  VerificationMode verification = VerificationMode::kNone;  ///< as run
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
  Image<float> confidence;  ///< with "predicted" and labels: per pixel, in [0, 1]
  std::vector<StageTime> timings;
  RecognitionStats stats;
  /// Scratch of the segmentation (CSHOT descriptors + integral images), bytes; 0 when none ran.
  size_t segmentation_bytes = 0;
  size_t integral_image_bytes = 0;
};

/// The settings of a pipeline that the end of every run reads, also when the run is a tracked
/// frame (pipeline/tracking.h) and not the pipeline's own: the depth tolerance of the label
/// image of the detections, and how the support plane is found.
struct RunTail {
  double label_tolerance_m = 0.01;
  SupportPlaneOptions support_plane;
};

/// The settings of a pipeline's stages that a tracked frame runs with too: how a frame is
/// prepared (none: the pipeline prepares frames its own way, as textured does) and how the run
/// ends.
struct StageSettings {
  std::optional<PreprocessOptions> preprocess;
  RunTail tail;
};

class PipelineKind;  // pipeline/pipeline_kind.h

/// A pipeline as loaded from a bundle: its settings and trained models (immutable) and how
/// it runs a frame.
class LoadedPipeline : public PipelineArtefacts {
 public:
  /// The plug-in that loaded it: its name and vocabulary (what a request may name for it).
  virtual const PipelineKind& kind() const = 0;
  /// `request` has passed Pipeline::Run's shared checks (valid, known and distinct object
  /// ids). INVALID_ARGUMENT for choices this pipeline does not offer.
  virtual absl::StatusOr<PipelineResult> Run(const ModelBundle& bundle,
                                             const Frame& frame,
                                             const PipelineRequest& request) const = 0;
  /// What SegmentationChoice::kDefault means for this pipeline (kNone or kPredicted).
  virtual SegmentationChoice default_segmentation() const { return SegmentationChoice::kNone; }
  /// The recognisers a request may name (each calibrated on its own); empty for a pipeline
  /// that has no choice of recogniser (textured).
  virtual std::vector<RecognizerChoice> recognizers() const { return {}; }
  /// Its preprocessing, label tolerance and support plane settings.
  virtual StageSettings stages() const = 0;
};

class Pipeline {
 public:
  explicit Pipeline(std::shared_ptr<const ModelBundle> bundle) : bundle_(std::move(bundle)) {}

  /// INVALID_ARGUMENT for bad frames or options, including unknown object ids, pipelines
  /// and recognizers; RESOURCE_EXHAUSTED when the frame needs more than the request's
  /// scratch budget.
  absl::StatusOr<PipelineResult> Run(const Frame& frame, const PipelineRequest& request) const;
  /// Run's checks of a request against this bundle (valid options, known object ids and
  /// pipeline); the request's object ids without repeats.
  absl::StatusOr<std::vector<int>> Check(const PipelineRequest& request) const;

  const ModelBundle& bundle() const { return *bundle_; }
  /// The bundle's pipeline `name` ("" = its default), or nullptr.
  const LoadedPipeline* Find(const std::string& name) const;
  /// The recognisers pipeline `name` ("" = the default) takes, by name ("orr", "ppf", "pcl",
  /// and "union" with ppf); empty for a pipeline without a choice or an unknown name.
  std::vector<std::string> RecognizerNames(const std::string& name) const;

  static constexpr uint64_t kDefaultSeed = 0x5ce9e05eull;

 private:
  std::shared_ptr<const ModelBundle> bundle_;
};

}  // namespace scenepose
