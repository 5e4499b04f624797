// scenepose-train: builds a model bundle from object models.
//   scenepose-train --pipeline baseline --objects DIR [--views DIR] --out DIR
#include <spdlog/spdlog.h>

#include "absl/strings/str_split.h"

#include "core/guard.h"
#include "model/trainer.h"
#include "tool_common.h"

using namespace scenepose;

int main(int argc, char** argv) {
  CLI::App app{"scenepose-train: build a model bundle from object models"};
  std::string log_level = "info", normals = "scan";
  TrainOptions o;
  tools::AddLogFlag(app, &log_level);
  app.add_option("--pipeline", o.pipeline, "pipeline to train")
      ->check(CLI::IsMember({"baseline", "midlevel", "textured"}))
      ->capture_default_str();
  app.add_option("--objects", o.objects_dir,
                 "procedural[:SET] (SET = demo|ln66|jhuscene|textured|all), a folder of PLY/PCD models in "
                 "metres, or a BOP models/ folder (models_info.json: mm)")
      ->required();
  app.add_option("--units", o.units, "override model units: m | mm")->check(CLI::IsMember({"", "m", "mm"}));
  app.add_option("--views", o.views_dir,
                 "training views from scenepose-synth views, or recorded views with poses (BOP root with "
                 "train/ [+ background/]); midlevel, textured");
  app.add_option("--background", o.background, "background class from VIEWS/background: auto | on | off")
      ->check(CLI::IsMember({"auto", "on", "off"}))
      ->capture_default_str();
  app.add_option("--threads", o.threads, "threads for descriptors and training")->check(CLI::PositiveNumber)->capture_default_str();
  MidlevelOptions& mo = o.midlevel.segmentation;
  std::string default_registration;
  app.add_option("--default-registration", default_registration,
                 "when a request names none: midlevel B | GB | GO (ISRR'15 Sec. 3.2; default GO), "
                 "textured SORSAC | RANSAC (default SORSAC)")
      ->check(CLI::IsMember({"B", "GB", "GO", "SORSAC", "RANSAC"}));
  app.add_option("--voxel", mo.voxel_m, "midlevel: downsampling leaf, m (ISRR'15: 0.005)")->capture_default_str();
  app.add_option("--normal-radius", mo.normal_radius_m, "midlevel: normal radius, m (ISRR'15: 0.03)")->capture_default_str();
  app.add_option("--cshot-radius", mo.cshot_radius_m, "midlevel: CSHOT radius, m (ISRR'15: 0.03)")->capture_default_str();
  app.add_option("--codewords", mo.codewords, "midlevel: codewords per CSHOT part (ISRR'15: 200)")->capture_default_str();
  app.add_option("--codebook-samples", mo.codebook_samples, "midlevel: descriptors sampled per codebook")->capture_default_str();
  app.add_option("--lab-levels", mo.lab_levels, "midlevel: LAB pooling levels (ISRR'15: 4 = 100 regions)")->capture_default_str();
  app.add_option("--integral-scale", mo.integral_scale, "midlevel: integral images at 1/N of the frame (ISRR'15: 5)")
      ->capture_default_str();
  app.add_option("--window", mo.window_m, "midlevel: w_B = h_B of Eq. 6, m (ISRR'15: 0.03)")->capture_default_str();
  app.add_option("--patches-per-view", mo.patches_per_view, "midlevel: random patches per view (ISRR'15: 30)")
      ->capture_default_str();
  app.add_option("--svm-c", mo.svm.c, "midlevel: linear SVM cost C")->capture_default_str();
  app.add_option("--seed", mo.seed, "midlevel: seed of sampling and k-means")->capture_default_str();
  TexturedOptions& to = o.textured.options;
  app.add_option("--v-tau", to.plane.keep_above_m, "textured: mask keeps points this far above the plane, m (ICARCV'14 Eq. 1: 0.005)")
      ->capture_default_str();
  app.add_option("--sift-contrast", to.sift.contrast_threshold, "textured: SIFT contrast threshold (Lowe: 0.04)")->capture_default_str();
  app.add_option("--ratio", to.match.ratio, "textured: ratio test, 1 = off (Lowe: 0.8)")->capture_default_str();
  app.add_option("--kd-trees", to.match.kd_trees, "textured: FLANN kd-trees per object")->capture_default_str();
  app.add_option("--checks", to.match.checks, "textured: FLANN leaves checked per query")->capture_default_str();
  app.add_option("--bandwidth", to.mean_shift.bandwidth_m, "textured: mean-shift bandwidth, m")->capture_default_str();
  app.add_option("--min-cluster", to.mean_shift.min_cluster_size, "textured: smallest cluster kept")->capture_default_str();
  app.add_option("--epsilon", to.sorsac.epsilon_m, "textured: SORSAC consistency epsilon, m")->capture_default_str();
  app.add_option("--tau", to.sorsac.tau, "textured: SORSAC acceptance fraction (ICARCV'14: 0.8)")->capture_default_str();
  app.add_option("--d-tau", to.sorsac.d_tau_m, "textured: SORSAC gives up when the sample spans less, m")->capture_default_str();
  app.add_option("--min-inliers", to.sorsac.min_inliers, "textured: inliers an accepted pose needs")->capture_default_str();
  app.add_option("--ransac-iterations", to.sorsac.ransac_iterations, "textured: RANSAC baseline budget, 0 = SORSAC's")
      ->capture_default_str();
  bool ransac_full_budget = false;
  app.add_flag("--ransac-full-budget", ransac_full_budget,
               "textured: the RANSAC baseline always spends its whole budget (no stop at tau)");
  app.add_option("--overlap-fraction", to.combine.overlap_fraction, "textured: overlap that suppresses the weaker hypothesis")
      ->capture_default_str();
  app.add_option("--out", o.out_dir, "bundle folder to write")->required();
  app.add_option("--bundle-id", o.bundle_id, "bundle id (default: the folder name)");
  app.add_option("--version", o.version, "bundle version (default: UTC timestamp)");
  app.add_option("--point-normals", normals,
                 "orientation of point-model normals: scan (virtual views, closed models) | "
                 "sensor (towards the PCD VIEWPOINT, partial scans cut from a frame)")
      ->check(CLI::IsMember({"scan", "sensor"}))
      ->capture_default_str();
  app.add_option("--pair-width-fraction", o.settings.library.pair_width_fraction,
                 "ObjRecRANSAC pair width / object diameter (ISRR'15: 0.6)")
      ->capture_default_str();
  app.add_option("--max-pair-width", o.settings.library.max_pair_width_m,
                 "ObjRecRANSAC: longest pair width, m (0: none, ISRR'15; ICRA'16 uses 0.07 for hand tools)")
      ->capture_default_str();
  app.add_flag("--allow-partial-views", o.allow_partial_views,
               "textured: accept turntable views rendered without --all-orientations");
  bool no_calibration = false;
  std::string presets = "clutter,table";
  app.add_flag("--no-calibration", no_calibration,
               "skip the score calibration (scores then stay the recognisers' raw scores)");
  app.add_option("--validation-presets", presets,
                 "scene presets of the rendered validation frames the calibration is fitted on (comma-separated)")
      ->capture_default_str();
  app.add_option("--validation-scenes", o.calibration.scenes, "validation scenes per preset")->capture_default_str();
  app.add_option("--validation-frames", o.calibration.frames, "camera poses per validation scene")->capture_default_str();
  app.add_option("--validation-seed", o.calibration.seed, "seed of the validation scenes")->capture_default_str();
  app.add_option("--verification", o.verification.default_mode,
                 "default verification of the bundle: none | local | global | pcl-go | pcl-papazov")
      ->check(CLI::IsMember({"none", "local", "global", "pcl-go", "pcl-papazov"}))
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  tools::SetUpLogging("train", log_level);
  o.calibrate = !no_calibration;
  o.calibration.presets.clear();
  for (const auto& p : absl::StrSplit(presets, ',')) o.calibration.presets.emplace_back(p);
  if (!default_registration.empty()) {
    const bool textured_name = default_registration == "SORSAC" || default_registration == "RANSAC";
    if (o.pipeline == "baseline" || (o.pipeline == "textured") != textured_name) {
      spdlog::error("--default-registration {} does not apply to pipeline {}", default_registration, o.pipeline);
      return 2;
    }
    (o.pipeline == "textured" ? o.textured.default_registration : o.midlevel.default_registration) = default_registration;
  }
  to.sorsac.ransac_stop_at_tau = !ransac_full_budget;
  o.surface.point_normals = normals == "sensor" ? PointNormals::kSensor : PointNormals::kScan;
  if (!o.views_dir.empty() && o.pipeline == "baseline") spdlog::info("--views is not used by the baseline pipeline");
  o.progress = [](const std::string& line) { spdlog::info("{}", line); };
  auto report = Guarded("scenepose-train", [&] { return TrainBundle(o); });  // a throw: an error, not abort
  if (!report.ok()) {
    spdlog::error("{}", report.status().ToString());
    return 1;
  }
  for (const auto& line : report->lines) spdlog::info("{}", line);
  spdlog::info("bundle {} written: {} objects in {:.1f} s", o.out_dir, report->objects, report->seconds);
  return 0;
}
