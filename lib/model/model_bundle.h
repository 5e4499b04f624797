// ModelBundle: the objects and trained artefacts a server loads once and shares, immutable,
// among all workers. On disk: `manifest.json` plus files named in it, paths relative to the
// bundle folder, metres:
//
//   { "format": "scenepose-bundle/1", "bundle_id": "demo", "version": "...",
//     "default_pipeline": "baseline",
//     "objects": [ { "id": 1, "name": "link", "model": "meshes/obj_000001.ply",
//                    "surface": "surface/obj_000001.pcd", "surface_points": 5321,
//                    "diameter_m": 0.2497, "symmetric": false } ],
//     "pipelines": { "baseline": { ...settings... },
//                    "midlevel": { "segmentation": {...}, "default_registration": "GO",
//                                  "color_codebook": "midlevel/codebook_color.bin",
//                                  "shape_codebook": "midlevel/codebook_shape.bin",
//                                  "svm": "midlevel/svm.bin" },
//                    "textured": { "default_registration": "SORSAC",
//                                  "features": "textured/features.bin", "options": {...} } },
//     "verification": { "default_mode": "global", ...options...,
//                       "calibration": { "baseline": {...ScoreCalibration...}, ... },
//                       "validation": {...a record of the calibration run...} } }
//
// "default_pipeline" may name "midlevel" / "textured" only when its artefacts are present.
#pragma once

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "absl/status/statusor.h"
#include "core/geometry_types.h"
#include "model/pipeline_settings.h"
#include "registration/model_library.h"
#include "registration/recognizer.h"

namespace scenepose {

struct BundleObject {
  int id = 0;
  std::string name;
  std::string model_file;   ///< relative to the bundle
  std::string surface_file; ///< relative to the bundle
  Mesh mesh;                ///< empty for point models
  OrientedPoints model_points;  ///< the model file's points (splats for point models)
  OrientedPoints surface;   ///< visible-surface samples, outward normals (trained artefact)
  double diameter_m = 0.0;
  bool symmetric = false;
  Box3 extent;
};

struct BundleLoadOptions {
  /// Also build PCL's ObjRecRANSAC as the "pcl" recognizer (slower start-up).
  bool with_pcl_recognizer = false;
};

class ModelBundle {
 public:
  /// Loads and validates `dir`/manifest.json. INVALID_ARGUMENT / NOT_FOUND name the file
  /// (and field) that is missing or inconsistent.
  static absl::StatusOr<std::shared_ptr<const ModelBundle>> Load(const std::string& dir,
                                                                 const BundleLoadOptions& o = {});

  const std::string& id() const { return id_; }
  const std::string& version() const { return version_; }
  const std::string& dir() const { return dir_; }
  const std::vector<BundleObject>& objects() const { return objects_; }
  const BundleObject* Find(int id) const;
  const std::string& default_pipeline() const { return default_pipeline_; }
  /// "baseline" always; "midlevel" / "textured" when the bundle holds their trained artefacts.
  std::vector<std::string> pipelines() const;
  const BaselineSettings& baseline() const { return baseline_; }
  /// nullptr when the bundle was not trained for the midlevel pipeline.
  const MidlevelModel* midlevel() const { return midlevel_ ? &*midlevel_ : nullptr; }
  const MidlevelSettings& midlevel_settings() const { return midlevel_settings_; }
  /// nullptr when the bundle was not trained for the textured pipeline.
  const TexturedModel* textured() const { return textured_ ? &*textured_ : nullptr; }
  const TexturedSettings& textured_settings() const { return textured_settings_; }
  const VerificationSettings& verification() const { return verification_; }
  /// The verifier's view of every object, by id.
  const std::map<int, const VerificationObject*>& verification_objects() const { return verification_index_; }
  /// The score calibration of `pipeline`, or nullptr when the bundle has none for it (scores
  /// then stay raw).
  const ScoreCalibration* calibration(const std::string& pipeline) const;
  /// "orr" (always) or "pcl" (when loaded with it); nullptr when absent.
  const Recognizer* recognizer(const std::string& name) const;
  std::vector<std::string> recognizers() const;
  double load_ms() const { return load_ms_; }

 private:
  static absl::Status LoadVerification(const nlohmann::json& manifest, const std::string& where,
                                       const std::vector<std::string>& pipelines, ModelBundle* bundle);
  std::string id_, version_, dir_, default_pipeline_;
  std::vector<BundleObject> objects_;
  BaselineSettings baseline_;
  MidlevelSettings midlevel_settings_;
  std::optional<MidlevelModel> midlevel_;
  TexturedSettings textured_settings_;
  std::optional<TexturedModel> textured_;
  VerificationSettings verification_;
  std::vector<VerificationObject> verification_objects_;
  std::map<int, const VerificationObject*> verification_index_;
  std::map<std::string, ScoreCalibration> calibrations_;
  std::shared_ptr<const ModelLibrary> library_;
  std::unique_ptr<Recognizer> orr_, pcl_;
  double load_ms_ = 0.0;
};

}  // namespace scenepose
