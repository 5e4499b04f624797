// scenepose-train: builds a model bundle from object models.
//   scenepose-train --pipeline baseline --objects DIR [--views DIR] --out DIR
#include <spdlog/spdlog.h>

#include "model/trainer.h"
#include "tool_common.h"

using namespace scenepose;

int main(int argc, char** argv) {
  CLI::App app{"scenepose-train: build a model bundle from object models"};
  std::string log_level = "info", normals = "scan";
  TrainOptions o;
  tools::AddLogFlag(app, &log_level);
  app.add_option("--pipeline", o.pipeline, "pipeline to train")
      ->check(CLI::IsMember({"baseline", "midlevel"}))
      ->capture_default_str();
  app.add_option("--objects", o.objects_dir,
                 "procedural[:SET] (SET = demo|ln66|jhuscene|textured|all), a folder of PLY/PCD models in "
                 "metres, or a BOP models/ folder (models_info.json: mm)")
      ->required();
  app.add_option("--units", o.units, "override model units: m | mm")->check(CLI::IsMember({"", "m", "mm"}));
  app.add_option("--views", o.views_dir,
                 "training views from scenepose-synth views (BOP root with train/ [+ background/]); midlevel");
  app.add_option("--background", o.background, "background class from VIEWS/background: auto | on | off")
      ->check(CLI::IsMember({"auto", "on", "off"}))
      ->capture_default_str();
  app.add_option("--threads", o.threads, "threads for descriptors and training")->check(CLI::PositiveNumber)->capture_default_str();
  MidlevelOptions& mo = o.midlevel.segmentation;
  app.add_option("--default-registration", o.midlevel.default_registration,
                 "midlevel: strategy when a request names none (ISRR'15 Sec. 3.2)")
      ->check(CLI::IsMember({"B", "GB", "GO"}))
      ->capture_default_str();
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
  CLI11_PARSE(app, argc, argv);
  tools::SetUpLogging("train", log_level);
  o.surface.point_normals = normals == "sensor" ? PointNormals::kSensor : PointNormals::kScan;
  if (!o.views_dir.empty() && o.pipeline == "baseline") spdlog::info("--views is not used by the baseline pipeline");
  o.progress = [](const std::string& line) { spdlog::info("{}", line); };
  auto report = TrainBundle(o);
  if (!report.ok()) {
    spdlog::error("{}", report.status().ToString());
    return 1;
  }
  for (const auto& line : report->lines) spdlog::info("{}", line);
  spdlog::info("bundle {} written: {} objects in {:.1f} s", o.out_dir, report->objects, report->seconds);
  return 0;
}
