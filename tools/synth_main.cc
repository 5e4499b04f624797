// scenepose-synth: the project's procedural objects, synthetic cluttered BOP datasets like the
// papers' (ln66 | jhuscene | textured | table), and training views.
//   scenepose-synth objects --set ln66|jhuscene|textured|all --out DIR
//   scenepose-synth scenes --preset P --objects DIR --out DIR --scenes N --frames M --seed S
//   scenepose-synth views --objects DIR --out DIR
//   scenepose-synth import-pcd --pcd FRAME.pcd --model CUT.pcd --out DIR  (a real frame + the
//     model cut out of it as a one-frame BOP set, ground truth = identity)
//   scenepose-synth sensor-stats --pcd FRAME.pcd | --depth FRAME.png [--simulate]  (depth noise,
//     steps and missing depth near edges of a frame, and of the Kinect model on its geometry)
#include <spdlog/spdlog.h>

#include <filesystem>
#include <map>
#include <sstream>

#include "io/bop_dataset.h"
#include "io/image_io.h"
#include "io/model_io.h"
#include "io/pcd_frame.h"
#include "synth/bop_writer.h"
#include "synth/decoys.h"
#include "synth/procedural_objects.h"
#include "synth/sensor_stats.h"
#include "synth/training_views.h"
#include "tool_common.h"

namespace fs = std::filesystem;
using namespace scenepose;

namespace {

int Error(const absl::Status& s) {
  spdlog::error("{}", s.ToString());
  return 1;
}

// A real organised frame and a model cut out of it (every model point is a scene point, so
// its pose is the identity) as a one-frame BOP dataset: labels and mask are the pixels the
// model's points project to where the measured depth agrees within `tolerance_m`.
int RunImportPcd(const std::string& pcd,
                 const std::string& model_path,
                 int object_id,
                 const std::string& out,
                 double tolerance_m) {
  auto frame = LoadPcdFrame(pcd, Intrinsics::Default());
  if (!frame.ok()) return Error(frame.status());
  auto model = LoadModel(model_path, 1.0);
  if (!model.ok()) return Error(model.status());
  RenderedFrame rf;
  rf.frame = std::move(*frame);
  rf.frame.frame_id = fs::path(pcd).stem().string();
  const Intrinsics& k = rf.frame.intrinsics;
  rf.labels = LabelImage(k.width, k.height);
  Image<uint8_t> mask(k.width, k.height);
  GtInfo info;
  for (const auto& p : model->points.points) {
    if (!(p.z() > 0)) continue;
    const Eigen::Vector2d uv = k.Project(p.cast<double>());
    const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
    if (!rf.labels.Contains(u, v) || std::abs(rf.frame.depth.at(u, v) - p.z()) > tolerance_m)
      continue;
    if (mask.at(u, v)) continue;
    mask.at(u, v) = 255;
    rf.labels.at(u, v) = object_id;
    ++info.px_count_visib;
    PixelBox& b = info.bbox_visib;
    if (b.empty()) b = {u, v, u, v};
    b.x_min = std::min(b.x_min, u), b.x_max = std::max(b.x_max, u);
    b.y_min = std::min(b.y_min, v), b.y_max = std::max(b.y_max, v);
  }
  if (info.px_count_visib == 0)
    return Error(absl::InvalidArgumentError(model_path + " has no point on a pixel of " + pcd));
  info.px_count_all = info.px_count_valid = info.px_count_visib;
  info.bbox_obj = info.bbox_visib;
  GtInstance gt;
  gt.object_id = object_id;
  gt.visib_fract = 1.0;
  rf.gt.push_back(gt);
  rf.gt_info.push_back(info);
  rf.mask_visib.push_back(std::move(mask));
  BopSceneWriter w(out, (fs::path(out) / "test").string(), 1);
  w.SetInfo("source", fs::absolute(pcd).string());
  if (auto st = w.Add(0, rf); !st.ok()) return Error(st);
  if (auto st = w.Finish(); !st.ok()) return Error(st);
  spdlog::info("wrote {}: 1 frame, object {} on {} pixels (identity pose)", out, object_id,
               info.px_count_visib);
  return 0;
}

void PrintStats(const char* what, const SensorStats& s) {
  std::printf(
      "%-22s planar noise %.2f mm at 1 m (%d patches), step %.2f mm at 1 m, missing %.1f %% "
      "(within edge bands %.1f %% of %d px; %.0f %% of it left of the near side)\n",
      what, 1e3 * s.planar_noise_at_1m, s.planar_patches, 1e3 * s.quantum_at_1m,
      100 * s.missing_fraction, 100 * s.edge_missing_fraction, s.edge_band_pixels,
      100 * s.shadow_left_share);
}

// Sensor statistics of a real frame and, with `simulate`, of the Kinect v1 model applied to
// that frame's own geometry (the check of tests/synth/kinect_statistics_test.cc).
int RunSensorStats(const std::string& pcd,
                   const std::string& depth_path,
                   const std::string& color_path,
                   double depth_scale,
                   bool simulate,
                   uint64_t seed) {
  Frame frame;
  if (!pcd.empty()) {
    auto f = LoadPcdFrame(pcd, Intrinsics::Default());
    if (!f.ok()) return Error(f.status());
    frame = std::move(*f);
  } else {
    auto d = ReadDepthImage(depth_path, depth_scale);
    if (!d.ok()) return Error(d.status());
    frame.depth = std::move(*d);
    frame.intrinsics = Intrinsics::Default();
    frame.intrinsics.width = frame.depth.width;
    frame.intrinsics.height = frame.depth.height;
    frame.intrinsics.cx = (frame.depth.width - 1) / 2.0;
    frame.intrinsics.cy = (frame.depth.height - 1) / 2.0;
    if (!color_path.empty()) {
      auto c = ReadColorImage(color_path);
      if (!c.ok()) return Error(c.status());
      frame.color = std::move(*c);
    }
  }
  auto real = MeasureSensorStats(frame.depth, frame.intrinsics);
  if (!real.ok()) return Error(real.status());
  PrintStats("frame", *real);
  if (simulate) {
    auto sim = ResimulateFrame(frame, SensorOptions::KinectV1(), seed);
    if (!sim.ok()) return Error(sim.status());
    auto s = MeasureSensorStats(sim->depth, sim->intrinsics);
    if (!s.ok()) return Error(s.status());
    PrintStats("Kinect v1 model", *s);
  }
  return 0;
}

int RunObjects(const std::string& set, const std::string& out) {
  auto objects = ProceduralObjects(set);
  if (!objects.ok()) return Error(objects.status());
  std::vector<BopModelEntry> models;
  for (const auto& p : *objects) models.push_back(BopModelOf(p));
  if (auto s = WriteBopModels(out, models); !s.ok()) return Error(s);
  spdlog::info("wrote {} objects ({}) to {}", models.size(), set, out);
  return 0;
}

/// Sensor flags: --clean first, then any effect set explicitly (negative = keep the default).
struct SensorFlags {
  bool clean = false;
  double noise = -1, quantum = -1, edge_dropout = -1, max_incidence = -1, color_noise = -1,
         gain = -1, offset = -1, temperature = -1;
  SensorOptions Apply(SensorOptions s) const {
    if (clean) s = SensorOptions::Clean();
    auto set = [](double flag, double* field) {
      if (flag >= 0) *field = flag;
    };
    set(noise, &s.depth_noise_at_1m);
    set(quantum, &s.quantum_at_1m);
    set(edge_dropout, &s.edge_dropout);
    set(max_incidence, &s.max_incidence_deg);
    set(color_noise, &s.color_noise);
    set(gain, &s.gain_jitter);
    set(offset, &s.offset_jitter);
    set(temperature, &s.temperature_jitter);
    return s;
  }
};

absl::Status WriteScene(const std::vector<SynthObject>& objects,
                        const SceneGeneratorOptions& o,
                        const std::string& root,
                        const std::string& split,
                        int scene_id,
                        int* frames,
                        int* instances,
                        std::vector<BopTarget>* targets = nullptr) {
  auto spec = GenerateScene(objects, o);
  if (!spec.ok()) return spec.status();
  BopSceneWriter writer(root, (fs::path(root) / split).string(), scene_id);
  writer.SetInfo("preset", PresetName(o.preset));
  writer.SetInfo("environment", spec->environment.name);
  for (int f = 0; f < o.frames; ++f) {
    auto frame = RenderSceneFrame(objects, *spec, f, o);
    if (!frame.ok()) return frame.status();
    if (auto s = writer.Add(f, *frame); !s.ok()) return s;
    ++*frames;
    *instances += static_cast<int>(frame->gt.size());
    // BOP'19 targets: the instances at least 10 % visible, counted per object.
    std::map<int, int> count;
    for (const auto& g : frame->gt)
      if (g.visib_fract >= 0.1) ++count[g.object_id];
    if (targets != nullptr)
      for (const auto& [id, n] : count) targets->push_back({scene_id, f, id, n});
  }
  spdlog::info("{} scene {}: {} in {}, {} objects, {} distractors, {} frames", split, scene_id,
               PresetName(o.preset), spec->environment.name, spec->objects.size(),
               spec->distractors.size(), o.frames);
  return writer.Finish();
}

// `scenepose-synth scenes`' flags.
struct ScenesFlags {
  std::string preset = "table", objects_dir, units, out, split = "test", environment;
  int scenes = 2, frames = 3;
  int background_scenes =
      1;  ///< jhuscene: object-free sequences per environment, each its own layout
  double sweep_deg = -1.0, jitter_deg = -1.0, camera_noise_mm = 0.0, camera_noise_deg = 0.0;
  std::string trajectory = "arc";
  uint64_t seed = 1;
  int decoys = 0;           ///< decoys (synth/decoys.h) per scene
  double max_tilt_deg = 0;  ///< objects lean by up to this much
  SensorFlags sensor;
};

int RunScenes(const ScenesFlags& f) {
  auto preset = ParseScenePreset(f.preset);
  if (!preset.ok()) return Error(preset.status());
  // `--objects procedural` means the preset's own set.
  const std::string own_set = *preset == ScenePreset::kTable     ? "demo"
                              : *preset == ScenePreset::kClutter ? "desk"
                                                                 : PresetName(*preset);
  auto objects = tools::LoadSynthObjects(f.objects_dir, f.units, own_set);
  if (!objects.ok()) return Error(objects.status());
  // The dataset carries its models (BOP layout) so tools can evaluate it on its own.
  std::vector<BopModelEntry> models;
  for (const auto& obj : *objects) {
    models.push_back({obj.id, obj.name, obj.mesh, obj.points, obj.symmetries, obj.symmetry_axis});
  }
  if (auto s = WriteBopModels((fs::path(f.out) / "models").string(), models); !s.ok())
    return Error(s);
  SceneGeneratorOptions o = SceneGeneratorOptions::ForPreset(*preset);
  o.frames = f.frames;
  if (f.sweep_deg >= 0.0) o.sweep_deg_per_frame = f.sweep_deg;
  if (f.jitter_deg >= 0.0) o.jitter_deg = f.jitter_deg;
  auto traj = ParseCameraTrajectory(f.trajectory);
  if (!traj.ok()) return Error(traj.status());
  o.trajectory = *traj;
  o.camera_pose_noise_m = f.camera_noise_mm * 1e-3;
  o.camera_pose_noise_deg = f.camera_noise_deg;
  o.sensor = f.sensor.Apply(o.sensor);
  o.max_tilt_deg = f.max_tilt_deg;
  if (f.decoys > 0) {
    DecoyOptions d;
    d.seed = f.seed;
    auto decoys = MakeDecoys(*objects, d);
    if (!decoys.ok()) return Error(decoys.status());
    o.decoys = std::move(*decoys);
    o.decoys_per_scene = f.decoys;
  }
  int n_frames = 0, instances = 0;
  std::vector<BopTarget> targets;
  const auto& envs = JhuSceneEnvironments();
  for (int sc = 1; sc <= f.scenes; ++sc) {
    o.seed = f.seed * 7919 + sc;
    o.environment = !f.environment.empty()              ? f.environment
                    : *preset == ScenePreset::kJhuScene ? envs[(sc - 1) % envs.size()]
                                                        : o.environment;
    if (auto s = WriteScene(*objects, o, f.out, f.split, sc, &n_frames, &instances, &targets);
        !s.ok())
      return Error(s);
  }
  const std::string targets_file = (fs::path(f.out) / (f.split + "_targets_bop19.json")).string();
  if (auto s = WriteBopTargets(targets_file, targets); !s.ok()) return Error(s);
  if (*preset == ScenePreset::kJhuScene) {
    // Object-free sequences of each environment for the background class (ICRA'16), each of
    // its own layout: scene e * background_scenes + k + 1 is environment e's k-th.
    int bg_frames = 0, none = 0;
    for (size_t e = 0; e < envs.size(); ++e) {
      for (int k = 0; k < f.background_scenes; ++k) {
        SceneGeneratorOptions b = o;
        b.environment = envs[e];
        b.min_objects = b.max_objects = 0;
        // The first layout's seed is the one a single sequence always had.
        b.seed = f.seed * 104729 + e + 7717 * static_cast<uint64_t>(k);
        const int id = static_cast<int>(e) * f.background_scenes + k + 1;
        if (auto s = WriteScene(*objects, b, f.out, "background", id, &bg_frames, &none); !s.ok())
          return Error(s);
      }
    }
    spdlog::info("wrote {} object-free background frames to {}/background", bg_frames, f.out);
  }
  spdlog::info("wrote {} frames with {} ground-truth instances to {}/{}", n_frames, instances,
               f.out, f.split);
  return 0;
}

int RunViews(const std::string& objects_dir,
             const std::string& units,
             const std::string& out,
             TrainingViewOptions o,
             const SensorFlags& sensor) {
  // A scan seen from around its sensor keeps its colours and sensor-facing normals.
  auto objects = tools::LoadSynthObjects(
      objects_dir, units, "all",
      o.viewpoints == "sensor" ? PointNormals::kSensor : PointNormals::kScan);
  if (!objects.ok()) return Error(objects.status());
  o.sensor = sensor.Apply(o.sensor);
  int total = 0;
  for (const auto& obj : *objects) {
    auto views = RenderTrainingViews(obj, o);
    if (!views.ok()) return Error(views.status());
    BopSceneWriter w(out, (fs::path(out) / "train").string(), obj.id);
    w.SetInfo("object", obj.name);
    w.SetInfo("viewpoints", o.viewpoints);
    w.SetInfo("all_orientations", o.all_resting_orientations ? "true" : "false");
    for (size_t i = 0; i < views->size(); ++i)
      if (auto s = w.Add(static_cast<int>(i), (*views)[i]); !s.ok()) return Error(s);
    if (auto s = w.Finish(); !s.ok()) return Error(s);
    total += static_cast<int>(views->size());
    spdlog::info("views of {} {}: {}", obj.id, obj.name, views->size());
  }
  const auto& envs = JhuSceneEnvironments();
  std::vector<std::string> all{"table"};
  all.insert(all.end(), envs.begin(), envs.end());
  all.push_back("cluttered_desk");
  for (size_t e = 0; e < all.size() && o.background_views > 0; ++e) {
    auto views = RenderBackgroundViews(all[e], o, *objects);
    if (!views.ok()) return Error(views.status());
    BopSceneWriter w(out, (fs::path(out) / "background").string(), static_cast<int>(e) + 1);
    w.SetInfo("environment", all[e]);
    for (size_t i = 0; i < views->size(); ++i)
      if (auto s = w.Add(static_cast<int>(i), (*views)[i]); !s.ok()) return Error(s);
    if (auto s = w.Finish(); !s.ok()) return Error(s);
  }
  spdlog::info(
      "wrote {} object views ({}/train) and {} background views per environment ({}/background)",
      total, out, o.background_views, out);
  return 0;
}

void AddSensorFlags(CLI::App* app, SensorFlags* f) {
  const SensorOptions d;
  auto dflt = [](double v) {
    std::ostringstream os;
    os << " (default " << v << ")";
    return os.str();
  };
  app->add_flag("--clean", f->clean,
                "turn every sensor effect off (then any effect flag turns it back on)");
  app->add_option("--depth-noise", f->noise,
                  "depth noise std at 1 m, metres, grows with range^2" + dflt(d.depth_noise_at_1m));
  app->add_option(
      "--quantum", f->quantum,
      "depth quantisation step at 1 m, metres, grows with range^2" + dflt(d.quantum_at_1m));
  app->add_option("--edge-dropout", f->edge_dropout,
                  "chance of losing a pixel at a depth jump" + dflt(d.edge_dropout));
  app->add_option("--max-incidence", f->max_incidence,
                  "no depth beyond this angle to the normal, degrees" + dflt(d.max_incidence_deg));
  app->add_option("--color-noise", f->color_noise,
                  "colour noise std, 0..255" + dflt(d.color_noise));
  app->add_option("--gain-jitter", f->gain,
                  "per-frame brightness gain jitter" + dflt(d.gain_jitter));
  app->add_option("--offset-jitter", f->offset,
                  "per-frame brightness offset jitter, 0..255" + dflt(d.offset_jitter));
  app->add_option("--temperature-jitter", f->temperature,
                  "per-frame red/blue balance jitter" + dflt(d.temperature_jitter));
}

// `scenepose-synth objects`' flags.
struct ObjectsFlags {
  std::string set = "all", out;
};

// Declares the `objects` subcommand and its flags.
CLI::App* AddObjectsCommand(CLI::App& app, ObjectsFlags* f) {
  auto* objects =
      app.add_subcommand("objects", "write a procedural object set as a BOP models/ folder (mm)");
  objects
      ->add_option("--set", f->set,
                   "ln66 | jhuscene | textured | desk (the clutter benchmark's eight) | all | demo "
                   "(link, node, "
                   "hammer, drill)")
      ->check(CLI::IsMember({"ln66", "jhuscene", "textured", "desk", "all", "demo"}))
      ->capture_default_str();
  objects->add_option("--out", f->out, "output folder")->required();
  return objects;
}

// Declares the camera motion flags of the `scenes` subcommand.
void AddSceneCameraFlags(CLI::App* scenes, ScenesFlags* f) {
  scenes
      ->add_option("--sweep-deg", f->sweep_deg,
                   "camera sweep: azimuth step per frame, degrees (-1: the preset's, 25 or 20; "
                   "small steps make "
                   "a hand-held video for tracking)")
      ->check(CLI::Range(-1.0, 180.0));
  scenes
      ->add_option("--jitter-deg", f->jitter_deg,
                   "hand-held jitter of each frame's camera, degrees std (-1: the preset's, 4)")
      ->check(CLI::Range(-1.0, 45.0));
  scenes
      ->add_option(
          "--trajectory", f->trajectory,
          "how the camera moves: arc (a hand-held sweep, --sweep-deg apart) | orbit (the "
          "environment's "
          "whole azimuth span at one elevation and distance) | random (each frame anywhere in the "
          "environment's ranges)")
      ->check(CLI::IsMember({"arc", "orbit", "random"}))
      ->capture_default_str();
  scenes
      ->add_option("--camera-noise-mm", f->camera_noise_mm,
                   "RMS error of the camera pose each frame reports (cam_R_w2c / cam_t_w2c), "
                   "millimetres; the "
                   "true pose is written beside it as cam_R_w2c_true / cam_t_w2c_true")
      ->check(CLI::Range(0.0, 1000.0))
      ->capture_default_str();
  scenes
      ->add_option("--camera-noise-deg", f->camera_noise_deg,
                   "RMS rotation error of the reported camera pose, degrees")
      ->check(CLI::Range(0.0, 45.0))
      ->capture_default_str();
}

// Declares the `scenes` subcommand and its flags.
CLI::App* AddScenesCommand(CLI::App& app, ScenesFlags* f) {
  auto* scenes = app.add_subcommand("scenes", "generate a BOP dataset of cluttered scenes");
  scenes
      ->add_option("--preset", f->preset,
                   "table | ln66 | jhuscene | textured | clutter (the known objects among at least "
                   "as many unknown "
                   "ones on a cluttered desk, Kinect v1 sensor)")
      ->check(CLI::IsMember({"table", "ln66", "jhuscene", "textured", "clutter"}))
      ->capture_default_str();
  scenes
      ->add_option("--objects", f->objects_dir,
                   "procedural (the preset's set; clutter: desk) | procedural:SET | BOP models/ "
                   "folder | folder of "
                   "PLY/PCD models")
      ->required();
  scenes->add_option("--model-units,--units", f->units, "units of the model files: m | mm")
      ->check(CLI::IsMember({"", "m", "mm"}));
  scenes->add_option("--out", f->out, "dataset root")->required();
  scenes->add_option("--split", f->split, "split folder name")->capture_default_str();
  scenes->add_option("--scenes", f->scenes, "number of scenes")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  scenes->add_option("--frames", f->frames, "camera poses per scene")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  scenes->add_option("--seed", f->seed, "random seed")->capture_default_str();
  scenes
      ->add_option("--decoys", f->decoys,
                   "look-alikes per scene that are none of the objects: boxes printed with "
                   "another object's picture, cards printed with a crop of an object's own")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  scenes
      ->add_option("--max-tilt-deg", f->max_tilt_deg,
                   "objects lean by up to this much off their resting orientations, degrees")
      ->check(CLI::Range(0.0, 90.0))
      ->capture_default_str();
  AddSceneCameraFlags(scenes, f);
  scenes->add_option("--environment", f->environment,
                     "force one environment: table | office_desk | lab_table | robot_platform | "
                     "inside_box | shelf | "
                     "cluttered_desk");
  scenes
      ->add_option("--background-scenes", f->background_scenes,
                   "jhuscene: object-free sequences of --frames poses per environment (the "
                   "background/ split), "
                   "each of its own layout")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  AddSensorFlags(scenes, &f->sensor);
  return scenes;
}

// `scenepose-synth views`' flags.
struct ViewsFlags {
  std::string objects, units, out;
  TrainingViewOptions vo;
  SensorFlags sensor;
};

// Declares the `views` subcommand and its flags.
CLI::App* AddViewsCommand(CLI::App& app, ViewsFlags* f) {
  auto* views =
      app.add_subcommand("views", "training views on a virtual turntable plus background views");
  TrainingViewOptions& vo = f->vo;
  views
      ->add_option("--objects", f->objects,
                   "procedural[:SET] | BOP models/ folder | folder of PLY/PCD models")
      ->required();
  views->add_option("--model-units,--units", f->units, "units of the model files: m | mm")
      ->check(CLI::IsMember({"", "m", "mm"}));
  views->add_option("--out", f->out, "output root (train/ and background/ splits)")->required();
  views->add_option("--azimuths", vo.azimuths, "views per elevation ring (30, 45, 60 degrees)")
      ->capture_default_str();
  views->add_option("--random-views", vo.random_views, "extra random viewpoints per object")
      ->capture_default_str();
  views
      ->add_option(
          "--viewpoints", vo.viewpoints,
          "turntable (objects on a table) | sensor (a scan cut from a frame, seen from a cone "
          "around its recording direction, no table)")
      ->check(CLI::IsMember({"turntable", "sensor"}))
      ->capture_default_str();
  views
      ->add_option("--cone", vo.cone_deg,
                   "sensor viewpoints: largest angle from the recording direction, degrees")
      ->capture_default_str();
  views->add_flag("--all-orientations", vo.all_resting_orientations,
                  "render the rings once per stable resting orientation (every face; for the "
                  "textured pipeline)");
  views->add_option("--background-views", vo.background_views, "object-free views per environment")
      ->capture_default_str();
  views
      ->add_option("--background-unknown", vo.background_unknown_objects,
                   "unknown objects (cables, mugs, boxes, other sets' objects) per background "
                   "view; 0 = none")
      ->capture_default_str();
  views->add_option("--seed", vo.seed, "random seed")->capture_default_str();
  AddSensorFlags(views, &f->sensor);
  return views;
}

// `scenepose-synth import-pcd`' flags.
struct ImportFlags {
  std::string pcd, model, out;
  int id = 1;
  double tol = 0.002;
};

// Declares the `import-pcd` subcommand and its flags.
CLI::App* AddImportCommand(CLI::App& app, ImportFlags* f) {
  auto* import =
      app.add_subcommand("import-pcd",
                         "a real organised PCD frame and a model cut out of it as a one-frame "
                         "BOP dataset (ground truth: identity pose)");
  import
      ->add_option("--pcd", f->pcd,
                   "organised frame (metres, fx = fy = 525, cx = 319.5, cy = 239.5)")
      ->required();
  import->add_option("--model", f->model, "model cut out of that frame (metres, same coordinates)")
      ->required();
  import->add_option("--object-id", f->id, "its object id")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  import->add_option("--tolerance", f->tol, "model point and measured depth agree within, m")
      ->capture_default_str();
  import->add_option("--out", f->out, "dataset root")->required();
  return import;
}

// `scenepose-synth sensor-stats`' flags.
struct StatsFlags {
  std::string pcd, depth, color;
  double scale = 0.001;
  bool simulate = false;
  uint64_t seed = 1;
};

// Declares the `sensor-stats` subcommand and its flags.
CLI::App* AddStatsCommand(CLI::App& app, StatsFlags* f) {
  auto* stats =
      app.add_subcommand("sensor-stats",
                         "depth noise on planar patches, depth steps and missing depth near "
                         "edges of a frame (and of the Kinect v1 model on its geometry)");
  auto* stats_src = stats->add_option("--pcd", f->pcd, "organised PCD frame (metres, f = 525)");
  stats
      ->add_option("--depth", f->depth,
                   "16-bit depth image (PNG / TIFF), f = 525, centred principal point")
      ->excludes(stats_src);
  stats->add_option("--color", f->color,
                    "colour image registered to --depth (for the simulation's dark surfaces)");
  stats->add_option("--depth-scale", f->scale, "metres per depth unit")->capture_default_str();
  stats->add_flag("--simulate", f->simulate,
                  "also measure the Kinect v1 model applied to the frame's geometry");
  stats->add_option("--seed", f->seed, "seed of the simulation")->capture_default_str();
  return stats;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "scenepose-synth: procedural objects, synthetic cluttered BOP datasets, training views"};
  std::string log_level = "info";
  tools::AddLogFlag(app, &log_level);
  app.require_subcommand(1);
  ObjectsFlags of;
  ScenesFlags sf;
  ViewsFlags vf;
  ImportFlags imf;
  StatsFlags stf;
  auto* objects = AddObjectsCommand(app, &of);
  AddScenesCommand(app, &sf);
  auto* views = AddViewsCommand(app, &vf);
  auto* import = AddImportCommand(app, &imf);
  auto* stats = AddStatsCommand(app, &stf);
  CLI11_PARSE(app, argc, argv);
  tools::SetUpLogging("synth", log_level);
  if (*stats) {
    if (stf.pcd.empty() == stf.depth.empty())
      return Error(absl::InvalidArgumentError("sensor-stats: give --pcd or --depth"));
    return RunSensorStats(stf.pcd, stf.depth, stf.color, stf.scale, stf.simulate, stf.seed);
  }
  if (*objects) return RunObjects(of.set, of.out);
  if (*import) return RunImportPcd(imf.pcd, imf.model, imf.id, imf.out, imf.tol);
  if (*views) return RunViews(vf.objects, vf.units, vf.out, vf.vo, vf.sensor);
  return RunScenes(sf);
}
