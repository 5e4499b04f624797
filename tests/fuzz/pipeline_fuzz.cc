// libFuzzer entry point through the pipelines: what request_fuzz decodes is, when valid, run by
// Pipeline::Run on a tiny bundle (two procedural objects, trained at start-up into a temporary
// folder), so that exceptions and undefined behaviour inside the stages (support plane, voxel
// grid, normals, ObjRecRANSAC, verification, labels) are found too. The first byte picks the
// input's use as in request_fuzz (0: a serialised EstimateRequest, whose pipeline,
// verification, workspace, object ids and seed are fuzzed as well; 1-4: image bytes in a frame).
// Frames are at most kMaxPixels and each run stops after kSecondsPerInput (the server's
// cancellation check), so an input costs bounded time. Exceptions are not caught here: any
// throw out of Pipeline::Run is a finding (the server answers INTERNAL, but it is still a bug).
//
// SCENEPOSE_FUZZ_WRITE_SEEDS=DIR ./pipeline_fuzz writes seeds (a rendered 80 x 60 scene of the
// two objects, in each verification mode) to DIR and exits.
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include "fuzz_inputs.h"
#include "geometry/voxel_grid.h"
#include "pipeline/pipeline.h"
#include "pipelines/registry.h"
#include "render/virtual_scan.h"
#include "synth/bop_writer.h"
#include "synth/procedural_objects.h"
#include "synth/scene_generator.h"
#include "wire/pipeline_codec.h"
#include "workflow/trainer.h"

namespace {

namespace fs = std::filesystem;
namespace pb = ::scenepose::v1;
using namespace scenepose;

constexpr uint64_t kMaxPixels = 96 * 72;
constexpr double kSecondsPerInput = 2.0;

[[noreturn]] void Die(const std::string& why) {
  std::fprintf(stderr, "pipeline_fuzz: %s\n", why.c_str());
  std::abort();
}

std::vector<ProceduralObject> TwoObjects() {
  std::vector<ProceduralObject> set = ProceduralObjectSet();
  if (set.size() < 2) Die("fewer than two procedural objects");
  set.resize(2);
  return set;
}

std::unique_ptr<Pipeline> TrainTinyBundle() {
  const fs::path root =
      fs::temp_directory_path() / ("scenepose_pipeline_fuzz_" + std::to_string(::getpid()));
  fs::remove_all(root);
  std::vector<BopModelEntry> models;
  for (const auto& p : TwoObjects()) models.push_back(BopModelOf(p));
  if (auto s = WriteBopModels((root / "objects").string(), models); !s.ok()) Die(s.ToString());
  TrainOptions o;
  o.objects_dir = (root / "objects").string();
  o.out_dir = (root / "bundle").string();
  o.bundle_id = "fuzz";
  o.calibrate = false;
  if (auto r = TrainBundle(o); !r.ok()) Die(r.status().ToString());
  auto bundle = LoadBundle(o.out_dir);
  if (!bundle.ok()) Die(bundle.status().ToString());
  fs::remove_all(root);  // loaded: the files are no longer needed
  return std::make_unique<Pipeline>(*bundle);
}

const Pipeline& TinyPipeline() {
  static const std::unique_ptr<Pipeline> p = TrainTinyBundle();
  return *p;
}

void Run(const pb::EstimateRequest& req) {
  auto frame = FrameFromProto(req.frame(), kMaxPixels);
  if (!frame.ok()) return;
  auto options = RequestFromProto(req);
  if (!options.ok()) return;
  options->threads = 1;
  options->scratch_budget_bytes = size_t{64} << 20;
  const auto start = std::chrono::steady_clock::now();
  options->cancelled = [start] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >
           kSecondsPerInput;
  };
  auto result = TinyPipeline().Run(*frame, *options);
  if (result.ok()) {
    for (const auto& d : result->detections) {
      if (!d.pose.matrix().allFinite() || !std::isfinite(d.score))
        Die("a detection with a non-finite pose or score");
    }
    if (options->want_labels && result->labels.size() != frame->depth.size())
      Die("labels of the wrong size");
  }
}

void WriteSeeds(const std::string& dir) {
  std::vector<SynthObject> objects;
  for (const auto& p : TwoObjects()) {
    SynthObject s;
    s.id = p.id;
    s.name = p.name;
    s.mesh = p.mesh;
    auto scan = ScanMesh(p.mesh, VirtualScanOptions{});
    if (!scan.ok()) Die(scan.status().ToString());
    auto vox = VoxelDownsample(*scan, {0.002});
    if (!vox.ok()) Die(vox.status().ToString());
    s.surface = vox->cloud;
    objects.push_back(std::move(s));
  }
  SceneGeneratorOptions so;
  so.seed = 7;
  so.frames = 1;
  so.intrinsics = Intrinsics::Default().Scaled(0.125);  // 80 x 60
  auto scene = GenerateScene(objects, so);
  if (!scene.ok()) Die(scene.status().ToString());
  auto rendered = RenderSceneFrame(objects, *scene, 0, so);
  if (!rendered.ok()) Die(rendered.status().ToString());
  int n = 0;
  for (const char* verification : {"none", "local", "global", "pcl-go"}) {
    for (const char* color : {"png", "raw"}) {
      FrameEncoding enc;
      enc.color = color;
      pb::EstimateRequest req;
      if (!FrameToProto(rendered->frame, enc, req.mutable_frame()).ok())
        Die("cannot encode the seed frame");
      req.set_verification(verification);
      req.set_return_label_image(n % 2 == 0);
      req.set_seed(n + 1);
      if (n == 3) req.mutable_support_workspace()->set_enabled(true);
      if (n == 5) req.add_object_ids(objects[0].id);
      std::ofstream(dir + "/seed" + std::to_string(n++), std::ios::binary)
          << '\0' << req.SerializeAsString();
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  if (const char* dir = std::getenv("SCENEPOSE_FUZZ_WRITE_SEEDS")) {
    WriteSeeds(dir);
    std::exit(0);
  }
  (void)TinyPipeline();  // train before the first input, not inside its time limit
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  scenepose::fuzz::Dispatch(data, size, /*max_side=*/97,
                            [](const pb::EstimateRequest& req) { Run(req); });
  return 0;
}
