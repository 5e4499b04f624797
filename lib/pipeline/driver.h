// The stage driver: the one way every pipeline, and the tracker, takes through a frame.
//
//   preprocess -> [segment] -> recognise (whole scene, per class region, or over the
//   foreground; one or more rounds inside the recogniser) -> [refine] -> verify -> keep ->
//   labels
//
// A pipeline passes in its stages as small interfaces, the way Open3D passes a
// TransformationEstimation and CorrespondenceCheckers to one registration function: a
// SegmentStage (midlevel's windows, hierarchical's region hierarchy), a RecognizeStage
// (ObjRecRANSAC, PPF or PCL's port with B / GB / GO rounds in pipelines/orr, textured's SIFT +
// SORSAC, the tracker's pose prior) and a RefineStage (hierarchical's non-maximum
// suppression). The tail (verify -> keep -> labels) is pipeline/stages.h's.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/scratch_budget.h"
#include "pipeline/pipeline.h"
#include "pipeline/preprocess.h"
#include "pipeline/stages.h"

namespace scenepose {

/// Working memory of preprocessing per pixel of the frame, bytes: an upper bound over its
/// per-pixel arrays (depth copy, organised cloud, workspace and plane candidates, the
/// foreground cloud and the voxel grid's keys), used for the scratch budget. Measured: a
/// 1920 x 1080 baseline request raises the server's peak RSS by about 190 MB (92 B / px).
constexpr size_t kPreprocessBytesPerPixel = 96;

/// A pipeline's own segmentation of a prepared frame: object id per pixel (0 = none).
struct Segmentation {
  LabelImage labels;
  Image<float> confidence;         ///< per pixel in [0, 1], may be empty
  std::vector<StageTime> timings;  ///< the segmenter's own stages, then "segment"
  size_t scratch_bytes = 0, integral_image_bytes = 0;
};

class SegmentStage {
 public:
  virtual ~SegmentStage() = default;
  /// Object id per pixel of `frame` (a foreground stage: non-zero on the foreground).
  virtual absl::StatusOr<Segmentation> Segment(const Frame& frame,
                                               const PreparedScene& scene,
                                               int threads,
                                               ScratchBudget* budget) const = 0;
};

/// What a recogniser gets for one call: the whole prepared scene, one class region of it, or
/// its foreground.
struct RecognizeInput {
  const Frame* frame = nullptr;
  /// Null when the run has no preprocessing (the recogniser prepares the frame itself).
  const PreparedScene* scene = nullptr;
  /// The part of the scene to search (pixels and points); unset without preprocessing.
  RecognitionScene view;
  /// Objects, seed, threads, cancellation, the scratch budget; whole_scene unless a region.
  RecognitionRequest request;
};

/// A recogniser's candidates, with what it counted and timed.
struct Proposals {
  std::vector<Detection> detections;  ///< highest score first
  RecognitionStats stats;
  /// Stages of its own (textured: support_plane, sift, ...), reported in this order.
  std::vector<StageTime> timings;
  /// The pixels it could explain, when it prepared the frame itself (no preprocessing).
  std::vector<uint8_t> explainable;
};

class RecognizeStage {
 public:
  virtual ~RecognizeStage() = default;
  /// Tags its candidates (Detection::recognizer) and names PipelineResult::recognizer; "" for
  /// none.
  virtual std::string name() const = 0;
  /// The stage name the driver times a recognition under ("register"), or "" when the
  /// recogniser reports its own stages (Proposals::timings).
  virtual std::string timing() const { return "register"; }
  /// Whether it reads the prepared scene's points (voxel grid and normals).
  virtual bool needs_points() const { return true; }
  virtual absl::StatusOr<Proposals> Recognize(const RecognizeInput& in) const = 0;
  /// The raw score of a pose given by the request (PipelineRequest::given_poses), on the
  /// whole prepared scene. INVALID_ARGUMENT by default: not every recogniser can score a pose.
  virtual absl::StatusOr<double> RawScore(const RecognitionScene& scene,
                                          int object_id,
                                          const Eigen::Isometry3d& pose) const;
};

/// Runs on the recognition's candidates before verification (not on given poses).
class RefineStage {
 public:
  virtual ~RefineStage() = default;
  /// `regions`: the class regions the candidates were registered in, null without a class
  /// segmentation.
  virtual absl::Status Refine(const Frame& frame,
                              const PreparedScene& scene,
                              const LabelImage* regions,
                              std::vector<Detection>* candidates,
                              std::vector<StageTime>* timings) const = 0;
};

/// A pipeline's stages for one request, resolved (no kDefault left).
struct StageRun {
  std::string pipeline;      ///< for the result and the calibration
  std::string registration;  ///< as run, for the result ("B", "SORSAC", "track", ...)
  /// The pipeline's LoadedPipeline::stages(): its preprocessing (the request's workspace,
  /// support workspace and threads are set by the driver; none when the recogniser prepares
  /// the frame itself, textured, which then allows no segmentation) and its tail (labels come
  /// from the detections with its tolerance; with kPredicted they are the segmenter's).
  StageSettings stages;
  SegmentationChoice segmentation = SegmentationChoice::kNone;  ///< resolved
  /// Segmentation none reports a 0 ms "segment" stage (the papers' tables have the column).
  bool reports_segment_stage = true;
  const SegmentStage* segmenter = nullptr;     ///< for kPredicted; may be null
  const SegmentStage* foreground = nullptr;    ///< for kForeground; may be null
  int region_dilation_px = 0;                  ///< growth of predicted class regions
  const RecognizeStage* recognizer = nullptr;  ///< required
  const RefineStage* refine = nullptr;         ///< may be null
};

/// One run of a StageRun, step by step (the tracker stops between Verify and Keep to decide
/// whether its tracks still hold). Run() does every step; each step needs the ones before.
class StageDriver {
 public:
  StageDriver(const ModelBundle& bundle,
              const StageRun& run,
              const Frame& frame,
              const PipelineRequest& request);
  /// The request's choices against the run's stages, and the verification mode.
  absl::Status Check();
  absl::Status Prepare();    ///< preprocess, then segment
  absl::Status Recognize();  ///< per region (or given poses), then refine
  absl::Status Verify();
  absl::Status Keep();  ///< keep and labels
  absl::StatusOr<PipelineResult> Run();

  /// After Recognize: the candidates; after Verify: the verified detections.
  const std::vector<Detection>& detections() const { return detections_; }
  PipelineResult& result() { return out_; }
  /// After Prepare; null without preprocessing.
  const PreparedScene* scene() const { return scene_ ? &*scene_ : nullptr; }

 private:
  absl::StatusOr<Proposals> RecognizeRegions(const LabelImage& regions,
                                             const RecognitionRequest& rr) const;

  const ModelBundle& bundle_;
  const StageRun& run_;
  const Frame& frame_;
  const PipelineRequest& req_;
  VerificationMode vmode_ = VerificationMode::kNone;
  ScratchBudget budget_;
  std::optional<PreparedScene> scene_;
  const LabelImage* regions_ = nullptr;
  std::optional<PreparedScene::Region> foreground_;
  std::vector<uint8_t> explainable_;  ///< a recogniser's own, without preprocessing
  std::vector<Detection> detections_;
  PipelineResult out_;
};

/// StageDriver(bundle, run, frame, request).Run().
absl::StatusOr<PipelineResult> RunStages(const ModelBundle& bundle,
                                         const StageRun& run,
                                         const Frame& frame,
                                         const PipelineRequest& request);

}  // namespace scenepose
