// Pipelines as plug-ins: the interface. Each pipeline (lib/pipelines/NAME/) implements a
// PipelineKind and is listed once in lib/pipelines/registry.cc (pipelines/registry.h: the table,
// and loading a bundle with it); the trainer, the bundle loader and the tools reach it only
// through this interface, by name.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json_fwd.hpp>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry_types.h"
#include "model/model_bundle.h"
#include "pipeline/pipeline.h"

namespace scenepose {

/// An object of the bundle being trained (its surface is already written).
struct TrainObject {
  int id = 0;
  std::string name;
  Box3 extent;             ///< of its surface samples, object frame, metres
  OrientedPoints surface;  ///< visible-surface samples, outward normals (as the bundle stores them)
  double diameter_m = 0.0;  ///< as the manifest states it
  bool symmetric = false;
};

/// What the trainer gives a pipeline's Train.
struct TrainContext {
  std::vector<TrainObject> objects;
  /// Training views (scenepose-synth views: a BOP root with train/, one scene per object
  /// with labels/, optionally background/), or "" when none were given.
  std::string views_dir;
  /// Object-free frames of one environment per folder (scenepose-train --background), or "".
  std::string background_dir;
  /// Background class from views_dir/background: "auto" (when present), "on", "off".
  std::string background = "auto";
  /// Accept turntable views of objects resting one way only.
  bool allow_partial_views = false;
  int threads = 2;      ///< >= 1
  std::string out_dir;  ///< the bundle folder; artefact paths in the settings are relative to it
  std::function<void(const std::string&)> progress;  ///< one line per step; may be empty
  /// Human-readable lines for the training report.
  std::vector<std::string>* report = nullptr;
};

using LoadedPipelines = std::map<std::string, std::shared_ptr<const PipelineArtefacts>>;

class PipelineKind {
 public:
  virtual ~PipelineKind() = default;
  /// The name under which it is registered, stored in manifests and named in requests.
  virtual std::string name() const = 0;
  /// One line: the paper and what it does.
  virtual std::string summary() const = 0;
  /// Pipelines whose settings and loaded artefacts this one uses: trained with it, loaded
  /// before it (registry order lists them first).
  virtual std::vector<std::string> depends_on() const { return {}; }

  // Its vocabulary: what a request may name for it. Pipeline::Check refuses anything else,
  // GetServerInfo lists it, and the client checks its flags against the server's list.
  /// The registration names (PipelineRequest::registration), as the papers' tables write them;
  /// empty: it takes none.
  virtual std::vector<std::string> registrations() const { return {}; }
  /// The segmentations a request may name besides kDefault.
  virtual std::vector<SegmentationChoice> segmentations() const {
    return {SegmentationChoice::kNone};
  }
  /// A short flag of scenepose-train for one of its settings: `--voxel 0.005` sets
  /// "segmentation.voxel_m" of its settings (a flag several pipelines declare goes to the one
  /// being trained, else to the first of them in registry order).
  struct TrainFlag {
    std::string flag;  ///< "--voxel"
    std::string path;  ///< dotted path into its settings, "segmentation.voxel_m"
    std::string help;
    /// Non-empty: a switch, given without a value, that sets `path` to this JSON value
    /// (`--ransac-full-budget` sets "options.sorsac.ransac_stop_at_tau" to false).
    std::string switch_value = {};
  };
  virtual std::vector<TrainFlag> train_flags() const { return {}; }
  /// Whether it recognises objects by their appearance, so that its score calibration must
  /// also see decoys (synth/decoys.h: pictures of the objects printed on boxes and cards)
  /// among its validation frames, the wrong answers such a recogniser gives.
  virtual bool calibrates_on_decoys() const { return false; }
  /// Its settings with every default: the manifest's "pipelines"."NAME" object.
  virtual nlohmann::json DefaultSettings() const = 0;
  /// Parses and validates `settings` (missing keys keep defaults, unknown keys are
  /// INVALID_ARGUMENT naming them) and returns the complete form.
  virtual absl::StatusOr<nlohmann::json> CheckSettings(const nlohmann::json& settings) const = 0;
  /// Trains its artefacts into ctx.out_dir (the file names its settings give); returns a
  /// record of the run (kept as "training" beside the settings), or null when it has nothing
  /// to train.
  virtual absl::StatusOr<nlohmann::json> Train(const TrainContext& ctx,
                                               const nlohmann::json& settings) const = 0;
  /// Loads its artefacts from bundle.dir(); `loaded` holds the pipelines of depends_on().
  virtual absl::StatusOr<std::shared_ptr<const LoadedPipeline>> Load(
      const nlohmann::json& settings,
      const ModelBundle& bundle,
      const LoadedPipelines& loaded,
      const BundleLoadOptions& options) const = 0;
};

}  // namespace scenepose
