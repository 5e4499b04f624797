#include "workflow/trainer.h"

#include <algorithm>
#include <chrono>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/status_macros.h"
#include "core/timing.h"
#include "geometry/normals.h"
#include "geometry/voxel_grid.h"
#include "io/bop_dataset.h"
#include "model/model_bundle.h"
#include "pipelines/registry.h"
#include "render/rasterizer.h"
#include "synth/procedural_objects.h"

namespace scenepose {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::map<int, std::string> ReadNames(const fs::path& dir) {
  std::map<int, std::string> names;
  std::ifstream in(dir / "objects.json");
  if (!in) return names;
  const json j = json::parse(in, nullptr, false);
  if (j.is_object()) {
    for (const auto& [k, v] : j.items()) {
      if (v.is_string()) names[std::atoi(k.c_str())] = v.get<std::string>();
      if (v.is_object() && v.contains("name"))
        names[std::atoi(k.c_str())] = v["name"].get<std::string>();
    }
  }
  return names;
}

std::string UtcStamp() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%dT%H%M%SZ", std::gmtime(&t));
  return buf;
}

}  // namespace

absl::StatusOr<std::vector<ObjectSource>> DiscoverObjects(const std::string& dir_str,
                                                          const std::string& units,
                                                          const std::string& default_set) {
  if (!units.empty() && units != "m" && units != "mm") {
    return absl::InvalidArgumentError("units must be 'm' or 'mm', got '" + units + "'");
  }
  if (dir_str == "procedural" || absl::StartsWith(dir_str, "procedural:")) {
    const std::string set = dir_str == "procedural" ? default_set : dir_str.substr(11);
    SP_ASSIGN_OR_RETURN(auto objects, ProceduralObjects(set));
    std::vector<ObjectSource> out;
    for (auto& p : objects) {
      ObjectSource s;
      s.id = p.id;
      s.name = p.name;
      s.symmetric = p.symmetric();
      s.symmetries = p.symmetries;
      s.symmetry_axis = p.symmetry_axis;
      s.procedural = std::make_shared<const Mesh>(std::move(p.mesh));
      out.push_back(std::move(s));
    }
    return out;
  }
  fs::path dir(dir_str);
  if (fs::is_regular_file(dir)) {  // one model file: object 1, named by its stem
    if (!IsModelFile(dir.string()))
      return absl::InvalidArgumentError("objects: " + dir_str +
                                        " is not a model file (.ply, .pcd, .obj, .gltf, .glb, "
                                        ".stl)");
    ObjectSource src;
    src.id = 1;
    src.name = dir.stem().string();
    src.path = dir.string();
    src.metres_per_unit = units == "mm" ? 1e-3 : 1.0;
    return std::vector<ObjectSource>{src};
  }
  if (!fs::is_directory(dir)) return absl::NotFoundError("objects folder not found: " + dir_str);
  if (!fs::exists(dir / "models_info.json") && fs::exists(dir / "models" / "models_info.json")) {
    dir /= "models";
  }
  std::vector<ObjectSource> out;
  if (fs::exists(dir / "models_info.json")) {
    SP_ASSIGN_OR_RETURN(auto info, ReadModelsInfo((dir / "models_info.json").string()));
    const auto names = ReadNames(dir);
    for (const auto& [id, mi] : info) {
      ObjectSource s;
      s.id = id;
      s.path = (dir / ("obj_" + BopId(id) + ".ply")).string();
      s.name = names.count(id) ? names.at(id) : "obj_" + BopId(id);
      s.metres_per_unit = units == "m" ? 1.0 : 1e-3;
      s.symmetric = mi.has_symmetries;
      s.symmetries = mi.symmetries;
      s.symmetry_axis = mi.symmetry_axis;
      if (!fs::exists(s.path))
        return absl::NotFoundError("models_info.json lists " + s.path + ", which is missing");
      out.push_back(s);
    }
  } else {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir)) {
      if (e.is_regular_file() && IsModelFile(e.path().string())) files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());
    int id = 1;
    for (const auto& f : files) {
      ObjectSource src;
      src.id = id++;
      src.name = f.stem().string();
      src.path = f.string();
      src.metres_per_unit = units == "mm" ? 1e-3 : 1.0;
      out.push_back(std::move(src));
    }
  }
  if (out.empty())
    return absl::InvalidArgumentError("no models (.ply, .pcd, .obj, .gltf, .glb, .stl) in " +
                                      dir.string());
  return out;
}

absl::StatusOr<ModelGeometry> LoadSource(const ObjectSource& source) {
  if (source.procedural) {
    ModelGeometry g;
    g.mesh = *source.procedural;
    g.points.points = g.mesh.vertices;
    g.points.normals = g.mesh.normals;
    g.points.colors = g.mesh.colors;
    return g;
  }
  return LoadModel(source.path, source.metres_per_unit);
}

absl::StatusOr<OrientedPoints> BuildSurface(const ModelGeometry& model, const SurfaceOptions& o) {
  if (!(o.voxel_m > 0)) return absl::InvalidArgumentError("surface voxel_m must be > 0");
  OrientedPoints surface;
  if (model.is_mesh()) {
    SP_ASSIGN_OR_RETURN(surface, ScanMesh(model.mesh, o.scan));
  } else {
    surface = model.points;
    surface.colors.clear();
    const double spacing = std::max(MedianSpacing(surface.points), 1e-4);
    NormalOptions no;
    no.radius_m = std::max(3.0 * spacing, 2.5 * o.voxel_m);
    SP_ASSIGN_OR_RETURN(surface.normals, EstimateNormals(surface.points, no, model.sensor_origin));
    KeepWithNormals(&surface);
    if (surface.size() < 10)
      return absl::InvalidArgumentError("point model: too few points with normals");
    if (o.point_normals == PointNormals::kScan) {
      SP_RETURN_IF_ERROR(OrientNormalsByVisibility(&surface, o.scan).status());
    }
    // kSensor: EstimateNormals already flipped them towards the sensor origin.
  }
  SP_ASSIGN_OR_RETURN(auto vox, VoxelDownsample(surface, {o.voxel_m}));
  return vox.cloud;
}

namespace {

// The pipelines to train, dependencies first (registry order), each with its checked settings.
using TrainPlan = std::vector<std::pair<const PipelineKind*, json>>;

// The pipeline, the ones asked for besides it and every one they depend on.
absl::StatusOr<std::set<std::string>> WantedPipelines(const TrainOptions& o) {
  std::set<std::string> wanted(o.also.begin(), o.also.end());
  wanted.insert(o.pipeline);
  for (bool grew = true; grew;) {
    grew = false;
    for (const std::string& name : std::vector<std::string>(wanted.begin(), wanted.end())) {
      const PipelineKind* k = FindPipelineKind(name);
      if (k == nullptr)
        return absl::InvalidArgumentError("train: unknown pipeline '" + name +
                                          "'; expected one of " + RegisteredPipelineNames());
      for (const auto& d : k->depends_on()) grew |= wanted.insert(d).second;
    }
  }
  return wanted;
}

// What to train with its checked settings; bad settings stop before anything is written.
absl::StatusOr<TrainPlan> PlanTraining(const TrainOptions& o) {
  const PipelineKind* main = FindPipelineKind(o.pipeline);
  if (main == nullptr) {
    return absl::InvalidArgumentError("train: unknown pipeline '" + o.pipeline +
                                      "'; expected one of " + RegisteredPipelineNames());
  }
  SP_ASSIGN_OR_RETURN(const std::set<std::string> wanted, WantedPipelines(o));
  for (const auto& [name, unused] : o.settings) {
    if (!wanted.count(name))
      return absl::InvalidArgumentError("train: settings given for pipeline '" + name +
                                        "', which is not trained");
  }
  TrainPlan plan;
  for (const PipelineKind* k : RegisteredPipelines()) {
    if (!wanted.count(k->name())) continue;
    json settings = k->DefaultSettings();
    if (auto it = o.settings.find(k->name()); it != o.settings.end()) {
      const json over = json::parse(it->second, nullptr, false);
      if (over.is_discarded() || !over.is_object()) {
        return absl::InvalidArgumentError("train: settings of " + k->name() +
                                          " are not a JSON object");
      }
      settings.merge_patch(over);
    }
    auto checked = k->CheckSettings(settings);
    if (!checked.ok())
      return absl::InvalidArgumentError("train: " + k->name() +
                                        " settings: " + std::string(checked.status().message()));
    plan.emplace_back(k, std::move(*checked));
  }
  return plan;
}

// A model read in the wrong units is a thousand times too large or too small: a 2 km mug or a
// 0.2 mm box. Objects a robot picks are between these.
constexpr double kMinObjectSizeM = 0.002, kMaxObjectSizeM = 10.0;

absl::Status CheckModelSize(const ObjectSource& src, const ModelGeometry& g) {
  const double size = BoundingBox(g.points.points).Extent().maxCoeff();
  if (size >= kMinObjectSizeM && size <= kMaxObjectSizeM) return absl::OkStatus();
  const bool mm = src.metres_per_unit < 0.01;
  return absl::InvalidArgumentError(absl::StrCat(
      "objects: ", src.path, " is ", size, " m across read in ", mm ? "millimetres" : "metres",
      ", outside ", kMinObjectSizeM, " .. ", kMaxObjectSizeM, " m; if its file is in ",
      mm ? "metres" : "millimetres", " pass --model-units ", mm ? "m" : "mm"));
}

// Writes every object's model and surface into the bundle; returns the manifest's object list.

absl::StatusOr<json> ExportObjects(const std::vector<ObjectSource>& sources,
                                   const TrainOptions& o,
                                   const fs::path& out,
                                   TrainContext* ctx,
                                   TrainReport* report) {
  json objects = json::array();
  std::map<int, Box3> extents;
  for (const auto& src : sources) {
    SP_ASSIGN_OR_RETURN(ModelGeometry g, LoadSource(src));
    if (!src.procedural) SP_RETURN_IF_ERROR(CheckModelSize(src, g));
    SP_ASSIGN_OR_RETURN(OrientedPoints surface, BuildSurface(g, o.surface));
    const std::string stem = "obj_" + BopId(src.id);
    std::string model_rel;
    if (g.is_mesh()) {
      model_rel = "models/" + stem + ".ply";
      SP_RETURN_IF_ERROR(SaveMeshPly((out / model_rel).string(), g.mesh, 1.0));
    } else {
      // Point models are stored with the oriented surface normals so they render as splats.
      model_rel = "models/" + stem + ".pcd";
      SP_RETURN_IF_ERROR(SaveOrientedPointsPcd((out / model_rel).string(), surface));
    }
    const std::string surface_rel = "surface/" + stem + ".pcd";
    SP_RETURN_IF_ERROR(SaveOrientedPointsPcd((out / surface_rel).string(), surface));
    const double diameter = Diameter(surface.points);
    for (const auto& p : surface.points) extents[src.id].Extend(p);
    objects.push_back(
        {{"id", src.id},
         {"name", src.name},
         {"model", model_rel},
         {"surface", surface_rel},
         {"surface_points", surface.size()},
         {"diameter_m", diameter},
         {"symmetric", src.symmetric},
         {"source", src.procedural ? "procedural" : fs::absolute(src.path).string()}});
    report->lines.push_back(absl::StrCat("object ", src.id, " ", src.name, ": ", surface.size(),
                                         " surface points, diameter ", diameter, " m"));
    ctx->objects.push_back({src.id, src.name, extents[src.id], surface, diameter, src.symmetric});
  }
  return objects;
}

// Writes the bundle's manifest.json.
absl::Status WriteManifest(const fs::path& out, const json& manifest) {
  std::ofstream f(out / "manifest.json");
  if (!f) return absl::InternalError("cannot write " + (out / "manifest.json").string());
  f << manifest.dump(2) << "\n";
  return f ? absl::OkStatus()
           : absl::InternalError("cannot write " + (out / "manifest.json").string());
}

// Fits the score calibrations, records them in the manifest and rewrites and reloads it.
absl::Status CalibrateBundle(const TrainOptions& o,
                             const std::shared_ptr<const ModelBundle>& loaded,
                             const fs::path& out,
                             json* manifest,
                             TrainReport* report) {
  CalibrationTrainOptions co = o.calibration;
  co.threads = o.threads;
  SP_ASSIGN_OR_RETURN(const std::vector<PipelineCalibration> cal,
                      TrainCalibration(loaded, co, o.progress));
  json record = json::object();
  for (const auto& c : cal) {
    json negatives = json::object();
    for (const auto& [id, n] : c.negatives) negatives[std::to_string(id)] = n;
    record[c.pipeline] = {{"calibrated", c.calibrated},
                          {"frames", c.frames},
                          {"decoy_frames", c.decoy_frames},
                          {"candidates", c.candidates},
                          {"correct_candidates", c.correct_candidates},
                          {"wrong_candidates_per_object", negatives}};
    if (!c.calibrated) {
      // Too few wrong answers to learn from: no calibration, the raw scores stay.
      record[c.pipeline]["raw_because"] = c.raw_because;
      report->lines.push_back(
          absl::StrCat("calibration of ", c.pipeline, ": none, scores stay raw: ", c.raw_because));
      continue;
    }
    (*manifest)["verification"]["calibration"][c.pipeline] = json::parse(c.calibration.ToJson());
    record[c.pipeline].update({{"kept", c.kept}, {"correct_kept", c.correct_kept}, {"ece", c.ece}});
    report->lines.push_back(absl::StrCat(
        "calibration of ", c.pipeline, ": ", c.candidates, " candidates (", c.correct_candidates,
        " correct) and ", c.kept, " kept detections (", c.correct_kept, " correct) on ", c.frames,
        " validation frames (", c.decoy_frames, " with decoys); ECE ", c.ece));
    const CalibrationCheck& h = c.holdout;
    if (h.frames > 0) {
      record[c.pipeline]["held_out"] = {
          {"frames", h.frames}, {"kept", h.kept},       {"correct_kept", h.correct_kept},
          {"ece", h.ece},       {"at_half", h.at_half}, {"correct_at_half", h.correct_at_half}};
      report->lines.push_back(absl::StrCat(
          "calibration of ", c.pipeline, ", held out: ", h.kept, " kept detections (",
          h.correct_kept, " correct) on ", h.frames, " frames; ECE ", h.ece,
          "; precision at "
          "score >= 0.5 ",
          h.at_half > 0 ? absl::StrCat(static_cast<double>(h.correct_at_half) / h.at_half)
                        : std::string("-"),
          " (", h.correct_at_half, " of ", h.at_half, ")"));
    } else {
      report->lines.push_back(absl::StrCat("calibration of ", c.pipeline,
                                           ": not checked on held-out frames (none asked for)"));
    }
  }
  record["presets"] = co.presets;
  record["scenes_per_preset"] = co.scenes;
  record["decoy_scenes_per_preset"] = co.decoy_scenes;
  record["decoys_per_scene"] = co.decoys_per_scene;
  record["held_out_scenes_per_preset"] = co.holdout_scenes;
  record["min_negatives"] = co.min_negatives;
  record["frames_per_scene"] = co.frames;
  record["seed"] = co.seed;
  (*manifest)["verification"]["validation"] = record;
  SP_RETURN_IF_ERROR(WriteManifest(out, *manifest));
  return LoadBundle(o.out_dir).status();
}

}  // namespace

absl::StatusOr<TrainReport> TrainBundle(const TrainOptions& o) {
  const SteadyTime t0 = Now();
  if (o.out_dir.empty()) return absl::InvalidArgumentError("train: --out is required");
  // What to train, dependencies first (registry order), each with its checked settings;
  // bad settings stop before anything is written.
  SP_ASSIGN_OR_RETURN(const TrainPlan plan, PlanTraining(o));
  SP_ASSIGN_OR_RETURN(auto sources, DiscoverObjects(o.objects_dir, o.units));
  const fs::path out(o.out_dir);
  std::error_code ec;
  fs::create_directories(out / "models", ec);
  fs::create_directories(out / "surface", ec);
  if (ec) return absl::InternalError("cannot create " + o.out_dir + ": " + ec.message());

  TrainReport report;
  TrainContext ctx;
  SP_ASSIGN_OR_RETURN(const json objects, ExportObjects(sources, o, out, &ctx, &report));
  json manifest = {
      {"format", "scenepose-bundle/1"},
      {"bundle_id", o.bundle_id.empty() ? fs::absolute(out).filename().string() : o.bundle_id},
      {"version", o.version.empty() ? UtcStamp() : o.version},
      {"default_pipeline", o.pipeline},
      {"units", "m"},
      {"objects", objects},
      {"pipelines", json::object()}};
  ctx.views_dir = o.views_dir;
  ctx.background = o.background;
  ctx.background_dir = o.background_dir;
  ctx.allow_partial_views = o.allow_partial_views;
  ctx.threads = o.threads;
  ctx.out_dir = o.out_dir;
  ctx.progress = o.progress;
  ctx.report = &report.lines;
  for (const auto& [kind, settings] : plan) {
    SP_ASSIGN_OR_RETURN(json record, kind->Train(ctx, settings));
    manifest["pipelines"][kind->name()] = settings;
    if (!record.is_null()) manifest["pipelines"][kind->name()]["training"] = record;
  }
  manifest["verification"] = json::parse(VerificationSettingsToJson(o.verification));
  SP_RETURN_IF_ERROR(WriteManifest(out, manifest));
  SP_ASSIGN_OR_RETURN(std::shared_ptr<const ModelBundle> loaded, LoadBundle(o.out_dir));
  if (o.calibrate) SP_RETURN_IF_ERROR(CalibrateBundle(o, loaded, out, &manifest, &report));
  report.objects = static_cast<int>(sources.size());
  report.seconds = MsSince(t0) / 1e3;
  return report;
}

}  // namespace scenepose
