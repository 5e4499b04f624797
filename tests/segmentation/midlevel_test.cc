// The midlevel pipeline end to end on rendered LN-66 parts (train on turntable views, segment
// and register a pile), the GB / GO stopping rules, and refusal of broken trained bundles.
#include "segmentation/midlevel.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "eval/pose_metric.h"
#include "model/model_bundle.h"
#include "pipeline/pipeline.h"
#include "pipelines/midlevel/midlevel_pipeline.h"
#include "pipelines/orr/rounds.h"
#include "pipelines/registry.h"
#include "synth/bop_writer.h"
#include "synth/training_views.h"
#include "test_support.h"
#include "workflow/trainer.h"

namespace scenepose {
namespace {
namespace fs = std::filesystem;

class MidlevelTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(testing::FreshTempDir("midlevel"));
    objects_ = new std::vector<SynthObject>(
        testing::WriteProceduralModels("ln66", (*root_ / "objects").string()));
    ASSERT_FALSE(objects_->empty());
    TrainingViewOptions vo;
    vo.azimuths = 8;
    vo.random_views = 4;
    vo.background_views = 0;
    const std::string views = (*root_ / "views").string();
    ASSERT_NO_FATAL_FAILURE(testing::WriteTrainingViews(*objects_, vo, views));
    TrainOptions o;
    o.pipeline = "midlevel";
    o.objects_dir = (*root_ / "objects").string();
    o.views_dir = views;
    o.out_dir = (*root_ / "bundle").string();
    o.settings["midlevel"] = R"({"segmentation": {"codebook_samples": 8000}})";
    o.calibrate = false;  // fast: the calibration has tests of its own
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
  static RenderedFrame Pile(uint64_t seed) {
    SceneGeneratorOptions so = SceneGeneratorOptions::ForPreset(ScenePreset::kLn66);
    so.seed = seed;
    so.frames = 1;
    so.min_objects = 5;
    so.max_objects = 6;
    auto s = GenerateScene(*objects_, so);
    EXPECT_TRUE(s.ok()) << s.status();
    auto f = RenderSceneFrame(*objects_, *s, 0, so);
    EXPECT_TRUE(f.ok()) << f.status();
    return *f;
  }
  static std::map<int, std::vector<Vec3f>> Pm() {
    std::map<int, std::vector<Vec3f>> pm;
    for (const auto& o : (*bundle_)->objects()) pm[o.id] = o.surface.points;
    return pm;
  }
  static fs::path* root_;
  static std::shared_ptr<const ModelBundle>* bundle_;
  static std::vector<SynthObject>* objects_;
};
fs::path* MidlevelTest::root_ = nullptr;
std::shared_ptr<const ModelBundle>* MidlevelTest::bundle_ = nullptr;
std::vector<SynthObject>* MidlevelTest::objects_ = nullptr;

TEST_F(MidlevelTest, SegmentsAPileAndGreedyBatchFindsMostParts) {
  const auto* midlevel = dynamic_cast<const MidlevelPipeline*>((*bundle_)->artefacts("midlevel"));
  ASSERT_NE(midlevel, nullptr);
  EXPECT_EQ((*bundle_)->default_pipeline(), "midlevel");
  EXPECT_FALSE(midlevel->model().has_background());  // the ln66 views have none
  const Pipeline pipeline(*bundle_);
  PrecisionRecall pr;
  int64_t right = 0, points = 0;
  for (uint64_t seed : {31, 32}) {
    const RenderedFrame f = Pile(seed);
    PipelineRequest req;
    req.registration = "GB";
    req.verification = VerificationMode::kNone;  // the paper's pipeline, as published
    req.want_labels = true;
    req.threads = 2;
    auto r = pipeline.Run(f.frame, req);
    ASSERT_TRUE(r.ok()) << r.status();
    EXPECT_EQ(r->pipeline, "midlevel");
    EXPECT_EQ(r->segmentation, SegmentationChoice::kPredicted);
    EXPECT_EQ(r->registration, "GB");
    pr.Add(MatchFrame(r->detections, f.gt, Pm()));
    ASSERT_EQ(r->labels.size(), f.labels.size());
    ASSERT_EQ(r->confidence.size(), f.labels.size());
    for (size_t i = 0; i < f.labels.size(); ++i) {
      if (!(f.frame.depth.data[i] > 0)) continue;
      ++points;
      right += r->labels.data[i] == f.labels.data[i];
      EXPECT_GE(r->confidence.data[i], 0.0f);
      EXPECT_LE(r->confidence.data[i], 1.0f);
    }
    std::vector<std::string> stages;
    for (const auto& t : r->timings) stages.push_back(t.stage);
    EXPECT_EQ(stages, (std::vector<std::string>{"preprocess", "cshot", "integral_images",
                                                "window_classification", "segment", "register"}));
    // Reusing the segmentation gives the same answer as segmenting again.
    PipelineRequest again = req;
    again.precomputed_labels = &r->labels;
    auto r2 = pipeline.Run(f.frame, again);
    ASSERT_TRUE(r2.ok()) << r2.status();
    ASSERT_EQ(r2->detections.size(), r->detections.size());
    for (size_t k = 0; k < r->detections.size(); ++k)
      EXPECT_TRUE(r2->detections[k].pose.isApprox(r->detections[k].pose, 1e-9));
  }
  const double accuracy = double(right) / std::max<int64_t>(1, points);
  std::printf(
      "S+GB on 2 rendered piles: %d/%d correct, precision %.2f, recall %.2f; segmentation accuracy "
      "%.3f\n",
      pr.tp, pr.gt, pr.precision(), pr.recall(), accuracy);
  EXPECT_GT(accuracy, 0.85);
  EXPECT_GT(pr.recall(), 0.5);
  EXPECT_GE(pr.precision(), 0.8);
}

// Returns its scripted detections on every call, whatever is already explained, so that only
// the strategy's own rule can end the rounds.
class ScriptedRecognizer : public Recognizer {
 public:
  explicit ScriptedRecognizer(std::vector<Detection> d) : d_(std::move(d)) {}
  absl::StatusOr<RecognitionResult> Recognize(const RecognitionScene&,
                                              const RecognitionRequest&) const override {
    ++calls;
    RecognitionResult r;
    r.detections = d_;
    return r;
  }
  std::string name() const override { return "scripted"; }
  mutable int calls = 0;

 private:
  std::vector<Detection> d_;
};

TEST_F(MidlevelTest, GreedyRoundsStopWhenNothingNewIsFound) {
  const RenderedFrame f = Pile(33);
  ASSERT_GE(f.gt.size(), 3u);
  std::vector<Detection> truth;
  for (size_t k = 0; k < f.gt.size(); ++k) {
    Detection d;
    d.object_id = f.gt[k].object_id;
    d.pose = f.gt[k].pose;
    d.score = 0.9 - 0.1 * double(k);
    truth.push_back(d);
  }
  std::vector<uint8_t> all(f.frame.depth.size(), 1);
  OrientedPoints none;
  const RecognitionScene scene{&f.frame.intrinsics, &f.frame.depth, &all, &none};
  const StrategyOptions so;
  // Only the instances that are mostly visible can explain pixels of their own.
  int visible = 0;
  for (const auto& g : f.gt) visible += g.visib_fract > 0.5;
  {
    ScriptedRecognizer rec(truth);
    auto r = RunRegistration(rec, **bundle_, scene, {}, RegistrationStrategy::kGreedyBatch, so);
    ASSERT_TRUE(r.ok()) << r.status();
    EXPECT_EQ(rec.calls, 2) << "GB: round 1 finds them, round 2 finds nothing new and stops";
    EXPECT_EQ(r->stats.rounds, 2);
    EXPECT_GE(int(r->detections.size()), visible);
    EXPECT_LE(r->detections.size(), truth.size());
  }
  {
    ScriptedRecognizer rec(truth);
    auto r = RunRegistration(rec, **bundle_, scene, {}, RegistrationStrategy::kGreedyOne, so);
    ASSERT_TRUE(r.ok()) << r.status();
    const int n = static_cast<int>(r->detections.size());
    EXPECT_EQ(rec.calls, n + 1) << "GO: one new detection per round, then a round with none";
    EXPECT_GE(n, visible);
    EXPECT_DOUBLE_EQ(r->detections[0].score, 0.9) << "GO takes the best-scored new detection first";
  }
  {
    // GO reusing the list: the same detections in the same order, from two runs (the first
    // list, then one fresh run that has nothing new) instead of one run per detection.
    ScriptedRecognizer paper(truth), reuse(truth);
    StrategyOptions ro = so;
    ro.go_reuse_detections = true;
    auto a = RunRegistration(paper, **bundle_, scene, {}, RegistrationStrategy::kGreedyOne, so);
    auto b = RunRegistration(reuse, **bundle_, scene, {}, RegistrationStrategy::kGreedyOne, ro);
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_EQ(reuse.calls, 2);
    EXPECT_EQ(b->stats.rounds, 2);
    ASSERT_EQ(b->detections.size(), a->detections.size());
    for (size_t k = 0; k < a->detections.size(); ++k)
      EXPECT_DOUBLE_EQ(b->detections[k].score, a->detections[k].score);
    ro.max_rounds = 2;
    ScriptedRecognizer capped(truth);
    auto c = RunRegistration(capped, **bundle_, scene, {}, RegistrationStrategy::kGreedyOne, ro);
    ASSERT_TRUE(c.ok());
    EXPECT_EQ(c->detections.size(), std::min<size_t>(2, a->detections.size()))
        << "max_rounds bounds the detections";
  }
  {
    ScriptedRecognizer rec(truth);
    StrategyOptions one = so;
    one.max_rounds = 1;
    auto r = RunRegistration(rec, **bundle_, scene, {}, RegistrationStrategy::kGreedyOne, one);
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(rec.calls, 1);
    EXPECT_EQ(r->detections.size(), 1u);
  }
  {
    ScriptedRecognizer rec({});
    auto r = RunRegistration(rec, **bundle_, scene, {}, RegistrationStrategy::kGreedyBatch, so);
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(rec.calls, 1);
    EXPECT_TRUE(r->detections.empty());
  }
}

// Training describes each view once, one view per thread, each with a generator of its own:
// the model must not depend on the thread count, and a view's patches come only from where its
// class is (an object view's mask, a background view's depth).
TEST_F(MidlevelTest, TrainingIsTheSameOnOneThreadAndOnTwo) {
  std::vector<MidlevelTrainingView> views;
  for (uint64_t seed : {41, 42}) {
    const RenderedFrame f = Pile(seed);
    for (const auto& g : f.gt) views.push_back({f.frame, f.labels, g.object_id});
    views.push_back({f.frame, f.labels, 0});  // the whole pile as a background view
  }
  MidlevelOptions o;
  o.codewords = 16;
  o.codebook_samples = 400;
  o.patches_per_view = 10;
  auto get = [&](int i) -> absl::StatusOr<MidlevelTrainingView> { return views[i]; };
  MidlevelTrainingReport one_report, two_report;
  auto one = TrainMidlevel(static_cast<int>(views.size()), get, o, 1, {}, &one_report);
  auto two = TrainMidlevel(static_cast<int>(views.size()), get, o, 2, {}, &two_report);
  ASSERT_TRUE(one.ok()) << one.status();
  ASSERT_TRUE(two.ok()) << two.status();
  EXPECT_EQ(one_report.views, static_cast<int>(views.size()));
  EXPECT_EQ(one_report.patches, two_report.patches);
  EXPECT_GE(one_report.patches, 8 * static_cast<int>(views.size()));
  EXPECT_LE(one_report.patches, 10 * static_cast<int>(views.size()));
  ASSERT_EQ(one->color.size(), two->color.size());
  ASSERT_EQ(one->svm.classes(), two->svm.classes());
  EXPECT_EQ(one->svm.classes().front(), 0);
  for (size_t k = 0; k < one->svm.classes().size(); ++k) {
    for (int j = 0; j < one->feature_dim(); ++j)
      ASSERT_EQ(one->svm.weights(k)[j], two->svm.weights(k)[j]);
    EXPECT_EQ(one->svm.bias(k), two->svm.bias(k));
  }
  EXPECT_EQ(TrainMidlevel(static_cast<int>(views.size()), get, o, 0, {}, nullptr).status().code(),
            absl::StatusCode::kInvalidArgument);
  auto broken = [&](int i) -> absl::StatusOr<MidlevelTrainingView> {
    if (i == 3) return absl::DataLossError("view 3 is corrupt");
    return views[i];
  };
  EXPECT_EQ(
      TrainMidlevel(static_cast<int>(views.size()), broken, o, 2, {}, nullptr).status().code(),
      absl::StatusCode::kDataLoss);
}

TEST_F(MidlevelTest, BrokenTrainedArtefactsAreRefusedAtLoad) {
  const fs::path src = (*root_) / "bundle";
  auto copy = [&](const std::string& name) {
    const fs::path dst = (*root_) / name;
    fs::remove_all(dst);
    fs::copy(src, dst, fs::copy_options::recursive);
    return dst;
  };
  auto refused = [](const fs::path& dir, absl::StatusCode code, const std::string& mention) {
    auto b = LoadBundle(dir.string());
    ASSERT_FALSE(b.ok());
    EXPECT_EQ(b.status().code(), code) << b.status();
    EXPECT_NE(std::string(b.status().message()).find(mention), std::string::npos) << b.status();
  };
  fs::path d = copy("no_svm");
  fs::remove(d / "midlevel/svm.bin");
  refused(d, absl::StatusCode::kNotFound, "svm.bin");
  d = copy("short_codebook");
  fs::resize_file(d / "midlevel/codebook_color.bin", 1000);
  refused(d, absl::StatusCode::kInvalidArgument, "codebook_color.bin");
  d = copy("swapped_codebooks");  // a shape codebook where the colour one belongs: wrong dim
  fs::copy_file(d / "midlevel/codebook_shape.bin", d / "midlevel/codebook_color.bin",
                fs::copy_options::overwrite_existing);
  refused(d, absl::StatusCode::kInvalidArgument, "dim 352");
  auto edit = [](const fs::path& dir, const std::function<void(nlohmann::json&)>& f) {
    std::ifstream in(dir / "manifest.json");
    nlohmann::json m = nlohmann::json::parse(in);
    in.close();
    f(m);
    std::ofstream(dir / "manifest.json") << m.dump(2);
  };
  d = copy("typo");
  edit(d, [](nlohmann::json& m) { m["pipelines"]["midlevel"]["segmentation"]["codeword"] = 100; });
  refused(d, absl::StatusCode::kInvalidArgument, "unknown setting segmentation.codeword");
  d = copy("levels");  // the SVM was trained on 4 LAB levels
  edit(d, [](nlohmann::json& m) { m["pipelines"]["midlevel"]["segmentation"]["lab_levels"] = 3; });
  refused(d, absl::StatusCode::kInvalidArgument, "svm.bin");
  d = copy("no_midlevel");
  edit(d, [](nlohmann::json& m) { m["pipelines"].erase("midlevel"); });
  refused(d, absl::StatusCode::kInvalidArgument,
          "default_pipeline 'midlevel' is not in this bundle");
}

TEST_F(MidlevelTest, BadRequestsAreInvalidArgument) {
  const Pipeline pipeline(*bundle_);
  const RenderedFrame f = Pile(34);
  PipelineRequest req;
  // A misspelt segmentation stops where it is parsed, at the boundary; a registration is
  // checked against the names midlevel's plug-in declares.
  EXPECT_EQ(ParseSegmentation("magic").status().code(), absl::StatusCode::kInvalidArgument);
  for (const char* bad : {"GX", "SORSAC"}) {  // a typo; the textured pipeline's, not midlevel's
    req.registration = bad;
    auto r = pipeline.Run(f.frame, req);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(r.status().message().find("is not one of pipeline midlevel's; expected B, GB, GO"),
              std::string::npos)
        << r.status();
  }
  req = {};
  const LabelImage wrong(10, 10);
  req.precomputed_labels = &wrong;
  EXPECT_EQ(pipeline.Run(f.frame, req).status().code(), absl::StatusCode::kInvalidArgument);
  Frame grey = f.frame;
  grey.color = ColorImage();
  req = {};
  EXPECT_EQ(pipeline.Run(grey, req).status().code(), absl::StatusCode::kInvalidArgument);
  req = {};
  req.pipeline = "baseline";
  req.segmentation = SegmentationChoice::kPredicted;
  EXPECT_EQ(pipeline.Run(f.frame, req).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace scenepose
