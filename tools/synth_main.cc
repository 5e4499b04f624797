// scenepose-synth: the project's procedural objects and synthetic cluttered BOP datasets.
//   scenepose-synth objects --out DIR [--set all|ln66|tools]
//   scenepose-synth scenes --objects DIR --out DIR [--scenes N] [--frames M] [--seed S] ...
#include <filesystem>

#include <spdlog/spdlog.h>

#include "io/bop_dataset.h"
#include "synth/bop_writer.h"
#include "synth/procedural_objects.h"
#include "tool_common.h"

namespace fs = std::filesystem;
using namespace scenepose;

namespace {

int RunObjects(const std::string& set, const std::string& out) {
  std::vector<BopModelEntry> models;
  for (const auto& p : ProceduralObjectSet()) {
    const bool in_set = set == "all" || (set == "ln66" && (p.name == "link" || p.name == "node")) ||
                        (set == "tools" && (p.name == "hammer" || p.name == "drill"));
    if (!in_set) continue;
    BopModelEntry e;
    e.id = p.id;
    e.name = p.name;
    e.mesh = p.mesh;
    if (p.symmetric) e.symmetries = CubeSymmetries();
    models.push_back(std::move(e));
  }
  if (auto s = WriteBopModels(out, models); !s.ok()) {
    spdlog::error("{}", s.ToString());
    return 1;
  }
  spdlog::info("wrote {} objects to {}", models.size(), out);
  return 0;
}

int RunScenes(const std::string& objects_dir, const std::string& units, const std::string& out,
              const std::string& split, int scenes, SceneGeneratorOptions o) {
  auto objects = tools::LoadSynthObjects(objects_dir, units);
  if (!objects.ok()) {
    spdlog::error("{}", objects.status().ToString());
    return 1;
  }
  // The dataset carries its models (BOP layout) so tools can evaluate it on its own.
  std::vector<BopModelEntry> models;
  for (const auto& obj : *objects) models.push_back({obj.id, obj.name, obj.mesh, obj.points, {}});
  if (auto s = WriteBopModels((fs::path(out) / "models").string(), models); !s.ok()) {
    spdlog::error("{}", s.ToString());
    return 1;
  }
  const uint64_t base_seed = o.seed;
  int frames = 0, instances = 0;
  for (int sc = 1; sc <= scenes; ++sc) {
    o.seed = base_seed * 7919 + sc;
    auto spec = GenerateScene(*objects, o);
    if (!spec.ok()) {
      spdlog::error("scene {}: {}", sc, spec.status().ToString());
      return 1;
    }
    BopSceneWriter writer(out, (fs::path(out) / split).string(), sc);
    for (int f = 0; f < o.frames; ++f) {
      auto frame = RenderSceneFrame(*objects, *spec, f, o);
      if (!frame.ok()) {
        spdlog::error("scene {} frame {}: {}", sc, f, frame.status().ToString());
        return 1;
      }
      if (auto s = writer.Add(f, *frame); !s.ok()) {
        spdlog::error("{}", s.ToString());
        return 1;
      }
      ++frames;
      instances += static_cast<int>(frame->gt.size());
    }
    if (auto s = writer.Finish(); !s.ok()) {
      spdlog::error("{}", s.ToString());
      return 1;
    }
    spdlog::info("scene {}/{}: {} objects placed, {} frames", sc, scenes, spec->objects.size(), o.frames);
  }
  spdlog::info("wrote {} frames with {} ground-truth instances to {}", frames, instances, out);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"scenepose-synth: procedural objects and synthetic cluttered BOP datasets"};
  std::string log_level = "info";
  tools::AddLogFlag(app, &log_level);
  app.require_subcommand(1);

  auto* objects = app.add_subcommand("objects", "write the procedural object set as a BOP models/ folder (mm)");
  std::string set = "all", objects_out;
  objects->add_option("--set", set, "all | ln66 (link, node) | tools (hammer, drill)")
      ->check(CLI::IsMember({"all", "ln66", "tools"}))
      ->capture_default_str();
  objects->add_option("--out", objects_out, "output folder")->required();

  auto* scenes = app.add_subcommand("scenes", "generate a BOP dataset of objects dropped on a table");
  std::string objects_dir, units, out, split = "test";
  int n_scenes = 2;
  SceneGeneratorOptions o;
  scenes->add_option("--objects", objects_dir, "BOP models/ folder or folder of PLY/PCD models")->required();
  scenes->add_option("--units", units, "override model units: m | mm")->check(CLI::IsMember({"", "m", "mm"}));
  scenes->add_option("--out", out, "dataset root")->required();
  scenes->add_option("--split", split, "split folder name")->capture_default_str();
  scenes->add_option("--scenes", n_scenes, "number of scenes")->check(CLI::PositiveNumber)->capture_default_str();
  scenes->add_option("--frames", o.frames, "camera poses per scene")->check(CLI::PositiveNumber)->capture_default_str();
  scenes->add_option("--min-objects", o.min_objects, "objects per scene, at least")->capture_default_str();
  scenes->add_option("--max-objects", o.max_objects, "objects per scene, at most")->capture_default_str();
  scenes->add_option("--seed", o.seed, "random seed")->capture_default_str();
  scenes->add_option("--depth-noise", o.sensor.depth_noise_at_1m, "depth noise std at 1 m, metres (grows with range^2)")
      ->capture_default_str();
  bool clean = false;
  scenes->add_flag("--clean", clean, "no sensor noise");

  CLI11_PARSE(app, argc, argv);
  tools::SetUpLogging("synth", log_level);
  if (clean) o.sensor.depth_noise_at_1m = 0.0;
  if (*objects) return RunObjects(set, objects_out);
  return RunScenes(objects_dir, units, out, split, n_scenes, o);
}
