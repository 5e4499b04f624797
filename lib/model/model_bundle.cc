#include "model/model_bundle.h"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/status_macros.h"
#include "core/timing.h"
#include "io/model_io.h"

namespace scenepose {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr char kFormat[] = "scenepose-bundle/1";
// A bundle's stated diameter must agree with its surface points to this relative tolerance.
constexpr double kDiameterTolerance = 0.05;

absl::StatusOr<BundleObject> LoadObject(const json& e,
                                        const fs::path& dir,
                                        size_t index,
                                        const BundleLoadOptions& lo) {
  const std::string where = absl::StrCat("manifest.json objects[", index, "]");
  BundleObject o;
  try {
    o.id = e.at("id").get<int>();
    o.name = e.at("name").get<std::string>();
    o.model_file = e.at("model").get<std::string>();
    o.surface_file = e.at("surface").get<std::string>();
    o.diameter_m = e.at("diameter_m").get<double>();
    o.symmetric = e.value("symmetric", false);
  } catch (const std::exception& ex) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": ", ex.what()));
  }
  if (o.id <= 0 || o.id > 65535) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": id ", o.id, " outside 1..65535"));
  }
  const fs::path model_path = dir / o.model_file, surface_path = dir / o.surface_file;
  for (const auto& p : {model_path, surface_path}) {
    if (!fs::is_regular_file(p)) {
      return absl::NotFoundError(
          absl::StrCat("bundle file missing: ", p.string(), " (", where, ")"));
    }
  }
  auto geometry = LoadModel(model_path.string(), 1.0, lo.max_model_file_bytes);
  if (!geometry.ok()) {
    const bool over_bound = absl::IsResourceExhausted(geometry.status());
    return absl::InvalidArgumentError(
        absl::StrCat(where, ": ", geometry.status().message(),
                     over_bound ? "; the server's --max-model-mb sets the bound" : ""));
  }
  o.mesh = std::move(geometry->mesh);
  o.model_points = std::move(geometry->points);
  auto surface = LoadOrientedPointsPcd(surface_path.string());
  if (!surface.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": ", surface.status().message()));
  }
  o.surface = *std::move(surface);
  const size_t stated = e.value("surface_points", size_t{0});
  if (stated != o.surface.size()) {
    return absl::InvalidArgumentError(absl::StrCat(
        surface_path.string(), ": holds ", o.surface.size(), " points; manifest says ", stated));
  }
  const double measured = Diameter(o.surface.points);
  if (!(o.diameter_m > 0) ||
      std::abs(measured - o.diameter_m) > kDiameterTolerance * o.diameter_m) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": diameter_m ", o.diameter_m,
                                                   " disagrees with ", surface_path.string(), " (",
                                                   measured, " m): wrong units?"));
  }
  o.extent = BoundingBox(o.model_points.points);
  return o;
}

}  // namespace

absl::StatusOr<std::shared_ptr<const ModelBundle>> ModelBundle::Load(const std::string& dir_str,
                                                                     const PipelineLoader& loader,
                                                                     const BundleLoadOptions& lo) {
  const SteadyTime t0 = Now();
  const fs::path dir(dir_str);
  const fs::path manifest_path = dir / "manifest.json";
  std::ifstream in(manifest_path);
  if (!in) return absl::NotFoundError("bundle manifest not found: " + manifest_path.string());
  const json m = json::parse(in, nullptr, false);
  if (m.is_discarded() || !m.is_object()) {
    return absl::InvalidArgumentError(manifest_path.string() + ": not valid JSON");
  }
  auto bundle = std::shared_ptr<ModelBundle>(new ModelBundle());
  bundle->dir_ = dir_str;
  try {
    if (m.value("format", std::string()) != kFormat) {
      return absl::InvalidArgumentError(
          absl::StrCat(manifest_path.string(), ": format must be '", kFormat, "'"));
    }
    bundle->id_ = m.at("bundle_id").get<std::string>();
    bundle->version_ = m.at("version").get<std::string>();
    bundle->default_pipeline_ = m.value("default_pipeline", std::string());
    if (!m.contains("objects") || !m["objects"].is_array() || m["objects"].empty()) {
      return absl::InvalidArgumentError(manifest_path.string() +
                                        ": needs a non-empty 'objects' list");
    }
  } catch (const std::exception& ex) {
    return absl::InvalidArgumentError(manifest_path.string() + ": " + ex.what());
  }
  std::set<int> ids;
  for (size_t i = 0; i < m["objects"].size(); ++i) {
    SP_ASSIGN_OR_RETURN(BundleObject o, LoadObject(m["objects"][i], dir, i, lo));
    if (!ids.insert(o.id).second) {
      return absl::InvalidArgumentError(
          absl::StrCat(manifest_path.string(), ": object id ", o.id, " appears twice"));
    }
    bundle->objects_.push_back(std::move(o));
  }
  const json pipelines = m.contains("pipelines") ? m["pipelines"] : json::object();
  if (!pipelines.is_object())
    return absl::InvalidArgumentError(manifest_path.string() + ": 'pipelines' must be an object");
  {
    auto loaded = loader(pipelines, *bundle, lo);
    if (!loaded.ok()) {
      return absl::Status(loaded.status().code(),
                          absl::StrCat("bundle ", dir_str, ": ", loaded.status().message()));
    }
    bundle->pipelines_ = std::move(*loaded);
  }
  const auto names = bundle->pipelines();
  if (names.empty())
    return absl::InvalidArgumentError(manifest_path.string() + ": holds no pipeline");
  if (bundle->default_pipeline_.empty())
    bundle->default_pipeline_ = names.front();  // a manifest without one
  if (std::find(names.begin(), names.end(), bundle->default_pipeline_) == names.end()) {
    return absl::InvalidArgumentError(manifest_path.string() + ": default_pipeline '" +
                                      bundle->default_pipeline_ + "' is not in this bundle (" +
                                      absl::StrJoin(names, ", ") + ")");
  }
  SP_RETURN_IF_ERROR(bundle->LoadVerification(m, manifest_path.string()));
  bundle->load_ms_ = MsSince(t0);
  return std::shared_ptr<const ModelBundle>(bundle);
}

std::vector<std::string> ModelBundle::pipelines() const {
  std::vector<std::string> p;
  for (const auto& [name, unused] : pipelines_) p.push_back(name);
  return p;
}

const PipelineArtefacts* ModelBundle::artefacts(const std::string& name) const {
  auto it = pipelines_.find(name);
  return it == pipelines_.end() ? nullptr : it->second.get();
}

std::string ModelBundle::CalibrationKey(const std::string& pipeline,
                                        const std::string& recognizer) {
  // PCL's port is ObjRecRANSAC too: its raw score means ours.
  return recognizer.empty() || recognizer == "orr" || recognizer == "pcl"
             ? pipeline
             : pipeline + "/" + recognizer;
}

const ScoreCalibration* ModelBundle::calibration(const std::string& pipeline,
                                                 const std::string& recognizer) const {
  auto it = calibrations_.find(CalibrationKey(pipeline, recognizer));
  return it == calibrations_.end() ? nullptr : &it->second;
}

absl::Status ModelBundle::LoadVerification(const json& m, const std::string& where) {
  const std::vector<std::string> pipelines = this->pipelines();
  if (m.contains("verification")) {
    json settings = m["verification"];
    json calibration = json::object();
    if (settings.is_object()) {
      if (settings.contains("calibration")) calibration = settings["calibration"];
      settings.erase("calibration");
      settings.erase("validation");  // a record of the calibration run
    }
    auto s = VerificationSettingsFromJson(settings.dump());
    if (!s.ok())
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": verification: ", s.status().message()));
    verification_ = *s;
    if (!calibration.is_object())
      return absl::InvalidArgumentError(where + ": verification.calibration must be an object");
    for (const auto& [name, c] : calibration.items()) {
      const std::string pipeline = name.substr(0, name.find('/'));  // "NAME" or "NAME/RECOGNIZER"
      if (std::find(pipelines.begin(), pipelines.end(), pipeline) == pipelines.end()) {
        return absl::InvalidArgumentError(absl::StrCat(where, ": verification.calibration.", name,
                                                       ": no such pipeline in the bundle"));
      }
      auto cal = ScoreCalibration::FromJson(c.dump());
      if (!cal.ok())
        return absl::InvalidArgumentError(
            absl::StrCat(where, ": verification.calibration.", name, ": ", cal.status().message()));
      calibrations_.emplace(name, std::move(*cal));
    }
  }
  verification_objects_.reserve(objects_.size());
  for (const auto& o : objects_) {
    auto v = BuildVerificationObject(o.id, o.name, o.surface, o.mesh, o.model_points,
                                     verification_.objects);
    if (!v.ok())
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": object ", o.id, ": ", v.status().message()));
    verification_objects_.push_back(std::move(*v));
  }
  for (const auto& v : verification_objects_) verification_index_[v.id] = &v;
  return absl::OkStatus();
}

RenderObject RenderObjectOf(const BundleObject& o, const Eigen::Isometry3d& pose) {
  RenderObject r;
  if (!o.mesh.triangles.empty()) {
    r.mesh = &o.mesh;
  } else {
    r.points = &o.surface;
  }
  r.pose = pose;
  return r;
}

const BundleObject* ModelBundle::Find(int id) const {
  for (const auto& o : objects_)
    if (o.id == id) return &o;
  return nullptr;
}

}  // namespace scenepose
