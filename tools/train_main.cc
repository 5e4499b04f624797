// scenepose-train: builds a model bundle from object models.
//   scenepose-train --pipeline baseline --objects DIR [--views DIR] --out DIR
#include <spdlog/spdlog.h>

#include <algorithm>
#include <iterator>
#include <map>
#include <nlohmann/json.hpp>

#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "core/guard.h"
#include "pipeline/registry.h"
#include "tool_common.h"
#include "workflow/trainer.h"

using namespace scenepose;

int main(int argc, char** argv) {
  CLI::App app{"scenepose-train: build a model bundle from object models"};
  std::string log_level = "info", normals = "scan";
  TrainOptions o;
  tools::AddLogFlag(app, &log_level);
  app.add_option("--pipeline", o.pipeline, "pipeline to train: " + RegisteredPipelineNames())
      ->capture_default_str();
  app.add_option(
         "--objects", o.objects_dir,
         "procedural[:SET] (SET = demo|ln66|jhuscene|textured|all), a folder of PLY/PCD models in "
         "metres, or a BOP models/ folder (models_info.json: mm)")
      ->required();
  app.add_option("--units", o.units, "override model units: m | mm")
      ->check(CLI::IsMember({"", "m", "mm"}));
  app.add_option(
      "--views", o.views_dir,
      "training views from scenepose-synth views, or recorded views with poses (BOP root with "
      "train/ [+ background/]); midlevel, textured");
  app.add_option(
      "--background", o.background_dir,
      "object-free frames of the robot's environments, one environment per scene (a BOP root with "
      "background/, as scenepose-synth scenes --preset jhuscene writes, or a split folder): "
      "hierarchical");
  app.add_option("--background-class", o.background,
                 "midlevel: background class from VIEWS/background: auto | on | off")
      ->check(CLI::IsMember({"auto", "on", "off"}))
      ->capture_default_str();
  app.add_option("--threads", o.threads, "threads for descriptors and training")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  // Settings of one pipeline go in as JSON over its defaults: `--set NAME.KEY.KEY=VALUE`
  // (repeatable) for any of them, and the flags below as short names of the papers' ones.
  std::vector<std::string> sets;
  app.add_option(
      "--set", sets,
      "a pipeline setting over its default, PIPELINE.KEY[.KEY...]=JSON-VALUE (repeatable), e.g. "
      "midlevel.segmentation.voxel_m=0.005; the keys are those of the manifest's pipelines object");
  // Each pipeline's short flags for its settings (PipelineKind::train_flags()), once per flag.
  std::vector<std::string> flags;
  std::map<std::string, std::vector<std::pair<const PipelineKind*, std::string>>> declared;
  std::map<std::string, std::string> flag_values;
  for (const PipelineKind* k : RegisteredPipelines()) {
    for (const PipelineKind::TrainFlag& f : k->train_flags()) {
      if (!declared.count(f.flag)) {
        flags.push_back(f.flag);
        app.add_option(f.flag, flag_values[f.flag], f.help);
      }
      declared[f.flag].emplace_back(k, f.path);
    }
  }
  bool ransac_full_budget = false;
  app.add_flag("--ransac-full-budget", ransac_full_budget,
               "textured: the RANSAC baseline always spends its whole budget (no stop at tau)");
  app.add_option("--out", o.out_dir, "bundle folder to write")->required();
  app.add_option("--bundle-id", o.bundle_id, "bundle id (default: the folder name)");
  app.add_option("--version", o.version, "bundle version (default: UTC timestamp)");
  app.add_option("--point-normals", normals,
                 "orientation of point-model normals: scan (virtual views, closed models) | "
                 "sensor (towards the PCD VIEWPOINT, partial scans cut from a frame)")
      ->check(CLI::IsMember({"scan", "sensor"}))
      ->capture_default_str();
  app.add_flag("--allow-partial-views", o.allow_partial_views,
               "textured: accept turntable views rendered without --all-orientations");
  bool no_calibration = false;
  std::string presets = "clutter,table";
  app.add_flag("--no-calibration", no_calibration,
               "skip the score calibration (scores then stay the recognisers' raw scores)");
  app.add_option("--validation-presets", presets,
                 "scene presets of the rendered validation frames the calibration is fitted on "
                 "(comma-separated)")
      ->capture_default_str();
  app.add_option("--validation-scenes", o.calibration.scenes, "validation scenes per preset")
      ->capture_default_str();
  app.add_option("--validation-frames", o.calibration.frames, "camera poses per validation scene")
      ->capture_default_str();
  app.add_option("--validation-seed", o.calibration.seed, "seed of the validation scenes")
      ->capture_default_str();
  bool presets_sensor = false;
  app.add_flag(
      "--validation-presets-sensor", presets_sensor,
      "render the validation frames with each preset's own sensor instead of the Kinect v1 model");
  app.add_option("--calibration-samples", o.calibration.samples_csv,
                 "write every validation candidate's verification features and label here (CSV)");
  app.add_option("--calibration-l2", o.calibration.fit.l2,
                 "ridge penalty of the candidate calibration")
      ->capture_default_str();
  std::string features;
  app.add_option("--calibration-features", features,
                 "the verification features the candidate calibration uses (comma-separated; "
                 "default: the robust "
                 "set, see the README)");
  std::string verification = VerificationModeName(o.verification.default_mode);
  app.add_option("--verification", verification,
                 "default verification of the bundle: none | local | global | pcl-go | pcl-papazov")
      ->check(CLI::IsMember({"none", "local", "global", "pcl-go", "pcl-papazov"}))
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  tools::SetUpLogging("train", log_level);
  o.calibrate = !no_calibration;
  o.verification.default_mode = *ParseVerificationMode(verification);  // checked by IsMember
  o.calibration.presets.clear();
  for (const auto& p : absl::StrSplit(presets, ',')) o.calibration.presets.emplace_back(p);
  o.calibration.kinect_sensor = !presets_sensor;
  if (!features.empty()) {
    o.calibration.fit.features.clear();
    for (const auto& f : absl::StrSplit(features, ',')) o.calibration.fit.features.emplace_back(f);
  }
  // Every setting given becomes a JSON patch of its pipeline's settings.
  std::map<std::string, nlohmann::json> patches;
  auto put = [&](const std::string& pipeline, const std::string& path, const std::string& text) {
    nlohmann::json value = nlohmann::json::parse(text, nullptr, false);
    if (value.is_discarded()) value = text;  // a bare word: a string setting
    nlohmann::json* at = &patches[pipeline];
    for (const auto& key : absl::StrSplit(path, '.')) at = &(*at)[std::string(key)];
    *at = value;
  };
  // A flag goes to the trained pipeline when it declares it, else to the first pipeline
  // trained beside it that does.
  if (o.pipeline != "baseline") o.also = {"baseline"};  // every bundle can also run the baseline
  for (const std::string& flag : flags) {
    if (app.count(flag) == 0) continue;
    const auto& to = declared.at(flag);
    auto trained = [&](const std::string& name) {
      return name == o.pipeline || std::find(o.also.begin(), o.also.end(), name) != o.also.end();
    };
    auto it = std::find_if(to.begin(), to.end(),
                           [&](const auto& d) { return d.first->name() == o.pipeline; });
    if (it == to.end())
      it = std::find_if(to.begin(), to.end(),
                        [&](const auto& d) { return trained(d.first->name()); });
    if (it == to.end()) {
      std::vector<std::string> names;
      for (const auto& d : to) names.push_back(d.first->name());
      spdlog::error("{} is a setting of {}, not of pipeline {}", flag, absl::StrJoin(names, ", "),
                    o.pipeline);
      return 2;
    }
    put(it->first->name(), it->second, flag_values.at(flag));
  }
  if (ransac_full_budget) put("textured", "options.sorsac.ransac_stop_at_tau", "false");
  for (const std::string& s : sets) {
    const size_t eq = s.find('='), dot = s.find('.');
    if (eq == std::string::npos || dot == std::string::npos || dot > eq) {
      spdlog::error("--set {}: expected PIPELINE.KEY[.KEY...]=VALUE", s);
      return 2;
    }
    put(s.substr(0, dot), s.substr(dot + 1, eq - dot - 1), s.substr(eq + 1));
  }
  for (const auto& [pipeline, patch] : patches) o.settings[pipeline] = patch.dump();
  o.surface.point_normals = normals == "sensor" ? PointNormals::kSensor : PointNormals::kScan;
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
