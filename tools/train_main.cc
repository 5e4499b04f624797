// scenepose-train: builds a model bundle from object models.
//   scenepose-train --pipeline baseline --objects DIR [--views DIR] --out DIR
#include <spdlog/spdlog.h>

#include <map>
#include <stdexcept>

#include "absl/strings/str_split.h"
#include "core/guard.h"
#include "pipelines/registry.h"
#include "tool_common.h"
#include "workflow/train_flags.h"
#include "workflow/trainer.h"

using namespace scenepose;

namespace {

// The flags of scenepose-train that are not TrainOptions fields, with their defaults.
struct TrainFlags {
  std::string log_level = "info", normals = "scan";
  std::vector<std::string> sets;
  /// Each pipeline's short flags for its settings (workflow/train_flags.h), and the values
  /// given (a switch's: unused).
  std::vector<TrainFlagEntry> flags;
  std::map<std::string, std::string> flag_values;
  bool no_calibration = false;
  std::string presets = "clutter,table";
  bool presets_sensor = false;
  std::string features;
  std::string verification;
};

// Declares the pipeline, object, view and thread flags.
void AddInputFlags(CLI::App& app, TrainFlags* f, TrainOptions* o) {
  tools::AddLogFlag(app, &f->log_level);
  app.add_option("--pipeline", o->pipeline, "pipeline to train: " + RegisteredPipelineNames())
      ->capture_default_str();
  app.add_option(
         "--objects", o->objects_dir,
         "procedural[:SET] (SET = demo|ln66|jhuscene|textured|all), a BOP models/ folder "
         "(models_info.json: mm), one model file, or a folder of them (ids 1, 2, ... in name "
         "order): PLY (vertex colours or a UV texture), PCD, OBJ + MTL, glTF / GLB, STL")
      ->required();
  app.add_option("--model-units,--units", o->units,
                 "units of the model files: m | mm (default: mm for a BOP models/ folder, m "
                 "otherwise; glTF is metres by its specification)")
      ->check(CLI::IsMember({"", "m", "mm"}));
  app.add_option(
      "--views", o->views_dir,
      "training views from scenepose-synth views, or recorded views with poses (BOP root with "
      "train/ [+ background/]); midlevel, textured");
  app.add_option(
      "--background", o->background_dir,
      "object-free frames of the robot's environments, one environment per scene (a BOP root with "
      "background/, as scenepose-synth scenes --preset jhuscene writes, or a split folder): "
      "hierarchical");
  app.add_option("--background-class", o->background,
                 "midlevel: background class from VIEWS/background: auto | on | off")
      ->check(CLI::IsMember({"auto", "on", "off"}))
      ->capture_default_str();
  app.add_option("--threads", o->threads, "threads for descriptors and training")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
}

// Declares --set and every registered pipeline's short setting flags.
void AddSettingFlags(CLI::App& app, TrainFlags* f) {
  // Settings of one pipeline go in as JSON over its defaults: `--set NAME.KEY.KEY=VALUE`
  // (repeatable) for any of them, and the flags below as short names of the papers' ones.
  app.add_option(
      "--set", f->sets,
      "a pipeline setting over its default, PIPELINE.KEY[.KEY...]=JSON-VALUE (repeatable), e.g. "
      "midlevel.segmentation.voxel_m=0.005; the keys are those of the manifest's pipelines object");
  // Each pipeline's short flags for its settings (PipelineKind::train_flags()), once per flag,
  // with the help of every pipeline that declares it.
  auto table = TrainFlagsOf(RegisteredPipelines());
  if (!table.ok()) throw std::logic_error(table.status().ToString());  // the registry's bug
  f->flags = std::move(*table);
  for (const TrainFlagEntry& e : f->flags) {
    if (e.is_switch)
      app.add_flag(e.flag, e.help);
    else
      app.add_option(e.flag, f->flag_values[e.flag], e.help);
  }
}

// Declares the output and point-normal flags.
void AddOutputFlags(CLI::App& app, TrainFlags* f, TrainOptions* o) {
  app.add_option("--out", o->out_dir, "bundle folder to write")->required();
  app.add_option("--bundle-id", o->bundle_id, "bundle id (default: the folder name)");
  app.add_option("--version", o->version, "bundle version (default: UTC timestamp)");
  app.add_option("--point-normals", f->normals,
                 "orientation of point-model normals: scan (virtual views, closed models) | "
                 "sensor (towards the PCD VIEWPOINT, partial scans cut from a frame)")
      ->check(CLI::IsMember({"scan", "sensor"}))
      ->capture_default_str();
  app.add_flag("--allow-partial-views", o->allow_partial_views,
               "textured: accept turntable views rendered without --all-orientations");
}

// Declares the score calibration and default verification flags.
void AddCalibrationFlags(CLI::App& app, TrainFlags* f, TrainOptions* o) {
  app.add_flag("--no-calibration", f->no_calibration,
               "skip the score calibration (scores then stay the recognisers' raw scores)");
  app.add_option("--validation-presets", f->presets,
                 "scene presets of the rendered validation frames the calibration is fitted on "
                 "(comma-separated)")
      ->capture_default_str();
  app.add_option("--validation-scenes", o->calibration.scenes, "validation scenes per preset")
      ->capture_default_str();
  app.add_option("--validation-frames", o->calibration.frames, "camera poses per validation scene")
      ->capture_default_str();
  app.add_option("--validation-seed", o->calibration.seed, "seed of the validation scenes")
      ->capture_default_str();
  app.add_option("--validation-decoy-scenes", o->calibration.decoy_scenes,
                 "validation scenes per preset holding decoys (pictures of the objects printed "
                 "on boxes and cards), for pipelines that recognise appearance (textured)")
      ->capture_default_str();
  app.add_option("--validation-holdout-scenes", o->calibration.holdout_scenes,
                 "held-out validation scenes per preset the fitted calibration is checked on "
                 "(0: no check)")
      ->capture_default_str();
  app.add_option("--min-negatives", o->calibration.min_negatives,
                 "a calibration is used only if its validation frames held at least this many "
                 "wrong candidates of every object; else scores stay raw")
      ->capture_default_str();
  app.add_flag(
      "--validation-presets-sensor", f->presets_sensor,
      "render the validation frames with each preset's own sensor instead of the Kinect v1 model");
  app.add_option("--calibration-samples", o->calibration.samples_csv,
                 "write every validation candidate's verification features and label here (CSV)");
  app.add_option("--calibration-l2", o->calibration.fit.l2,
                 "ridge penalty of the candidate calibration")
      ->capture_default_str();
  app.add_option("--calibration-features", f->features,
                 "the verification features the candidate calibration uses (comma-separated; "
                 "default: the robust "
                 "set, see the README)");
  f->verification = VerificationModeName(o->verification.default_mode);
  app.add_option("--verification", f->verification,
                 "default verification of the bundle: none | local | global | pcl-go | pcl-papazov")
      ->check(CLI::IsMember({"none", "local", "global", "pcl-go", "pcl-papazov"}))
      ->capture_default_str();
}

// Copies the calibration and verification flags into `o`.
void ApplyCalibrationFlags(const TrainFlags& f, TrainOptions* o) {
  o->calibrate = !f.no_calibration;
  o->verification.default_mode = *ParseVerificationMode(f.verification);  // checked by IsMember
  o->calibration.presets.clear();
  for (const auto& p : absl::StrSplit(f.presets, ',')) o->calibration.presets.emplace_back(p);
  o->calibration.kinect_sensor = !f.presets_sensor;
  if (!f.features.empty()) {
    o->calibration.fit.features.clear();
    for (const auto& ft : absl::StrSplit(f.features, ','))
      o->calibration.fit.features.emplace_back(ft);
  }
}

// Turns every pipeline setting given (short flags, --set) into JSON patches of o->settings;
// 2 (logged) when a flag or --set does not fit, else 0.
int ApplySettingFlags(const CLI::App& app, const TrainFlags& f, TrainOptions* o) {
  if (o->pipeline != "baseline") o->also = {"baseline"};  // every bundle can also run the baseline
  std::map<std::string, std::string> given;
  for (const TrainFlagEntry& e : f.flags) {
    if (app.count(e.flag) == 0) continue;
    given[e.flag] = e.is_switch ? "" : f.flag_values.at(e.flag);
  }
  const absl::Status applied = ApplyTrainFlags(f.flags, given, f.sets, o);
  if (!applied.ok()) {
    spdlog::error("{}", std::string(applied.message()));
    return 2;
  }
  return 0;
}

// Trains and writes the bundle, logging its report; 1 (logged) when training fails.
int Train(TrainOptions& o) {
  if (!o.views_dir.empty() && o.pipeline == "baseline")
    spdlog::info("--views is not used by the baseline pipeline");
  o.progress = [](const std::string& line) { spdlog::info("{}", line); };
  auto report =
      Guarded("scenepose-train", [&] { return TrainBundle(o); });  // a throw: an error, not abort
  if (!report.ok()) {
    spdlog::error("{}", report.status().ToString());
    return 1;
  }
  for (const auto& line : report->lines) spdlog::info("{}", line);
  spdlog::info("bundle {} written: {} objects in {:.1f} s", o.out_dir, report->objects,
               report->seconds);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"scenepose-train: build a model bundle from object models"};
  TrainFlags f;
  TrainOptions o;
  AddInputFlags(app, &f, &o);
  AddSettingFlags(app, &f);
  AddOutputFlags(app, &f, &o);
  AddCalibrationFlags(app, &f, &o);
  CLI11_PARSE(app, argc, argv);
  tools::SetUpLogging("train", f.log_level);
  ApplyCalibrationFlags(f, &o);
  if (const int rc = ApplySettingFlags(app, f, &o); rc != 0) return rc;
  o.surface.point_normals = f.normals == "sensor" ? PointNormals::kSensor : PointNormals::kScan;
  return Train(o);
}
