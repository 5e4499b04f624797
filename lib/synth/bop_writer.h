// Writes BOP-format datasets (millimetres on disk): models/ with models_info.json and
// objects.json, and split/scene folders with rgb/, depth/ (uint16 mm), labels/ (uint16 object
// ids per pixel, our addition for segmentation scoring), mask_visib/ (one 8-bit mask per
// instance), scene_camera.json, scene_gt.json and scene_gt_info.json.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/geometry_types.h"
#include "synth/procedural_objects.h"
#include "synth/scene_generator.h"

namespace scenepose {

struct BopModelEntry {
  int id = 0;
  std::string name;
  Mesh mesh;              ///< metres; or, for point models,
  OrientedPoints points;  ///< metres (written as a PLY without faces)
  /// Discrete symmetries (object frame, metres) other than the identity.
  std::vector<Eigen::Isometry3d> symmetries;
  /// Axis of a continuous symmetry through the origin, if any.
  std::optional<Eigen::Vector3d> symmetry_axis;
};

/// Writes `dir`/obj_XXXXXX.ply (mm), models_info.json and objects.json.
absl::Status WriteBopModels(const std::string& dir, const std::vector<BopModelEntry>& models);
/// A procedural object as a BOP model: its mesh and symmetries.
BopModelEntry BopModelOf(const ProceduralObject& p);

/// Writes one scene folder frame by frame.
class BopSceneWriter {
 public:
  /// `split_dir`/`BopId(scene_id)` is created; `root_dir`/camera.json is written when absent.
  BopSceneWriter(std::string root_dir, std::string split_dir, int scene_id);
  absl::Status Add(int im_id, const RenderedFrame& frame);
  /// A key of the scene's scene_info.json (our addition: preset, environment).
  void SetInfo(const std::string& key, const std::string& value);
  /// Writes the scene's json files.
  absl::Status Finish();

 private:
  std::string root_, dir_;
  std::map<std::string, std::string> info_;
  std::map<int, std::string> camera_, gt_, gt_info_;  // im_id -> json text
  bool camera_written_ = false;
};

}  // namespace scenepose
