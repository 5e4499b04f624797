#include "model/model_bundle.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "pipeline/settings_kind.h"
#include "pipelines/baseline/baseline.h"
#include "pipelines/midlevel/midlevel_pipeline.h"
#include "pipelines/orr/orr_visitors.h"
#include "pipelines/registry.h"
#include "synth/bop_writer.h"
#include "synth/procedural_objects.h"
#include "test_support.h"
#include "workflow/trainer.h"

namespace scenepose {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

class ModelBundleTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(fs::temp_directory_path() /
                         ("scenepose_bundle_" + std::to_string(::getpid())));
    fs::remove_all(*root_);
    testing::TrainProceduralBundle(*root_, "unit", "1");
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
  }
  /// A fresh copy of the trained bundle whose manifest `edit` may change.
  fs::path CopyWith(const std::string& name, const std::function<void(json&)>& edit) {
    const fs::path dst = *root_ / name;
    fs::remove_all(dst);
    fs::copy(*root_ / "bundle", dst, fs::copy_options::recursive);
    std::ifstream in(dst / "manifest.json");
    json m = json::parse(in);
    in.close();
    edit(m);
    std::ofstream(dst / "manifest.json") << m.dump(2);
    return dst;
  }
  static fs::path* root_;
};
fs::path* ModelBundleTest::root_ = nullptr;

TEST_F(ModelBundleTest, TrainedBundleLoads) {
  auto b = LoadBundle((*root_ / "bundle").string());
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_EQ((*b)->id(), "unit");
  EXPECT_EQ((*b)->version(), "1");
  ASSERT_EQ((*b)->objects().size(), 4u);
  const BundleObject* link = (*b)->Find(1);
  ASSERT_NE(link, nullptr);
  EXPECT_EQ(link->name, "link");  // from the BOP folder's objects.json
  EXPECT_NEAR(link->diameter_m, Diameter(MakeLink().vertices), 0.01);
  EXPECT_FALSE(link->mesh.triangles.empty());
  EXPECT_EQ((*b)->Find(99), nullptr);
  EXPECT_EQ((*b)->pipelines(), std::vector<std::string>{"baseline"});
  const auto* baseline = dynamic_cast<const BaselinePipeline*>((*b)->artefacts("baseline"));
  ASSERT_NE(baseline, nullptr);
  EXPECT_NE(baseline->backend()->Get(RecognizerChoice::kOrr), nullptr);
  EXPECT_EQ(baseline->backend()->Get(RecognizerChoice::kPcl), nullptr);  // not asked for
  EXPECT_EQ((*b)->artefacts("midlevel"), nullptr);
  EXPECT_LT((*b)->load_ms(), 30000.0);
}

TEST_F(ModelBundleTest, TheBaselinesDefaultRecogniserIsPpfAndABundleFromBeforePpfKeepsOrr) {
  auto b = LoadBundle((*root_ / "bundle").string());
  ASSERT_TRUE(b.ok()) << b.status();
  const auto* baseline = dynamic_cast<const BaselinePipeline*>((*b)->artefacts("baseline"));
  ASSERT_NE(baseline, nullptr);
  EXPECT_EQ(baseline->settings().recognizer, RecognizerChoice::kPpf);
  EXPECT_EQ(baseline->backend()->Resolve(RecognizerChoice::kDefault), RecognizerChoice::kPpf);
  EXPECT_NE(baseline->backend()->Get(RecognizerChoice::kDefault), nullptr);
  // A manifest written before the point-pair recogniser: no "recognizer", no "ppf", no models.
  const fs::path old = CopyWith("before_ppf", [](json& m) {
    m["pipelines"]["baseline"].erase("recognizer");
    m["pipelines"]["baseline"].erase("ppf");
    if (m.contains("verification") && m["verification"].contains("calibration")) {
      m["verification"]["calibration"].erase("baseline/ppf");
      m["verification"]["calibration"].erase("baseline/union");
    }
  });
  fs::remove_all(old / "ppf");
  auto o = LoadBundle(old.string());
  ASSERT_TRUE(o.ok()) << o.status();
  const auto* ob = dynamic_cast<const BaselinePipeline*>((*o)->artefacts("baseline"));
  ASSERT_NE(ob, nullptr);
  EXPECT_EQ(ob->backend()->Resolve(RecognizerChoice::kDefault), RecognizerChoice::kOrr);
  EXPECT_EQ(ob->backend()->Get(RecognizerChoice::kPpf), nullptr);
  // Naming ppf without its models is refused at load, naming the fix.
  const fs::path named = CopyWith("ppf_without_models", [](json&) {});
  fs::remove_all(named / "ppf");
  auto n = LoadBundle(named.string());
  EXPECT_EQ(n.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(n.status().message().find("train the bundle again"), std::string::npos) << n.status();
}

TEST_F(ModelBundleTest, MissingFileIsRefusedNamingIt) {
  const fs::path dir = CopyWith("missing", [](json&) {});
  fs::remove(dir / "surface" / "obj_000003.pcd");
  auto b = LoadBundle(dir.string());
  EXPECT_EQ(b.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(b.status().message().find("obj_000003.pcd"), std::string::npos) << b.status();
  EXPECT_EQ(LoadBundle((*root_ / "nowhere").string()).status().code(), absl::StatusCode::kNotFound);
}

// The server's --max-model-mb bounds the model files of the bundles it loads.
TEST_F(ModelBundleTest, AModelFileOverTheServersBoundIsRefusedNamingIt) {
  BundleLoadOptions small;
  small.max_model_file_bytes = 1024;  // each procedural object's PLY is larger
  auto b = LoadBundle((*root_ / "bundle").string(), small);
  EXPECT_EQ(b.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(b.status().message().find("obj_000001.ply"), std::string::npos) << b.status();
  EXPECT_NE(b.status().message().find("--max-model-mb"), std::string::npos) << b.status();
  BundleLoadOptions ample;
  ample.max_model_file_bytes = 64 << 20;
  EXPECT_TRUE(LoadBundle((*root_ / "bundle").string(), ample).ok());
}

TEST_F(ModelBundleTest, InconsistentManifestsAreRefused) {
  struct Case {
    const char* name;
    std::function<void(json&)> edit;
    const char* says;
  };
  const std::vector<Case> cases = {
      {"count", [](json& m) { m["objects"][0]["surface_points"] = 12; }, "manifest says 12"},
      {"units",
       [](json& m) {
         m["objects"][1]["diameter_m"] = m["objects"][1]["diameter_m"].get<double>() * 1000;
       },
       "wrong units"},
      {"dup", [](json& m) { m["objects"][1]["id"] = 1; }, "appears twice"},
      {"format", [](json& m) { m["format"] = "something-else"; }, "format"},
      {"setting", [](json& m) { m["pipelines"]["baseline"]["orr"]["angle_tolerance_radians"] = 1; },
       "unknown setting orr.angle_tolerance_radians"},
      {"range", [](json& m) { m["pipelines"]["baseline"]["orr"]["min_samples"] = 0; },
       "min_samples"},
      {"noobjects", [](json& m) { m["objects"] = json::array(); }, "objects"},
      {"unknown_pipeline", [](json& m) { m["pipelines"]["holistic"] = json::object(); },
       "pipelines.holistic: no such pipeline"},
      {"missing_dependency",
       [](json& m) {
         m["pipelines"].erase("baseline");
         m["pipelines"]["midlevel"] = json::object();
       },
       "pipelines.midlevel needs pipelines.baseline"},
      {"no_pipeline", [](json& m) { m["pipelines"] = json::object(); }, "holds no pipeline"},
      {"default", [](json& m) { m["default_pipeline"] = "textured"; },
       "default_pipeline 'textured' is not in this bundle"},
  };
  for (const auto& c : cases) {
    auto b = LoadBundle(CopyWith(c.name, c.edit).string());
    EXPECT_EQ(b.status().code(), absl::StatusCode::kInvalidArgument)
        << c.name << ": " << b.status();
    EXPECT_NE(b.status().message().find(c.says), std::string::npos) << c.name << ": " << b.status();
  }
  const fs::path dir = CopyWith("corrupt", [](json&) {});
  std::ofstream(dir / "surface" / "obj_000002.pcd") << "garbage";
  auto b = LoadBundle(dir.string());
  EXPECT_EQ(b.status().code(), absl::StatusCode::kInvalidArgument) << b.status();
  EXPECT_NE(b.status().message().find("obj_000002.pcd"), std::string::npos) << b.status();
}

TEST_F(ModelBundleTest, VerificationSettingsAndCalibrationsAreCheckedAtLoad) {
  // Uncalibrated (trained without it): every pipeline scores raw, verification is the default.
  auto plain = LoadBundle((*root_ / "bundle").string());
  ASSERT_TRUE(plain.ok()) << plain.status();
  EXPECT_EQ((*plain)->calibration("baseline"), nullptr);
  EXPECT_EQ((*plain)->verification().default_mode, VerificationMode::kGlobal);
  EXPECT_EQ((*plain)->verification_objects().size(), (*plain)->objects().size());
  // A calibration for a pipeline the bundle does not have, a malformed one, an unknown
  // setting and an unknown mode are refused, naming the field.
  const json cal = json::parse(
      ScoreCalibration(LogisticModel::Linear(FeatureNames(),
                                             std::vector<double>(FeatureNames().size(), 0.1), 0.0),
                       LogisticModel::Linear(ScoreCalibration::FinalNames(), {1.0}, 0.0))
          .ToJson());
  auto good = LoadBundle(CopyWith("cal_ok", [&](json& m) {
                           m["verification"]["calibration"]["baseline"] = cal;
                         }).string());
  ASSERT_TRUE(good.ok()) << good.status();
  ASSERT_NE((*good)->calibration("baseline"), nullptr);
  const struct {
    const char* name;
    std::function<void(json&)> edit;
    const char* says;
  } cases[] = {
      {"cal_other", [&](json& m) { m["verification"]["calibration"]["textured"] = cal; },
       "no such pipeline"},
      {"cal_bad",
       [&](json& m) {
         m["verification"]["calibration"]["baseline"] = {{"candidate", 3}};
       },
       "calibration"},
      {"cal_features",
       [&](json& m) {
         json c = cal;
         c["candidate"]["features"][0] = "something_else";
         m["verification"]["calibration"]["baseline"] = c;
       },
       "retrain"},
      {"ver_key", [&](json& m) { m["verification"]["max_violation"] = 0.2; }, "unknown setting"},
      {"ver_mode", [&](json& m) { m["verification"]["default_mode"] = "greedy"; },
       "unknown verification"},
  };
  for (const auto& c : cases) {
    auto b = LoadBundle(CopyWith(c.name, c.edit).string());
    ASSERT_FALSE(b.ok()) << c.name;
    EXPECT_EQ(b.status().code(), absl::StatusCode::kInvalidArgument) << c.name;
    EXPECT_NE(b.status().message().find(c.says), std::string::npos) << c.name << ": " << b.status();
  }
}

TEST(CalibrationTrainingTest, EveryPipelineOfTheBundleGetsACalibratedScore) {
  // A small calibration of the demo objects: 2 validation scenes of 2 frames per preset.
  const fs::path root = fs::temp_directory_path() / ("scenepose_cal_" + std::to_string(::getpid()));
  fs::remove_all(root);
  std::vector<BopModelEntry> models;
  for (const auto& p : ProceduralObjectSet()) models.push_back(BopModelOf(p));
  ASSERT_TRUE(WriteBopModels((root / "objects").string(), models).ok());
  TrainOptions o;
  o.objects_dir = (root / "objects").string();
  o.out_dir = (root / "bundle").string();
  o.calibration.scenes = 2;
  o.calibration.frames = 2;
  o.calibration.holdout_scenes = 1;
  auto r = TrainBundle(o);
  ASSERT_TRUE(r.ok()) << r.status();
  auto b = LoadBundle(o.out_dir);
  ASSERT_TRUE(b.ok()) << b.status();
  const ScoreCalibration* cal = (*b)->calibration("baseline");
  ASSERT_NE(cal, nullptr);
  EXPECT_GT(cal->candidate().samples(), 20);
  EXPECT_GT(cal->candidate().positives(), 0);
  EXPECT_LT(cal->candidate().positives(), cal->candidate().samples());
  // The final score rises with the candidate probability (Platt scaling with a positive slope).
  EXPECT_LT(cal->Final(0.2), cal->Final(0.8));
  std::ifstream in(fs::path(o.out_dir) / "manifest.json");
  const json m = json::parse(in);
  const json& v = m["verification"]["validation"];
  EXPECT_EQ(v["baseline"]["frames"], 8);
  EXPECT_EQ(v["presets"], json({"clutter", "table"}));
  // Baseline recognises shape: no decoys in its validation frames.
  EXPECT_EQ(v["baseline"]["decoy_frames"], 0);
  EXPECT_TRUE(v["baseline"]["calibrated"].get<bool>());
  // Enough wrong candidates of every object to learn from.
  ASSERT_EQ(v["baseline"]["wrong_candidates_per_object"].size(), models.size());
  for (const auto& [id, n] : v["baseline"]["wrong_candidates_per_object"].items())
    EXPECT_GE(n.get<int>(), v["min_negatives"].get<int>()) << "object " << id;
  // Checked on 1 held-out scene of 2 frames per preset, never fitted on.
  const json& h = v["baseline"]["held_out"];
  EXPECT_EQ(h["frames"], 4);
  EXPECT_GE(h["ece"].get<double>(), 0.0);
  EXPECT_LE(h["ece"].get<double>(), 1.0);
  EXPECT_LE(h["correct_at_half"].get<int>(), h["at_half"].get<int>());
  EXPECT_LE(h["at_half"].get<int>(), h["kept"].get<int>());
  fs::remove_all(root);
}

TEST(PipelineSettingsTest, EveryRegisteredPipelineRoundTripsItsDefaultsAndRefusesUnknownKeys) {
  ASSERT_GE(RegisteredPipelines().size(), 3u);
  for (const PipelineKind* k : RegisteredPipelines()) {
    SCOPED_TRACE(k->name());
    EXPECT_EQ(FindPipelineKind(k->name()), k);
    const json d = k->DefaultSettings();
    ASSERT_TRUE(d.is_object());
    auto back = k->CheckSettings(d);
    ASSERT_TRUE(back.ok()) << back.status();
    EXPECT_EQ(*back, d);
    // Missing keys keep their defaults.
    auto empty = k->CheckSettings(json::object());
    ASSERT_TRUE(empty.ok()) << empty.status();
    EXPECT_EQ(*empty, d);
    json typo = d;
    typo["no_such_setting"] = 1;
    auto bad = k->CheckSettings(typo);
    EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(bad.status().message().find("no_such_setting"), std::string::npos) << bad.status();
    EXPECT_EQ(k->CheckSettings(json("not an object")).status().code(),
              absl::StatusCode::kInvalidArgument);
    for (const auto& dep : k->depends_on()) EXPECT_NE(FindPipelineKind(dep), nullptr) << dep;
  }
  EXPECT_EQ(FindPipelineKind("no-such-pipeline"), nullptr);
}

TEST(PipelineSettingsTest, JsonRoundTripKeepsEveryValue) {
  const PipelineKind* k = FindPipelineKind("baseline");
  ASSERT_NE(k, nullptr);
  json j = k->DefaultSettings();
  j["orr"]["angle_tolerance_rad"] = 0.123;
  j["orr"]["acceptance"]["min_score"] = 0.55;
  j["preprocess"]["plane"]["seed"] = 99;
  j["model_library"]["pair_width_fraction"] = 0.5;
  j["pcl"]["voxel_m"] = 0.006;
  auto back = k->CheckSettings(j);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(*back, j);
  auto s = KindWithSettings<OrrSettings>::Parse(*back);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_DOUBLE_EQ(s->orr.acceptance.min_score, 0.55);
  EXPECT_DOUBLE_EQ(s->orr.angle_tolerance_rad, 0.123);
  EXPECT_EQ(s->preprocess.plane.seed, 99u);
  EXPECT_DOUBLE_EQ(s->library.pair_width_fraction, 0.5);
  EXPECT_DOUBLE_EQ(s->pcl.voxel_m, 0.006);
  auto wrong_type = k->CheckSettings(json::parse(R"({"orr": {"min_samples": "many"}})"));
  EXPECT_EQ(wrong_type.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(wrong_type.status().message().find("orr.min_samples"), std::string::npos)
      << wrong_type.status();
}

TEST(PipelineSettingsTest, MidlevelJsonRoundTripAndPaperDefaults) {
  MidlevelSettings d;  // the paper's values (ISRR'15 Sec. 3.1 and 4)
  EXPECT_DOUBLE_EQ(d.segmentation.voxel_m, 0.005);
  EXPECT_DOUBLE_EQ(d.segmentation.cshot_radius_m, 0.03);
  EXPECT_DOUBLE_EQ(d.segmentation.normal_radius_m, 0.03);
  EXPECT_EQ(d.segmentation.codewords, 200);
  EXPECT_EQ(d.segmentation.lab_levels, 4);
  EXPECT_EQ(d.segmentation.integral_scale, 5);
  EXPECT_DOUBLE_EQ(d.segmentation.window_m, 0.03);
  EXPECT_EQ(d.segmentation.patches_per_view, 30);
  EXPECT_EQ(d.region_dilation_px, 0);
  const PipelineKind* k = FindPipelineKind("midlevel");
  ASSERT_NE(k, nullptr);
  const json defaults = k->DefaultSettings();
  EXPECT_EQ(defaults["segmentation"]["codewords"], 200);
  EXPECT_EQ(defaults["default_registration"], "GO");
  json j = defaults;
  j["segmentation"]["codewords"] = 50;
  j["segmentation"]["svm"]["c"] = 3.5;
  j["default_registration"] = "GB";
  j["region_dilation_px"] = 6;
  auto back = k->CheckSettings(j);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(*back, j);
  EXPECT_DOUBLE_EQ((*back)["segmentation"]["svm"]["c"].get<double>(), 3.5);
  EXPECT_EQ(k->CheckSettings(json::parse(R"({"default_registration": "GX"})")).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(k->CheckSettings(json::parse(R"({"segmentation": {"lab_levels": 9}})")).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(k->CheckSettings(json::parse(R"({"region_dilation_px": -3})")).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(TrainerTest, DiscoversFoldersOfModelsInMetres) {
  SKIP_WITHOUT_SHARED_DATA();
  auto objs = DiscoverObjects(testing::SharedData() + "/jhu_objects");
  ASSERT_TRUE(objs.ok()) << objs.status();
  ASSERT_EQ(objs->size(), 6u);
  EXPECT_EQ((*objs)[0].name, "drill");
  EXPECT_EQ((*objs)[0].id, 1);
  EXPECT_DOUBLE_EQ((*objs)[0].metres_per_unit, 1.0);
  auto mm = DiscoverObjects(testing::SharedData() + "/jhu_objects", "mm");
  EXPECT_DOUBLE_EQ((*mm)[0].metres_per_unit, 1e-3);
  EXPECT_EQ(DiscoverObjects(testing::SharedData() + "/jhu_objects", "inch").status().code(),
            absl::StatusCode::kInvalidArgument);
  // The point model's normals come out oriented outward.
  auto g = LoadModel(testing::SharedData() + "/jhu_objects/node_uniform.pcd", 1.0);
  ASSERT_TRUE(g.ok());
  auto surface = BuildSurface(*g, SurfaceOptions{});
  ASSERT_TRUE(surface.ok()) << surface.status();
  size_t outward = 0;
  for (size_t i = 0; i < surface->size(); ++i)
    outward += surface->normals[i].dot(surface->points[i]) > 0;
  EXPECT_GT(outward, 0.95 * surface->size());
}

}  // namespace
}  // namespace scenepose
