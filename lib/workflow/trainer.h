// scenepose-train's library side: discover object models in a folder, build each object's
// visible-surface samples with outward normals, and write a ModelBundle.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "io/model_io.h"
#include "model/verification_settings.h"
#include "render/virtual_scan.h"
#include "workflow/calibration_trainer.h"

namespace scenepose {

struct ObjectSource {
  int id = 0;
  std::string name;
  std::string path;  ///< model file; empty for a procedural object
  double metres_per_unit = 1.0;
  bool symmetric = false;
  std::shared_ptr<const Mesh> procedural;        ///< the mesh of a procedural object
  std::vector<Eigen::Isometry3d> symmetries;     ///< discrete symmetries, when known
  std::optional<Eigen::Vector3d> symmetry_axis;  ///< continuous symmetry axis, when known
};

/// `dir` is `procedural:SET` (the project's procedural objects, SET = demo | ln66 | jhuscene |
/// textured | all; plain `procedural` = `default_set`), a BOP models/ folder
/// (models_info.json present: millimetres, obj_XXXXXX.ply, names from objects.json when
/// present), any folder of .ply / .pcd models (metres, ids 1..N in file-name order, names =
/// file stems) or one .ply / .pcd file (object 1). `units` "m" or "mm" overrides the folder's; "" =
/// auto.
absl::StatusOr<std::vector<ObjectSource>> DiscoverObjects(const std::string& dir,
                                                          const std::string& units = "",
                                                          const std::string& default_set = "all");

/// The source's geometry in metres (reads the file, or copies the procedural mesh).
absl::StatusOr<ModelGeometry> LoadSource(const ObjectSource& source);

enum class PointNormals {
  kScan,    ///< orient PCA normals by virtual views (closed point models, e.g. link_uniform)
  kSensor,  ///< orient towards the recording sensor (PCD VIEWPOINT; a partial scan cut from a
            ///< frame)
};

struct SurfaceOptions {
  double voxel_m = 0.002;  ///< spacing of the stored surface samples, metres, > 0
  PointNormals point_normals = PointNormals::kScan;
  VirtualScanOptions scan;
};

/// Visible-surface samples with outward normals: meshes are scanned virtually (no internal
/// faces); point models get PCA normals oriented as `point_normals` says.
absl::StatusOr<OrientedPoints> BuildSurface(const ModelGeometry& model, const SurfaceOptions& o);

struct TrainOptions {
  /// The pipeline to train (pipelines/registry.h), with the pipelines it depends on; it
  /// becomes the bundle's default.
  std::string pipeline = "baseline";
  /// Also in the bundle (trained first), e.g. "baseline" beside a learned pipeline.
  std::vector<std::string> also{"baseline"};
  std::string objects_dir;
  std::string units;  ///< "", "m" or "mm"
  /// Training views for learned pipelines (scenepose-synth views: a BOP root with train/,
  /// one scene per object with labels/, and optionally background/); unused by baseline.
  std::string views_dir;
  /// Background class from views_dir/background: "auto" (when present), "on", "off".
  std::string background = "auto";
  /// Recorded (or rendered) object-free frames of one environment per sub-folder, for
  /// pipelines with per-environment models; "" = none.
  std::string background_dir;
  /// Per pipeline name: a JSON object of settings over that pipeline's defaults (missing keys
  /// keep them, unknown keys are INVALID_ARGUMENT), e.g.
  /// {"midlevel", R"({"segmentation": {"voxel_m": 0.005}})"}.
  std::map<std::string, std::string> settings;
  /// textured: accept turntable views of objects resting one way only (scenepose-synth views
  /// without --all-orientations); they hold none of the faces a dropped object turns up.
  bool allow_partial_views = false;
  int threads = 2;  ///< data-parallel threads of the learned stages, >= 1
  std::function<void(const std::string&)> progress;  ///< one line per step; may be empty
  std::string out_dir;
  std::string bundle_id;  ///< "" = the output folder's name
  std::string version;    ///< "" = a UTC timestamp
  SurfaceOptions surface;
  VerificationSettings verification;
  /// Fit the score calibration of every pipeline on rendered validation frames (without it
  /// scores stay raw).
  bool calibrate = true;
  CalibrationTrainOptions calibration;
};

struct TrainReport {
  int objects = 0;
  double seconds = 0.0;
  std::vector<std::string> lines;  ///< one human-readable line per object
};

/// Writes `out_dir`/manifest.json, models/ and surface/, then each pipeline's settings and
/// artefacts (its Train), then loads the result once to prove it valid.
absl::StatusOr<TrainReport> TrainBundle(const TrainOptions& options);

}  // namespace scenepose
