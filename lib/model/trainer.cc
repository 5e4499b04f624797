#include "model/trainer.h"

#include <algorithm>
#include <chrono>
#include <ctime>
#include <filesystem>
#include <set>
#include <optional>
#include <fstream>

#include <nlohmann/json.hpp>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/status_macros.h"
#include "core/timing.h"
#include "geometry/normals.h"
#include "geometry/voxel_grid.h"
#include "io/bop_dataset.h"
#include "model/model_bundle.h"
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
      if (v.is_object() && v.contains("name")) names[std::atoi(k.c_str())] = v["name"].get<std::string>();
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
    const std::string ext = absl::AsciiStrToLower(dir.extension().string());
    if (ext != ".ply" && ext != ".pcd") return absl::InvalidArgumentError("objects: " + dir_str + " is not a .ply or .pcd model");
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
      if (!fs::exists(s.path)) return absl::NotFoundError("models_info.json lists " + s.path + ", which is missing");
      out.push_back(s);
    }
  } else {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir)) {
      const std::string ext = absl::AsciiStrToLower(e.path().extension().string());
      if (e.is_regular_file() && (ext == ".ply" || ext == ".pcd")) files.push_back(e.path());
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
  if (out.empty()) return absl::InvalidArgumentError("no .ply or .pcd models in " + dir.string());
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
    if (surface.size() < 10) return absl::InvalidArgumentError("point model: too few points with normals");
    if (o.point_normals == PointNormals::kScan) {
      SP_RETURN_IF_ERROR(OrientNormalsByVisibility(&surface, o.scan).status());
    }
    // kSensor: EstimateNormals already flipped them towards the sensor origin.
  }
  SP_ASSIGN_OR_RETURN(auto vox, VoxelDownsample(surface, {o.voxel_m}));
  return vox.cloud;
}

namespace {

// Reads the views, trains the midlevel model and writes its files into the bundle.
absl::StatusOr<json> TrainMidlevelArtefacts(const TrainOptions& o, const std::set<int>& ids, TrainReport* report) {
  if (o.views_dir.empty()) return absl::InvalidArgumentError("train midlevel: --views is required (scenepose-synth views)");
  SP_ASSIGN_OR_RETURN(BopDataset train, BopDataset::Open(o.views_dir, "train"));
  struct Ref {
    const BopDataset* set;
    BopFrameRef ref;
  };
  std::vector<Ref> refs;
  std::set<int> seen;
  std::optional<BopDataset> background;
  for (const auto& r : train.frames()) refs.push_back({&train, r});
  const bool has_bg = fs::is_directory(fs::path(o.views_dir) / "background");
  if (o.background == "on" && !has_bg) {
    return absl::InvalidArgumentError("train midlevel: --background on but " + o.views_dir + "/background is missing");
  }
  if (has_bg && o.background != "off") {
    SP_ASSIGN_OR_RETURN(background, BopDataset::Open(o.views_dir, "background"));
    for (const auto& r : background->frames()) refs.push_back({&*background, r});
  }
  // Object views of objects outside the bundle are skipped; every bundle object needs views.
  std::vector<Ref> use;
  std::vector<int> cls;
  for (const auto& r : refs) {
    int c = 0;
    if (r.set == &train) {
      SP_ASSIGN_OR_RETURN(BopFrame f, r.set->Read(r.ref));
      if (f.gt.empty() || !ids.count(f.gt[0].object_id)) continue;
      if (f.labels.empty()) {
        return absl::InvalidArgumentError(absl::StrCat("train midlevel: view ", r.ref.scene_id, "/", r.ref.im_id,
                                                       " has no labels/ image"));
      }
      c = f.gt[0].object_id;
      seen.insert(c);
    }
    use.push_back(r);
    cls.push_back(c);
  }
  for (int id : ids) {
    if (!seen.count(id)) return absl::InvalidArgumentError(absl::StrCat("train midlevel: no training views of object ", id, " in ", o.views_dir));
  }
  auto get = [&](int i) -> absl::StatusOr<MidlevelTrainingView> {
    SP_ASSIGN_OR_RETURN(BopFrame f, use[i].set->Read(use[i].ref));
    MidlevelTrainingView v;
    v.frame = std::move(f.frame);
    v.labels = std::move(f.labels);
    v.class_id = cls[i];
    return v;
  };
  MidlevelTrainingReport rep;
  SP_ASSIGN_OR_RETURN(MidlevelModel model,
                      TrainMidlevel(static_cast<int>(use.size()), get, o.midlevel.segmentation, o.threads, o.progress, &rep));
  const fs::path out(o.out_dir);
  std::error_code ec;
  fs::create_directories((out / o.midlevel.color_codebook).parent_path(), ec);
  fs::create_directories((out / o.midlevel.svm).parent_path(), ec);
  SP_RETURN_IF_ERROR(model.color.Save((out / o.midlevel.color_codebook).string()));
  SP_RETURN_IF_ERROR(model.shape.Save((out / o.midlevel.shape_codebook).string()));
  SP_RETURN_IF_ERROR(model.svm.Save((out / o.midlevel.svm).string()));
  report->lines.push_back(absl::StrCat("midlevel: ", rep.views, " views, ", rep.patches, " patches, ", rep.classes,
                                       " classes", model.has_background() ? " (with background)" : "", "; codebooks ",
                                       rep.color_codewords, " + ", rep.shape_codewords, "; descriptors ",
                                       rep.descriptor_s, " s, codebooks ", rep.codebook_s, " s, patches ",
                                       rep.patches_s, " s, SVM ", rep.svm_s, " s; training accuracy ",
                                       rep.train_accuracy));
  return json{{"views", rep.views},
              {"patches", rep.patches},
              {"classes", model.svm.classes()},
              {"color_codewords", rep.color_codewords},
              {"shape_codewords", rep.shape_codewords},
              {"train_accuracy", rep.train_accuracy},
              {"seconds", rep.descriptor_s + rep.codebook_s + rep.patches_s + rep.svm_s}};
}

// Turntable views of objects resting as modelled show only their upper faces; a textured
// model built from them misses every face a dropped object turns up (recall 0.84 -> 0.48 on
// the textured set). scenepose-synth records how it rendered the views.
absl::Status CheckTexturedViews(const BopDataset& train, bool allow_partial) {
  std::set<std::string> partial;
  for (const auto& entry : fs::directory_iterator(train.split_dir())) {
    std::ifstream in(entry.path() / "scene_info.json");
    if (!in) continue;  // recorded views: nothing to check
    const json info = json::parse(in, nullptr, false);
    if (!info.is_object()) continue;
    if (info.value("viewpoints", "turntable") == "turntable" && info.value("all_orientations", "true") == "false") {
      partial.insert(info.value("object", entry.path().filename().string()));
    }
  }
  if (partial.empty() || allow_partial) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat("train textured: the views of ", absl::StrJoin(partial, ", "),
                   " show each object resting one way only, so the model would miss the faces a dropped object turns "
                   "up; render them with `scenepose-synth views --all-orientations` (or pass --allow-partial-views)"));
}

// SIFT keypoints of every training view inside the object's labels, lifted to 3-D and moved
// into the object frame by the view's ground-truth pose, merged across views.
absl::StatusOr<json> TrainTexturedArtefacts(const TrainOptions& o, const std::map<int, Box3>& extents, TrainReport* report) {
  if (o.views_dir.empty()) return absl::InvalidArgumentError("train textured: --views is required (scenepose-synth views, or recorded views with poses)");
  const SteadyTime t0 = Now();
  SP_ASSIGN_OR_RETURN(BopDataset train, BopDataset::Open(o.views_dir, "train"));
  SP_RETURN_IF_ERROR(CheckTexturedViews(train, o.allow_partial_views));
  std::map<int, TexturedObjectModel> objects;
  std::map<int, int> views;
  int done = 0;
  for (const auto& ref : train.frames()) {
    SP_ASSIGN_OR_RETURN(BopFrame f, train.Read(ref));
    ++done;
    if (o.progress && done % 50 == 0) o.progress(absl::StrCat("textured: ", done, " / ", train.frames().size(), " views"));
    for (const GtInstance& gt : f.gt) {
      if (!extents.count(gt.object_id)) continue;  // not an object of this bundle
      if (f.labels.empty()) {
        return absl::InvalidArgumentError(absl::StrCat("train textured: view ", ref.scene_id, "/", ref.im_id, " has no labels/ image"));
      }
      if (f.frame.color.empty()) {
        return absl::InvalidArgumentError(absl::StrCat("train textured: view ", ref.scene_id, "/", ref.im_id, " has no colour image"));
      }
      std::vector<uint8_t> mask(f.labels.size());
      for (size_t i = 0; i < mask.size(); ++i) mask[i] = f.labels.data[i] == gt.object_id;
      SP_ASSIGN_OR_RETURN(Features3d feats, ExtractFeatures3d(f.frame, mask, o.textured.options.sift));
      TexturedObjectModel& m = objects[gt.object_id];
      m.id = gt.object_id;
      m.extent = extents.at(gt.object_id);
      const Eigen::Isometry3d to_object = gt.pose.inverse();
      for (size_t i = 0; i < feats.size(); ++i) m.features.points.push_back((to_object * feats.points[i].cast<double>()).cast<float>());
      m.features.descriptors.insert(m.features.descriptors.end(), feats.descriptors.begin(), feats.descriptors.end());
      ++views[gt.object_id];
    }
  }
  std::vector<TexturedObjectModel> list;
  json per_object = json::object();
  for (const auto& [id, box] : extents) {
    auto it = objects.find(id);
    if (it == objects.end() || it->second.features.size() < 4) {
      return absl::InvalidArgumentError(absl::StrCat("train textured: object ", id, " has ",
                                                     it == objects.end() ? 0 : it->second.features.size(),
                                                     " SIFT features in the views of ", o.views_dir, " (need >= 4)"));
    }
    per_object[std::to_string(id)] = {{"views", views[id]}, {"features", it->second.features.size()}};
    report->lines.push_back(absl::StrCat("textured: object ", id, ": ", it->second.features.size(), " features from ",
                                         views[id], " views"));
    list.push_back(std::move(it->second));
  }
  SP_ASSIGN_OR_RETURN(TexturedModel model, TexturedModel::Build(std::move(list), o.textured.options.match));
  const fs::path out = fs::path(o.out_dir) / o.textured.features;
  std::error_code ec;
  fs::create_directories(out.parent_path(), ec);
  SP_RETURN_IF_ERROR(model.Save(out.string()));
  return json{{"views", done}, {"objects", per_object}, {"seconds", MsSince(t0) / 1e3}};
}

}  // namespace

absl::StatusOr<TrainReport> TrainBundle(const TrainOptions& o) {
  const SteadyTime t0 = Now();
  if (o.out_dir.empty()) return absl::InvalidArgumentError("train: --out is required");
  if (o.pipeline != "baseline" && o.pipeline != "midlevel" && o.pipeline != "textured") {
    return absl::InvalidArgumentError("train: unknown pipeline '" + o.pipeline + "'; expected baseline, midlevel or textured");
  }
  if (o.pipeline == "textured") {
    SP_RETURN_IF_ERROR(o.textured.options.Validate());
    SP_RETURN_IF_ERROR(ParsePoseSampler(o.textured.default_registration).status());
  }
  if (o.pipeline == "midlevel") SP_RETURN_IF_ERROR(o.midlevel.segmentation.Validate());
  SP_RETURN_IF_ERROR(o.settings.preprocess.Validate());
  SP_RETURN_IF_ERROR(o.settings.library.Validate());
  SP_RETURN_IF_ERROR(o.settings.orr.Validate());
  SP_ASSIGN_OR_RETURN(auto sources, DiscoverObjects(o.objects_dir, o.units));
  const fs::path out(o.out_dir);
  std::error_code ec;
  fs::create_directories(out / "models", ec);
  fs::create_directories(out / "surface", ec);
  if (ec) return absl::InternalError("cannot create " + o.out_dir + ": " + ec.message());

  TrainReport report;
  json objects = json::array();
  std::map<int, Box3> extents;
  for (const auto& src : sources) {
    SP_ASSIGN_OR_RETURN(ModelGeometry g, LoadSource(src));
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
    objects.push_back({{"id", src.id}, {"name", src.name}, {"model", model_rel},
                       {"surface", surface_rel}, {"surface_points", surface.size()},
                       {"diameter_m", diameter}, {"symmetric", src.symmetric},
                       {"source", src.procedural ? "procedural" : fs::absolute(src.path).string()}});
    report.lines.push_back(absl::StrCat("object ", src.id, " ", src.name, ": ", surface.size(),
                                        " surface points, diameter ", diameter, " m, pair width ",
                                        o.settings.library.PairWidth(diameter), " m"));
  }
  json manifest = {{"format", "scenepose-bundle/1"},
                   {"bundle_id", o.bundle_id.empty() ? fs::absolute(out).filename().string() : o.bundle_id},
                   {"version", o.version.empty() ? UtcStamp() : o.version},
                   {"default_pipeline", "baseline"},
                   {"units", "m"},
                   {"objects", objects},
                   {"pipelines", {{"baseline", json::parse(SettingsToJson(o.settings))}}}};
  if (o.pipeline == "midlevel") {
    std::set<int> ids;
    for (const auto& src : sources) ids.insert(src.id);
    SP_ASSIGN_OR_RETURN(json info, TrainMidlevelArtefacts(o, ids, &report));
    manifest["pipelines"]["midlevel"] = json::parse(MidlevelSettingsToJson(o.midlevel));
    manifest["pipelines"]["midlevel"]["training"] = info;
    manifest["default_pipeline"] = "midlevel";
  }
  if (o.pipeline == "textured") {
    SP_ASSIGN_OR_RETURN(json info, TrainTexturedArtefacts(o, extents, &report));
    manifest["pipelines"]["textured"] = json::parse(TexturedSettingsToJson(o.textured));
    manifest["pipelines"]["textured"]["training"] = info;
    manifest["default_pipeline"] = "textured";
  }
  manifest["verification"] = json::parse(VerificationSettingsToJson(o.verification));
  auto write = [&]() -> absl::Status {
    std::ofstream f(out / "manifest.json");
    if (!f) return absl::InternalError("cannot write " + (out / "manifest.json").string());
    f << manifest.dump(2) << "\n";
    return f ? absl::OkStatus() : absl::InternalError("cannot write " + (out / "manifest.json").string());
  };
  SP_RETURN_IF_ERROR(write());
  SP_ASSIGN_OR_RETURN(std::shared_ptr<const ModelBundle> loaded, ModelBundle::Load(o.out_dir));
  if (o.calibrate) {
    CalibrationTrainOptions co = o.calibration;
    co.threads = o.threads;
    SP_ASSIGN_OR_RETURN(const std::vector<PipelineCalibration> cal, TrainCalibration(loaded, co, o.progress));
    json record = json::object();
    for (const auto& c : cal) {
      manifest["verification"]["calibration"][c.pipeline] = json::parse(c.calibration.ToJson());
      record[c.pipeline] = {{"frames", c.frames}, {"candidates", c.candidates}, {"correct_candidates", c.correct_candidates},
                            {"kept", c.kept}, {"correct_kept", c.correct_kept}, {"ece", c.ece}};
      report.lines.push_back(absl::StrCat("calibration of ", c.pipeline, ": ", c.candidates, " candidates (",
                                          c.correct_candidates, " correct) and ", c.kept, " kept detections (",
                                          c.correct_kept, " correct) on ", c.frames, " validation frames; ECE ", c.ece));
    }
    record["presets"] = co.presets;
    record["scenes_per_preset"] = co.scenes;
    record["frames_per_scene"] = co.frames;
    record["seed"] = co.seed;
    manifest["verification"]["validation"] = record;
    SP_RETURN_IF_ERROR(write());
    SP_RETURN_IF_ERROR(ModelBundle::Load(o.out_dir).status());
  }
  report.objects = static_cast<int>(sources.size());
  report.seconds = MsSince(t0) / 1e3;
  return report;
}

}  // namespace scenepose
