// ModelBundle: the objects and trained artefacts a server loads once and shares, immutable,
// among all workers. On disk: `manifest.json` plus files named in it, paths relative to the
// bundle folder, metres:
//
//   { "format": "scenepose-bundle/1", "bundle_id": "demo", "version": "...",
//     "default_pipeline": "baseline",
//     "objects": [ { "id": 1, "name": "link", "model": "meshes/obj_000001.ply",
//                    "surface": "surface/obj_000001.pcd", "surface_points": 5321,
//                    "diameter_m": 0.2497, "symmetric": false } ],
//     "pipelines": { "NAME": { ...that pipeline's settings and artefact file names... }, ... },
//     "verification": { "default_mode": "global", ...options...,
//                       "calibration": { "NAME": {...ScoreCalibration...},
//                                        "NAME/ppf": {...}, ... },  (per recogniser)
//                       "validation": {...a record of the calibration run...} } }
//
// The bundle knows no pipeline by name: each entry of "pipelines" is parsed and loaded by the
// pipeline registered under that name (pipelines/registry.h: LoadBundle), which hands back its
// loaded artefacts; the bundle keeps them in a map by name.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry_types.h"
#include "io/model_io.h"
#include "model/verification_settings.h"
#include "render/rasterizer.h"
#include "verification/calibration.h"
#include "verification/verification_object.h"

namespace scenepose {

struct BundleObject {
  int id = 0;
  std::string name;
  std::string model_file;       ///< relative to the bundle
  std::string surface_file;     ///< relative to the bundle
  Mesh mesh;                    ///< empty for point models
  OrientedPoints model_points;  ///< the model file's points (splats for point models)
  OrientedPoints surface;       ///< visible-surface samples, outward normals (trained artefact)
  double diameter_m = 0.0;
  bool symmetric = false;
  Box3 extent;
};

/// `o` as the rasterizer draws it at `pose`: its mesh, or its surface samples as splats when
/// it is a point model. Points into `o`.
RenderObject RenderObjectOf(const BundleObject& o, const Eigen::Isometry3d& pose);

struct BundleLoadOptions {
  /// Also build PCL's ObjRecRANSAC as the "pcl" recognizer (slower start-up).
  bool with_pcl_recognizer = false;
  /// The largest model file an object of the bundle may have (the server's --max-model-mb);
  /// a larger one is refused before it is read.
  uint64_t max_model_file_bytes = kDefaultMaxModelFileBytes;
};

/// What a pipeline loaded from the bundle (its settings and trained models); each pipeline
/// derives its own. Immutable once loaded and shared by every worker.
class PipelineArtefacts {
 public:
  virtual ~PipelineArtefacts() = default;
};

class ModelBundle;
/// Loads the manifest's "pipelines" object (name -> settings) for `bundle` (objects loaded,
/// no pipelines yet): the registry's loader (pipelines/registry.h) or a test's.
using PipelineLoader =
    std::function<absl::StatusOr<std::map<std::string, std::shared_ptr<const PipelineArtefacts>>>(
        const nlohmann::json& pipelines,
        const ModelBundle& bundle,
        const BundleLoadOptions& options)>;

class ModelBundle {
 public:
  /// Loads and validates `dir`/manifest.json; `loader` loads its pipelines. INVALID_ARGUMENT /
  /// NOT_FOUND name the file (and field) that is missing or inconsistent.
  static absl::StatusOr<std::shared_ptr<const ModelBundle>> Load(const std::string& dir,
                                                                 const PipelineLoader& loader,
                                                                 const BundleLoadOptions& o = {});

  const std::string& id() const { return id_; }
  const std::string& version() const { return version_; }
  const std::string& dir() const { return dir_; }
  const std::vector<BundleObject>& objects() const { return objects_; }
  const BundleObject* Find(int id) const;
  const std::string& default_pipeline() const { return default_pipeline_; }
  /// The names of the pipelines this bundle holds, sorted.
  std::vector<std::string> pipelines() const;
  /// The loaded artefacts of pipeline `name`, or nullptr when the bundle has none.
  const PipelineArtefacts* artefacts(const std::string& name) const;
  const VerificationSettings& verification() const { return verification_; }
  /// The verifier's view of every object, by id.
  const std::map<int, const VerificationObject*>& verification_objects() const {
    return verification_index_;
  }
  /// The score calibration of `pipeline`'s candidates from `recognizer` ("", "orr" or "pcl":
  /// the pipeline's own, kept under its name; others under "PIPELINE/RECOGNIZER"), or nullptr when
  /// the bundle has none for it (scores then stay raw).
  const ScoreCalibration* calibration(const std::string& pipeline,
                                      const std::string& recognizer = "") const;
  static std::string CalibrationKey(const std::string& pipeline, const std::string& recognizer);
  double load_ms() const { return load_ms_; }

 private:
  absl::Status LoadVerification(const nlohmann::json& manifest, const std::string& where);
  std::string id_, version_, dir_, default_pipeline_;
  std::vector<BundleObject> objects_;
  std::map<std::string, std::shared_ptr<const PipelineArtefacts>> pipelines_;
  VerificationSettings verification_;
  std::vector<VerificationObject> verification_objects_;
  std::map<int, const VerificationObject*> verification_index_;
  std::map<std::string, ScoreCalibration> calibrations_;
  double load_ms_ = 0.0;
};

}  // namespace scenepose
