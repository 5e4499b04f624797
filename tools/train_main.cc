// scenepose-train: builds a model bundle from object models.
//   scenepose-train --pipeline baseline --objects DIR [--views DIR] --out DIR
#include <spdlog/spdlog.h>

#include <iterator>
#include <map>
#include <nlohmann/json.hpp>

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
  struct Alias {
    const char* flag;
    const char* pipeline;  // nullptr: the trained pipeline's
    const char* path;
    const char* help;
  };
  static const Alias kAliases[] = {
      {"--default-registration", nullptr, "default_registration",
       "when a request names none: midlevel B | GB | GO (ISRR'15 Sec. 3.2; default GO), textured "
       "SORSAC | RANSAC "
       "(default SORSAC)"},
      {"--voxel", "midlevel", "segmentation.voxel_m",
       "midlevel: downsampling leaf, m (ISRR'15: 0.005)"},
      {"--normal-radius", "midlevel", "segmentation.normal_radius_m",
       "midlevel: normal radius, m (ISRR'15: 0.03)"},
      {"--cshot-radius", "midlevel", "segmentation.cshot_radius_m",
       "midlevel: CSHOT radius, m (ISRR'15: 0.03)"},
      {"--codewords", "midlevel", "segmentation.codewords",
       "midlevel: codewords per CSHOT part (ISRR'15: 200)"},
      {"--codebook-samples", "midlevel", "segmentation.codebook_samples",
       "midlevel: descriptors sampled per codebook"},
      {"--lab-levels", "midlevel", "segmentation.lab_levels",
       "midlevel: LAB pooling levels (ISRR'15: 4 = 100 regions)"},
      {"--integral-scale", "midlevel", "segmentation.integral_scale",
       "midlevel: integral images at 1/N of the frame (ISRR'15: 5)"},
      {"--window", "midlevel", "segmentation.window_m",
       "midlevel: w_B = h_B of Eq. 6, m (ISRR'15: 0.03)"},
      {"--patches-per-view", "midlevel", "segmentation.patches_per_view",
       "midlevel: random patches per view (ISRR'15: 30)"},
      {"--svm-c", nullptr, "segmentation.svm.c", "midlevel, hierarchical: linear SVM cost C"},
      {"--svm-solver", nullptr, "segmentation.svm.solver",
       "midlevel, hierarchical: liblinear (default: the same linear SVM by dual coordinate "
       "descent, seconds "
       "instead of minutes) | libsvm (C-SVC with a linear kernel)"},
      {"--seed", "midlevel", "segmentation.seed", "midlevel: seed of sampling and k-means"},
      {"--v-tau", "textured", "options.plane.keep_above_m",
       "textured: mask keeps points this far above the plane, m (ICARCV'14 Eq. 1: 0.005)"},
      {"--sift-contrast", "textured", "options.sift.contrast_threshold",
       "textured: SIFT contrast threshold (Lowe: 0.04)"},
      {"--ratio", "textured", "options.match.ratio", "textured: ratio test, 1 = off (Lowe: 0.8)"},
      {"--kd-trees", "textured", "options.match.kd_trees", "textured: FLANN kd-trees per index"},
      {"--checks", "textured", "options.match.checks", "textured: FLANN leaves checked per query"},
      {"--bandwidth", "textured", "options.mean_shift.bandwidth_m",
       "textured: mean-shift bandwidth, m"},
      {"--min-cluster", "textured", "options.mean_shift.min_cluster_size",
       "textured: smallest cluster kept"},
      {"--epsilon", "textured", "options.sorsac.epsilon_m",
       "textured: SORSAC consistency epsilon, m"},
      {"--tau", "textured", "options.sorsac.tau",
       "textured: SORSAC acceptance fraction (ICARCV'14: 0.8)"},
      {"--d-tau", "textured", "options.sorsac.d_tau_m",
       "textured: SORSAC gives up when the sample spans less, m"},
      {"--min-inliers", "textured", "options.sorsac.min_inliers",
       "textured: inliers an accepted pose needs"},
      {"--ransac-iterations", "textured", "options.sorsac.ransac_iterations",
       "textured: RANSAC baseline budget, 0 = SORSAC's"},
      {"--overlap-fraction", "textured", "options.combine.overlap_fraction",
       "textured: overlap that suppresses the weaker hypothesis"},
      {"--pair-width-fraction", "baseline", "model_library.pair_width_fraction",
       "ObjRecRANSAC pair width / object diameter (ISRR'15: 0.6)"},
      {"--max-pair-width", "baseline", "model_library.max_pair_width_m",
       "ObjRecRANSAC: longest pair width, m (0: none, ISRR'15; ICRA'16 uses 0.07 for hand tools)"},
  };
  std::vector<std::string> alias_values(std::size(kAliases));
  for (size_t i = 0; i < std::size(kAliases); ++i)
    app.add_option(kAliases[i].flag, alias_values[i], kAliases[i].help);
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
  for (size_t i = 0; i < std::size(kAliases); ++i) {
    if (app.count(kAliases[i].flag) == 0) continue;
    put(kAliases[i].pipeline ? kAliases[i].pipeline : o.pipeline, kAliases[i].path,
        alias_values[i]);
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
  if (o.pipeline != "baseline") o.also = {"baseline"};  // every bundle can also run the baseline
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
