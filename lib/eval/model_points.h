// P_M for the pose criterion: points sampled uniformly on each model of a BOP models/ folder
// (meshes), or the model's points (point models). Metres.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry_types.h"

namespace scenepose {

struct EvalModel {
  std::string name;
  std::vector<Vec3f> points;  ///< P_M, object frame, metres
  double diameter_m = 0.0;
  bool symmetric = false;
  Mesh mesh;  ///< for drawing (empty for point models, which draw `points` as splats)
};

/// Reads models_info.json and obj_XXXXXX.ply (mm) from `models_dir`; `num_points` samples
/// per mesh (seeded, so every run scores against the same P_M).
absl::StatusOr<std::map<int, EvalModel>> LoadEvalModels(const std::string& models_dir,
                                                        int num_points = 2000,
                                                        uint64_t seed = 1);

/// id -> P_M view of LoadEvalModels' result.
std::map<int, std::vector<Vec3f>> PointsOf(const std::map<int, EvalModel>& models);

}  // namespace scenepose
