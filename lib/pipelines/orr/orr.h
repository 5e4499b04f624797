// What the ObjRecRANSAC pipelines (baseline, midlevel, hierarchical) share: their settings
// (preprocessing, the recognisers' options, the round strategies' options), the recognisers
// built once from a bundle (OrrBackend: ObjRecRANSAC, PCL's port, point pairs, their union),
// and their recognition stage for the stage driver (pipeline/driver.h): the chosen recogniser
// under B, GB or GO (ISRR'15 Sec. 3.2, rounds.h).
#pragma once

#include <memory>
#include <nlohmann/json_fwd.hpp>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/scratch_budget.h"
#include "pipeline/driver.h"
#include "pipeline/pipeline.h"
#include "pipeline/pipeline_kind.h"
#include "pipeline/preprocess.h"
#include "pipelines/orr/rounds.h"
#include "registration/model_library.h"
#include "registration/obj_rec_ransac.h"
#include "registration/pcl_obj_rec_ransac.h"
#include "registration/ppf_recognizer.h"

namespace scenepose {

/// The point-pair-feature recogniser as a pipeline stores it: its models (trained into the
/// bundle, one file per object) and its search options.
struct PpfSettings {
  PpfModelOptions model;
  PpfOptions search;
  /// Folder of the models, relative to the bundle: obj_XXXXXX.ppf per object.
  std::string models_dir = "ppf";
};

/// Preprocessing and registration as a pipeline stores them (the `baseline` pipeline's
/// settings, which `midlevel` shares).
struct OrrSettings {
  PreprocessOptions preprocess;
  /// The recogniser a request gets when it names none: orr, ppf or union (pcl is loaded on
  /// request only, so it cannot be the default). ppf: on the clutter preset's fresh seeds and
  /// jhuscene it proposes 1.7-2.4 times the instances ObjRecRANSAC does, on the real lmo_frame3
  /// frame 6 of 8 against none (README, "Real depth"). A manifest written before ppf existed
  /// has no such key and keeps orr (WithPrePpfRecognizer).
  RecognizerChoice recognizer = RecognizerChoice::kPpf;
  ModelLibraryOptions library;
  ObjRecRansacOptions orr;
  PclObjRecRansacOptions pcl;
  PpfSettings ppf;
  StrategyOptions strategy;  ///< GB / GO (ISRR'15 Eq. 7)
  /// Pixels whose measured depth is within this of a detection's rendered surface are
  /// labelled with its object id, metres.
  double label_tolerance_m = 0.01;

  absl::Status Validate() const;
};

/// INVALID_ARGUMENT naming `what` unless `r` can be a pipeline's default recogniser: orr, ppf
/// or union (not kDefault, and not pcl, which is loaded on request only).
absl::Status ValidateDefaultRecognizer(RecognizerChoice r, const std::string& what);

/// A pipeline's settings as its manifest holds them, with "recognizer": "orr" added when they
/// name none: a bundle trained before the point-pair recogniser keeps the ObjRecRANSAC it was
/// trained and calibrated with.
nlohmann::json WithPrePpfRecognizer(const nlohmann::json& settings);

/// The recognisers built once from a bundle's objects: ObjRecRANSAC (ours) always, the
/// point-pair one when the bundle holds its models, PCL's when asked.
class OrrBackend {
 public:
  static absl::StatusOr<std::shared_ptr<const OrrBackend>> Build(const ModelBundle& bundle,
                                                                 const OrrSettings& s,
                                                                 bool with_pcl);
  /// nullptr when `which` was not loaded (pcl without BundleLoadOptions::with_pcl_recognizer,
  /// ppf and union when the bundle has no ppf models); kDefault is the settings' choice.
  const Recognizer* Get(RecognizerChoice which) const;
  /// kDefault resolved to the settings' choice.
  RecognizerChoice Resolve(RecognizerChoice which) const {
    return which == RecognizerChoice::kDefault ? settings_.recognizer : which;
  }
  /// The recognisers this backend offers (orr first), each with a calibration of its own.
  std::vector<RecognizerChoice> Available() const;
  const OrrSettings& settings() const { return settings_; }

 private:
  OrrSettings settings_;
  std::shared_ptr<const ModelLibrary> library_;
  std::unique_ptr<Recognizer> orr_, pcl_, ppf_, union_;
};

/// The loaded form the ObjRecRANSAC pipelines share: the recognisers of their backend and the
/// stage settings it was built with.
class OrrPipeline : public LoadedPipeline {
 public:
  explicit OrrPipeline(std::shared_ptr<const OrrBackend> backend) : backend_(std::move(backend)) {}
  std::vector<RecognizerChoice> recognizers() const override { return backend_->Available(); }
  StageSettings stages() const override;
  const std::shared_ptr<const OrrBackend>& backend() const { return backend_; }

 protected:
  std::shared_ptr<const OrrBackend> backend_;
};

/// Builds the ppf model of every object of a bundle being trained into
/// out_dir/settings.models_dir; returns the training record (points, pairs, seconds per object).
absl::StatusOr<nlohmann::json> TrainPpfModels(const TrainContext& ctx, const PpfSettings& settings);

/// What an ObjRecRANSAC pipeline runs for one request: the stages of its own around the shared
/// recognition (the recogniser of the backend under the round strategy).
struct OrrRun {
  std::string pipeline;  ///< for the result and the calibration
  /// The recogniser when the request names none; kDefault = the backend's settings.
  RecognizerChoice recognizer = RecognizerChoice::kDefault;
  SegmentationChoice segmentation;          ///< resolved: not kDefault
  RegistrationStrategy strategy;            ///< resolved
  const SegmentStage* segmenter = nullptr;  ///< for kPredicted; may be null
  /// For kForeground: labels != 0 on the foreground (every class is registered over it).
  const SegmentStage* foreground = nullptr;
  int region_dilation_px = 0;           ///< growth of predicted class regions, resolved
  const RefineStage* refine = nullptr;  ///< e.g. a pipeline's own non-maximum suppression
};

/// The backend's recogniser under the run's round strategy, through the stage driver:
/// preprocess -> (segment) -> register per class region -> (refine) -> verify -> keep -> labels.
absl::StatusOr<PipelineResult> RunOrr(const ModelBundle& bundle,
                                      const OrrBackend& backend,
                                      const OrrRun& run,
                                      const Frame& frame,
                                      const PipelineRequest& request);

/// The preprocessing, label tolerance and support plane of an ObjRecRANSAC pipeline.
StageSettings OrrStageSettings(const OrrSettings& s);

/// The registrations an ObjRecRANSAC pipeline declares: "B", "GB", "GO".
std::vector<std::string> OrrRegistrations();

/// B, GB or GO from a request's registration ("" = `fallback`); INVALID_ARGUMENT naming
/// `pipeline` otherwise (Pipeline::Check has refused other names already).
absl::StatusOr<RegistrationStrategy> StrategyOf(const std::string& registration,
                                                RegistrationStrategy fallback,
                                                const std::string& pipeline);

}  // namespace scenepose
