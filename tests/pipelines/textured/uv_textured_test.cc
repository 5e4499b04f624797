// Two boxes of one shape whose UV textures differ, given as OBJ + MTL + PNG files: the textured
// pipeline, trained from views of the UV-textured meshes, tells them apart in rendered scenes
// (ideal and through the Kinect v1 model), and verification's colour term prefers the right
// one. Vertex colours could not: every vertex of a box is a corner.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "geometry/voxel_grid.h"
#include "io/image_io.h"
#include "io/model_io.h"
#include "pipeline/pipeline.h"
#include "pipelines/registry.h"
#include "render/virtual_scan.h"
#include "synth/scene_generator.h"
#include "synth/textures.h"
#include "synth/training_views.h"
#include "test_support.h"
#include "verification/hypothesis_evidence.h"
#include "workflow/calibration_trainer.h"
#include "workflow/trainer.h"

namespace scenepose {
namespace {
namespace fs = std::filesystem;

// A box of `size` metres centred at the origin as an OBJ whose six faces map to the cells of
// a 3 x 2 atlas (name.png), each cell a label texture of its own from `seed`.
void WriteBoxObj(const fs::path& dir, const std::string& name, const Vec3f& size, uint64_t seed) {
  const int cell = 128;
  ColorImage atlas(3 * cell, 2 * cell);
  for (int f = 0; f < 6; ++f) {
    const ColorImage label = MakeLabelTexture(cell, cell, seed * 10 + f);
    for (int v = 0; v < cell; ++v)
      for (int u = 0; u < cell; ++u)
        atlas.at((f % 3) * cell + u, (f / 3) * cell + v) = label.at(u, v);
  }
  ASSERT_TRUE(WriteColorPng((dir / (name + ".png")).string(), atlas).ok());
  std::ofstream(dir / (name + ".mtl")) << "newmtl label\nmap_Kd " << name << ".png\n";
  std::ofstream obj(dir / (name + ".obj"));
  obj << "mtllib " << name << ".mtl\nusemtl label\n";
  const Vec3f h = size / 2;
  // Each face: its outward axis and two in-plane axes (u, v) with u x v = the normal.
  const int axes[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 2, 0}, {1, 0, 2}, {2, 0, 1}, {2, 1, 0}};
  int vi = 1;
  for (int f = 0; f < 6; ++f) {
    const int n = axes[f][0], a = axes[f][1], b = axes[f][2];
    const float sign = f % 2 == 0 ? 1.f : -1.f;
    for (int k = 0; k < 4; ++k) {
      const float su = (k == 1 || k == 2) ? 1.f : -1.f, sv = k >= 2 ? 1.f : -1.f;
      Vec3f p = Vec3f::Zero();
      p[n] = sign * h[n];
      p[a] = su * h[a];
      p[b] = sv * h[b] * sign;  // keeps the corners counter-clockwise seen from outside
      obj << "v " << p.x() << " " << p.y() << " " << p.z() << "\n";
      // The face's atlas cell, inset a little so bilinear sampling stays inside it.
      const float u0 = (f % 3 + 0.02f) / 3, u1 = (f % 3 + 0.98f) / 3;
      const float v0 = 1 - (f / 3 + 0.98f) / 2, v1 = 1 - (f / 3 + 0.02f) / 2;
      obj << "vt " << (su > 0 ? u1 : u0) << " " << (sv > 0 ? v1 : v0) << "\n";
    }
    obj << "f " << vi << "/" << vi << " " << vi + 1 << "/" << vi + 1 << " " << vi + 2 << "/"
        << vi + 2 << "\nf " << vi << "/" << vi << " " << vi + 2 << "/" << vi + 2 << " " << vi + 3
        << "/" << vi + 3 << "\n";
    vi += 4;
  }
}

class UvTexturedTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(testing::FreshTempDir("uvboxes"));
    const fs::path models = *root_ / "objects";
    fs::create_directories(models);
    const Vec3f size(0.12f, 0.08f, 0.05f);
    WriteBoxObj(models, "box_a", size, 7);
    WriteBoxObj(models, "box_b", size, 8);
    objects_ = new std::vector<SynthObject>();
    int id = 1;  // the trainer's ids: 1, 2, ... in file-name order
    for (const char* name : {"box_a", "box_b"}) {
      auto g = LoadModel((models / (std::string(name) + ".obj")).string(), 1.0);
      ASSERT_TRUE(g.ok()) << g.status();
      ASSERT_TRUE(g->mesh.has_texture());
      SynthObject s;
      s.id = id++;
      s.name = name;
      s.mesh = g->mesh;
      auto scan = ScanMesh(s.mesh, VirtualScanOptions{});
      ASSERT_TRUE(scan.ok()) << scan.status();
      auto vox = VoxelDownsample(*scan, {0.006});
      ASSERT_TRUE(vox.ok());
      s.surface = vox->cloud;
      objects_->push_back(std::move(s));
    }
    const std::string views = (*root_ / "views").string();
    ASSERT_NO_FATAL_FAILURE(
        testing::WriteTrainingViews(*objects_, testing::TexturedViews(), views));
    TrainOptions o;
    o.pipeline = "textured";
    o.objects_dir = models.string();  // a folder of OBJ files
    o.views_dir = views;
    o.out_dir = (*root_ / "bundle").string();
    o.calibrate = false;
    auto b = testing::TrainAndLoad(o);
    ASSERT_NE(b, nullptr);
    bundle_ = new std::shared_ptr<const ModelBundle>(b);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete bundle_;
    delete objects_;
    delete root_;
  }
  void SetUp() override { ASSERT_NE(*bundle_, nullptr); }

  // Both boxes on a table, `kinect`: through the Kinect v1 model.
  static RenderedFrame Scene(uint64_t seed, bool kinect) {
    SceneGeneratorOptions so = SceneGeneratorOptions::ForPreset(ScenePreset::kTextured);
    so.seed = seed;
    so.frames = 1;
    so.min_objects = so.max_objects = 2;
    so.allow_repeats = false;
    so.min_distractors = so.max_distractors = 0;
    if (kinect) so.sensor = SensorOptions::KinectV1();
    auto s = GenerateScene(*objects_, so);
    EXPECT_TRUE(s.ok()) << s.status();
    auto f = RenderSceneFrame(*objects_, *s, 0, so);
    EXPECT_TRUE(f.ok()) << f.status();
    return *f;
  }
  // Whether `d` lies within 2 cm of a ground-truth instance of object `id`.
  static bool Near(const RenderedFrame& f, const Detection& d, int id) {
    for (const GtInstance& g : f.gt)
      if (g.object_id == id && (g.pose.translation() - d.pose.translation()).norm() < 0.02)
        return true;
    return false;
  }

  static fs::path* root_;
  static std::vector<SynthObject>* objects_;
  static std::shared_ptr<const ModelBundle>* bundle_;
};
fs::path* UvTexturedTest::root_ = nullptr;
std::vector<SynthObject>* UvTexturedTest::objects_ = nullptr;
std::shared_ptr<const ModelBundle>* UvTexturedTest::bundle_ = nullptr;

TEST_F(UvTexturedTest, TheBundleKeepsTheTexturesAndTheirNames) {
  const ModelBundle& b = **bundle_;
  ASSERT_EQ(b.objects().size(), 2u);
  EXPECT_EQ(b.objects()[0].name, "box_a");
  EXPECT_EQ(b.objects()[1].name, "box_b");
  for (const BundleObject& o : b.objects()) {
    EXPECT_TRUE(o.mesh.has_texture()) << o.name;
    EXPECT_TRUE(
        fs::exists(fs::path(b.dir()) / "models" / ("obj_00000" + std::to_string(o.id) + ".png")));
  }
}

TEST_F(UvTexturedTest, TexturedPipelineTellsTheTwoBoxesApart) {
  const Pipeline pipeline(*bundle_);
  for (bool kinect : {false, true}) {
    int right = 0, wrong = 0, instances = 0;
    for (uint64_t seed : {11, 12, 13}) {
      const RenderedFrame f = Scene(seed, kinect);
      for (const GtInstance& g : f.gt) instances += g.visib_fract >= 0.5;
      PipelineRequest req;
      req.verification = VerificationMode::kNone;  // the recogniser's own answer
      auto r = pipeline.Run(f.frame, req);
      ASSERT_TRUE(r.ok()) << r.status();
      for (const Detection& d : r->detections) {
        right += Near(f, d, d.object_id);
        wrong += Near(f, d, 3 - d.object_id);  // the other box's place
      }
    }
    std::printf("%s: %d of %d half-visible boxes found as themselves, %d as the other\n",
                kinect ? "kinect" : "ideal", right, instances, wrong);
    EXPECT_GE(right, instances * 2 / 3) << (kinect ? "kinect" : "ideal");
    EXPECT_EQ(wrong, 0) << (kinect ? "kinect" : "ideal");
  }
}

TEST_F(UvTexturedTest, VerificationsColourTermPrefersTheRightTexture) {
  const ModelBundle& b = **bundle_;
  const auto& vobjects = b.verification_objects();
  ASSERT_EQ(vobjects.size(), 2u);
  for (const auto& [id, v] : vobjects) EXPECT_TRUE(v->has_color()) << id;
  int compared = 0;
  for (uint64_t seed : {11, 12, 13}) {
    const RenderedFrame f = Scene(seed, /*kinect=*/true);
    auto scene = MakeObservedScene(f.frame);
    ASSERT_TRUE(scene.ok()) << scene.status();
    for (const GtInstance& g : f.gt) {
      if (g.visib_fract < 0.5) continue;
      auto own = EvaluateHypothesis(*scene, *vobjects.at(g.object_id), g.pose, {});
      auto other = EvaluateHypothesis(*scene, *vobjects.at(3 - g.object_id), g.pose, {});
      ASSERT_TRUE(own.ok() && other.ok());
      const auto& fo = own->features;
      const auto& ft = other->features;
      std::printf(
          "seed %lu box %d: colour agreement %.3f (the other's texture %.3f), texture "
          "correlation %.3f (%.3f)\n",
          static_cast<unsigned long>(seed), g.object_id, fo.color_agreement, ft.color_agreement,
          fo.texture_correlation, ft.texture_correlation);
      // Same shape, same pose: the geometry agrees alike; only the colours tell.
      EXPECT_NEAR(fo.visible_fraction, ft.visible_fraction, 0.05);
      // Measured on seeds 11-13: 0.62-0.76 against 0.05-0.14. The grey-value correlation is
      // the weaker cue (0.03-0.8 apart, its own as low as -0.04: unshaded model grey against
      // shaded, sensor-blurred image grey), so only its direction is asserted.
      EXPECT_GT(fo.color_agreement, ft.color_agreement + 0.3) << "seed " << seed;
      EXPECT_GT(fo.texture_correlation, ft.texture_correlation) << "seed " << seed;
      ++compared;
    }
  }
  EXPECT_GE(compared, 3);
}

TEST_F(UvTexturedTest, DecoysGiveTheTexturedCalibrationWrongAnswersToLearnFrom) {
  // A bundle of the textured pipeline alone (no baseline to calibrate beside it), calibrated
  // on a few table scenes: without decoys, then with decoys (each box's picture printed on a
  // box of the other's shape and on cards).
  TrainOptions t;
  t.pipeline = "textured";
  t.also.clear();
  t.objects_dir = (*root_ / "objects").string();
  t.views_dir = (*root_ / "views").string();
  t.out_dir = (*root_ / "textured_only").string();
  t.calibrate = false;
  auto b = testing::TrainAndLoad(t);
  ASSERT_NE(b, nullptr);
  ASSERT_EQ(b->pipelines(), std::vector<std::string>{"textured"});
  CalibrationTrainOptions c;
  c.presets = {"table"};
  c.scenes = 2;
  c.frames = 2;
  c.holdout_scenes = 1;
  c.min_negatives = 0;
  c.threads = 2;
  auto wrong = [](const PipelineCalibration& pc) {
    int n = 0;
    for (const auto& [id, k] : pc.negatives) n += k;
    return n;
  };
  c.decoy_scenes = 0;
  auto plain = TrainCalibration(b, c);
  ASSERT_TRUE(plain.ok()) << plain.status();
  ASSERT_EQ(plain->size(), 1u);
  c.decoy_scenes = 3;
  auto decoyed = TrainCalibration(b, c);
  ASSERT_TRUE(decoyed.ok()) << decoyed.status();
  ASSERT_EQ(decoyed->size(), 1u);
  const PipelineCalibration& p0 = plain->front();
  const PipelineCalibration& p1 = decoyed->front();
  std::printf(
      "without decoys: %d candidates, %d wrong; with: %d candidates, %d wrong (box_a %d, "
      "box_b %d); held out: %d kept, %d correct, ECE %.3f\n",
      p0.candidates, wrong(p0), p1.candidates, wrong(p1),
      p1.negatives.count(1) ? p1.negatives.at(1) : -1,
      p1.negatives.count(2) ? p1.negatives.at(2) : -1, p1.holdout.kept, p1.holdout.correct_kept,
      p1.holdout.ece);
  EXPECT_EQ(p0.decoy_frames, 0);
  EXPECT_EQ(p1.decoy_frames, 6);  // 3 scenes of 2 frames
  EXPECT_EQ(p1.frames, 4 + 6);
  EXPECT_GT(wrong(p1), wrong(p0));
  // Every object is counted, those never mistaken for too.
  EXPECT_EQ(p0.negatives.size(), 2u);
  EXPECT_EQ(p1.negatives.size(), 2u);
  EXPECT_TRUE(p1.calibrated);
  // Checked on the held-out frames: 1 plain and 1 decoy scene of 2 frames.
  EXPECT_EQ(p1.holdout.frames, 4);
  EXPECT_GE(p1.holdout.ece, 0.0);
  EXPECT_LE(p1.holdout.ece, 1.0);
  EXPECT_LE(p1.holdout.correct_at_half, p1.holdout.at_half);

  // Asked for more wrong answers per object than validation holds: the training says so, the
  // bundle keeps raw scores.
  t.out_dir = (*root_ / "raw").string();
  t.calibrate = true;
  t.calibration = c;
  t.calibration.decoy_scenes = 0;
  t.calibration.holdout_scenes = 0;
  t.calibration.min_negatives = 1000;
  auto r = TrainBundle(t);
  ASSERT_TRUE(r.ok()) << r.status();
  bool said = false;
  for (const auto& line : r->lines)
    said = said || (line.find("scores stay raw") != std::string::npos &&
                    line.find("--min-negatives") != std::string::npos);
  EXPECT_TRUE(said);
  auto raw = LoadBundle(t.out_dir);
  ASSERT_TRUE(raw.ok()) << raw.status();
  EXPECT_EQ((*raw)->calibration("textured", ""), nullptr);
  std::ifstream in(fs::path(t.out_dir) / "manifest.json");
  const nlohmann::json m = nlohmann::json::parse(in);
  EXPECT_FALSE(m["verification"]["validation"]["textured"]["calibrated"].get<bool>());
  EXPECT_EQ(m["verification"]["validation"]["textured"]["wrong_candidates_per_object"].size(), 2u);
  EXPECT_EQ(m["verification"]["validation"]["min_negatives"], 1000);
  const RenderedFrame f = Scene(11, /*kinect=*/false);
  auto res = Pipeline(*raw).Run(f.frame, PipelineRequest{});
  ASSERT_TRUE(res.ok()) << res.status();
  EXPECT_FALSE(res->calibrated);
}

}  // namespace
}  // namespace scenepose
