#include "eval/model_points.h"

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/status_macros.h"
#include "geometry/surface_sampling.h"
#include "io/bop_dataset.h"
#include "io/model_io.h"

namespace scenepose {

absl::StatusOr<std::map<int, EvalModel>> LoadEvalModels(const std::string& models_dir,
                                                        int num_points,
                                                        uint64_t seed) {
  namespace fs = std::filesystem;
  SP_ASSIGN_OR_RETURN(auto info,
                      ReadModelsInfo((fs::path(models_dir) / "models_info.json").string()));
  std::map<int, std::string> names;
  if (std::ifstream in(fs::path(models_dir) / "objects.json"); in) {
    const auto j = nlohmann::json::parse(in, nullptr, false);
    if (j.is_object()) {
      for (const auto& [k, v] : j.items())
        if (v.is_string()) names[std::atoi(k.c_str())] = v.get<std::string>();
    }
  }
  std::map<int, EvalModel> out;
  for (const auto& [id, mi] : info) {
    const std::string path = (fs::path(models_dir) / ("obj_" + BopId(id) + ".ply")).string();
    SP_ASSIGN_OR_RETURN(ModelGeometry g, LoadModel(path, 1e-3));
    EvalModel m;
    m.name = names.count(id) ? names[id] : "obj_" + BopId(id);
    m.diameter_m = mi.diameter_m;
    m.symmetric = mi.has_symmetries;
    if (g.is_mesh()) {
      SP_ASSIGN_OR_RETURN(OrientedPoints s, SampleSurface(g.mesh, {num_points, seed + id}));
      m.points = std::move(s.points);
      m.mesh = std::move(g.mesh);
    } else {
      m.points = std::move(g.points.points);
    }
    out[id] = std::move(m);
  }
  return out;
}

std::map<int, std::vector<Vec3f>> PointsOf(const std::map<int, EvalModel>& models) {
  std::map<int, std::vector<Vec3f>> out;
  for (const auto& [id, m] : models) out[id] = m.points;
  return out;
}

}  // namespace scenepose
