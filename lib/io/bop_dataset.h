// BOP-format datasets (https://bop.felk.cvut.cz/datasets): reading scenes, frames and ground
// truth, models_info.json, and writing results CSV. BOP files are millimetres; everything
// returned here is metres.
#pragma once

#include <Eigen/Geometry>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/frame.h"

namespace scenepose {

struct GtInstance {
  int object_id = 0;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  ///< object-to-camera, metres
  double visib_fract = -1.0;  ///< from scene_gt_info.json; -1 when unknown
};

struct BopFrameRef {
  int scene_id = 0;
  int im_id = 0;
};

struct BopFrame {
  BopFrameRef ref;
  Frame frame;
  std::vector<GtInstance> gt;
  LabelImage labels;  ///< per-pixel object ids from labels/, empty when the set has none
  /// The camera's true pose in the world (scene_camera.json cam_R_w2c_true / cam_t_w2c_true,
  /// our addition for frames whose reported pose carries a simulated error), else the
  /// reported one (frame.camera_to_world, from cam_R_w2c / cam_t_w2c), else unset.
  std::optional<Eigen::Isometry3d> true_camera_to_world;
};

/// Per-object entry of models_info.json, converted to metres.
struct BopModelInfo {
  double diameter_m = 0.0;
  Eigen::Vector3d min_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d size_m = Eigen::Vector3d::Zero();
  bool has_symmetries = false;
  std::vector<Eigen::Isometry3d> symmetries;     ///< symmetries_discrete, metres
  std::optional<Eigen::Vector3d> symmetry_axis;  ///< first of symmetries_continuous
};

class BopDataset {
 public:
  /// `dir` is a BOP root (holding models/ and split folders) or one split folder (holding
  /// scene folders). `split` picks a split of a root; empty picks "test" when present, else
  /// the only split (INVALID_ARGUMENT when ambiguous).
  static absl::StatusOr<BopDataset> Open(const std::string& dir, const std::string& split = "");

  const std::vector<BopFrameRef>& frames() const { return frames_; }
  /// Reads one frame with its ground truth (empty when the set has no scene_gt.json).
  absl::StatusOr<BopFrame> Read(const BopFrameRef& ref) const;
  /// models/ beside the split, or empty when there is none.
  const std::string& models_dir() const { return models_dir_; }
  const std::string& split_dir() const { return split_dir_; }
  bool has_ground_truth() const { return has_gt_; }
  /// A string of the scene's scene_info.json (our addition: "preset", "environment", ...), or
  /// "" when the file or the key is missing.
  std::string SceneInfo(int scene_id, const std::string& key) const;

  struct SceneData;  ///< parsed scene_camera / scene_gt (defined in the .cc)

 private:
  std::string split_dir_;
  std::string models_dir_;
  bool has_gt_ = false;
  std::vector<BopFrameRef> frames_;
  std::map<int, std::shared_ptr<const SceneData>> scenes_;
};

/// The camera poses of a scene_camera.json (cam_R_w2c / cam_t_w2c, inverted: camera-to-world,
/// metres) by image id; images without them are left out. NOT_FOUND / INVALID_ARGUMENT.
absl::StatusOr<std::map<int, Eigen::Isometry3d>> ReadSceneCameraPoses(const std::string& path);

/// Reads models/models_info.json (millimetres) into metres, keyed by obj_id.
absl::StatusOr<std::map<int, BopModelInfo>> ReadModelsInfo(const std::string& path);

/// One row of a BOP results file.
struct BopResult {
  int scene_id = 0;
  int im_id = 0;
  int obj_id = 0;
  double score = 0.0;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  ///< metres
  double time_s = -1.0;                                    ///< per image; -1 when unknown
};

/// A pose as a BOP results file's `R,t` fields: R's 9 entries row-major and t in millimetres,
/// each space-separated.
std::string BopPoseFields(const Eigen::Isometry3d& pose);
/// Writes `scene_id,im_id,obj_id,score,R,t,time` with R row-major and t in millimetres.
absl::Status WriteBopResultsCsv(const std::string& path, const std::vector<BopResult>& rows);
/// Reads a results file written by WriteBopResultsCsv (or the BOP toolkit).
absl::StatusOr<std::vector<BopResult>> ReadBopResultsCsv(const std::string& path);

/// One entry of BOP's test targets file (test_targets_bop19.json): object `obj_id` is
/// present `inst_count` times in image (scene_id, im_id).
struct BopTarget {
  int scene_id = 0;
  int im_id = 0;
  int obj_id = 0;
  int inst_count = 0;
};
/// NOT_FOUND when the file is missing, INVALID_ARGUMENT naming the entry when malformed.
absl::StatusOr<std::vector<BopTarget>> ReadBopTargets(const std::string& path);
absl::Status WriteBopTargets(const std::string& path, const std::vector<BopTarget>& targets);

/// "000042" style BOP names.
std::string BopId(int id, int width = 6);

}  // namespace scenepose
