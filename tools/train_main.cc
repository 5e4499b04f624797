// scenepose-train: builds a model bundle from object models.
//   scenepose-train --pipeline baseline --objects DIR [--views DIR] --out DIR
#include <spdlog/spdlog.h>

#include "model/trainer.h"
#include "tool_common.h"

using namespace scenepose;

int main(int argc, char** argv) {
  CLI::App app{"scenepose-train: build a model bundle from object models"};
  std::string log_level = "info", pipeline = "baseline", normals = "scan";
  TrainOptions o;
  tools::AddLogFlag(app, &log_level);
  app.add_option("--pipeline", pipeline, "pipeline to train")
      ->check(CLI::IsMember({"baseline"}))
      ->capture_default_str();
  app.add_option("--objects", o.objects_dir,
                 "procedural[:SET] (SET = demo|ln66|jhuscene|textured|all), a folder of PLY/PCD models in "
                 "metres, or a BOP models/ folder (models_info.json: mm)")
      ->required();
  app.add_option("--units", o.units, "override model units: m | mm")->check(CLI::IsMember({"", "m", "mm"}));
  app.add_option("--views", o.views_dir, "training views (learned pipelines; unused by baseline)");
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
  if (!o.views_dir.empty()) spdlog::info("--views is not used by the baseline pipeline");
  auto report = TrainBaseline(o);
  if (!report.ok()) {
    spdlog::error("{}", report.status().ToString());
    return 1;
  }
  for (const auto& line : report->lines) spdlog::info("{}", line);
  spdlog::info("bundle {} written: {} objects in {:.1f} s", o.out_dir, report->objects, report->seconds);
  return 0;
}
