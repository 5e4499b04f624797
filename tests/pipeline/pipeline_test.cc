#include "pipeline/registry.h"
#include "pipeline/pipeline.h"

#include <filesystem>

#include <atomic>
#include <memory>

#include <gtest/gtest.h>

#include "eval/pose_metric.h"
#include "test_support.h"
#include "verification/calibration.h"

namespace scenepose {
namespace {
namespace fs = std::filesystem;

class PipelineTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const fs::path root = fs::temp_directory_path() / ("scenepose_pipeline_" + std::to_string(::getpid()));
    fs::remove_all(root);
    const std::string dir = testing::TrainProceduralBundle(root);
    auto b = LoadBundle(dir);
    ASSERT_TRUE(b.ok()) << b.status();
    bundle_ = new std::shared_ptr<const ModelBundle>(*b);
    objects_ = new std::vector<SynthObject>(testing::ProceduralSynthObjects());
    fs::remove_all(root);
  }
  static void TearDownTestSuite() {
    delete bundle_;
    delete objects_;
  }
  static RenderedFrame Scene(uint64_t seed) {
    SceneGeneratorOptions so;
    so.seed = seed;
    so.frames = 1;
    so.sensor.depth_noise_at_1m = 0.0015;
    auto s = GenerateScene(*objects_, so);
    EXPECT_TRUE(s.ok());
    auto f = RenderSceneFrame(*objects_, *s, 0, so);
    EXPECT_TRUE(f.ok());
    return *f;
  }
  static std::shared_ptr<const ModelBundle>* bundle_;
  static std::vector<SynthObject>* objects_;
};
std::shared_ptr<const ModelBundle>* PipelineTest::bundle_ = nullptr;
std::vector<SynthObject>* PipelineTest::objects_ = nullptr;

TEST_F(PipelineTest, BaselineFindsMostObjectsAndLabelsTheirPixels) {
  const Pipeline pipeline(*bundle_);
  std::map<int, std::vector<Vec3f>> pm;
  for (const auto& o : (*bundle_)->objects()) pm[o.id] = o.surface.points;
  PrecisionRecall pr;
  int label_agree = 0, label_total = 0;
  for (uint64_t seed = 21; seed <= 23; ++seed) {
    const RenderedFrame f = Scene(seed);
    PipelineRequest req;
    req.want_labels = true;
    req.threads = 2;
    auto r = pipeline.Run(f.frame, req);
    ASSERT_TRUE(r.ok()) << r.status();
    pr.Add(MatchFrame(r->detections, f.gt, pm));
    ASSERT_EQ(r->labels.width, 640);
    for (size_t i = 0; i < r->labels.size(); ++i) {
      if (r->labels.data[i] == 0) continue;
      ++label_total;
      label_agree += r->labels.data[i] == f.labels.data[i];
    }
    std::vector<std::string> stages;
    for (const auto& t : r->timings) stages.push_back(t.stage);
    EXPECT_EQ(stages, (std::vector<std::string>{"preprocess", "segment", "register", "verify", "labels"}));
    EXPECT_EQ(r->verification, "global");
    EXPECT_FALSE(r->calibrated) << "the test bundle has no calibration: raw scores";
    for (const auto& d : r->detections) {
      EXPECT_DOUBLE_EQ(d.score, d.raw_score);
      EXPECT_EQ(d.verification_features.size(), FeatureNames().size());
    }
  }
  std::printf("baseline on 3 rendered frames: %d/%d correct, precision %.2f, recall %.2f; labels %.3f\n",
              pr.tp, pr.gt, pr.precision(), pr.recall(), double(label_agree) / std::max(1, label_total));
  EXPECT_GE(pr.recall(), 0.6);
  EXPECT_GE(pr.precision(), 0.8);
  EXPECT_GT(label_agree, 0.9 * label_total);
}

TEST_F(PipelineTest, RequestOptionsFilterDetections) {
  const Pipeline pipeline(*bundle_);
  const RenderedFrame f = Scene(22);
  PipelineRequest all;
  auto r_all = pipeline.Run(f.frame, all);
  ASSERT_TRUE(r_all.ok());
  ASSERT_GE(r_all->detections.size(), 2u);
  PipelineRequest high = all;
  high.score_threshold = 0.99;
  EXPECT_TRUE(pipeline.Run(f.frame, high)->detections.empty());
  PipelineRequest one = all;
  one.object_ids = {r_all->detections[0].object_id};
  one.max_instances_per_object = 1;
  auto r_one = pipeline.Run(f.frame, one);
  ASSERT_TRUE(r_one.ok());
  ASSERT_EQ(r_one->detections.size(), 1u);
  EXPECT_EQ(r_one->detections[0].object_id, one.object_ids[0]);
  // A workspace that excludes the whole scene leaves nothing to find.
  PipelineRequest empty = all;
  empty.workspace = Box3{Eigen::Vector3f(-1, -1, 5), Eigen::Vector3f(1, 1, 6)};
  auto r_empty = pipeline.Run(f.frame, empty);
  ASSERT_TRUE(r_empty.ok());
  EXPECT_TRUE(r_empty->detections.empty());
}

TEST_F(PipelineTest, BadRequestsAreInvalidArgument) {
  const Pipeline pipeline(*bundle_);
  const RenderedFrame f = Scene(21);
  PipelineRequest r;
  r.object_ids = {42};
  auto res = pipeline.Run(f.frame, r);
  EXPECT_EQ(res.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(res.status().message().find("unknown object id 42"), std::string::npos);
  r = PipelineRequest{};
  r.pipeline = "midlevel";
  EXPECT_EQ(pipeline.Run(f.frame, r).status().code(), absl::StatusCode::kInvalidArgument);
  r = PipelineRequest{};
  r.recognizer = RecognizerChoice::kPcl;  // not loaded in this bundle
  EXPECT_EQ(pipeline.Run(f.frame, r).status().code(), absl::StatusCode::kInvalidArgument);
  r = PipelineRequest{};
  r.score_threshold = 2;
  EXPECT_EQ(pipeline.Run(f.frame, r).status().code(), absl::StatusCode::kInvalidArgument);
  Frame empty = f.frame;
  std::fill(empty.depth.data.begin(), empty.depth.data.end(), 0.0f);
  EXPECT_EQ(pipeline.Run(empty, PipelineRequest{}).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(PipelineTest, CancellationStopsAtTheNextStageBoundary) {
  const Pipeline pipeline(*bundle_);
  const RenderedFrame f = Scene(21);
  PipelineRequest req;
  int checks = 0;
  req.cancelled = [&checks] { return ++checks >= 1; };  // cancelled from the start
  auto r = pipeline.Run(f.frame, req);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kCancelled);
  EXPECT_NE(r.status().message().find("after preprocessing"), std::string::npos) << r.status();
  EXPECT_EQ(checks, 1);  // no stage after the first check ran
  // The baseline has no foreground / background stage to register every class over.
  PipelineRequest fg;
  fg.segmentation = SegmentationChoice::kForeground;
  r = pipeline.Run(f.frame, fg);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("no foreground / background stage"), std::string::npos) << r.status();
  // Cancelled after the segmentation stage (GS: one region per class, checked between them).
  checks = 0;
  req.segmentation = SegmentationChoice::kGroundTruth;
  req.ground_truth_labels = &f.labels;
  req.cancelled = [&checks] { return ++checks >= 3; };
  r = pipeline.Run(f.frame, req);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kCancelled);
  EXPECT_NE(r.status().message().find("between class regions"), std::string::npos) << r.status();
  // Cancelled inside ObjRecRANSAC's sampling loop (polled every 64 samples, any thread).
  auto polls = std::make_shared<std::atomic<int>>(0);
  PipelineRequest ns;
  ns.threads = 2;
  ns.cancelled = [polls] { return polls->fetch_add(1) >= 3; };
  r = pipeline.Run(f.frame, ns);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kCancelled);
  EXPECT_NE(r.status().message().find("while sampling"), std::string::npos) << r.status();
  // Never cancelled: the same request completes.
  req.cancelled = [] { return false; };
  EXPECT_TRUE(pipeline.Run(f.frame, req).ok());
}

}  // namespace
}  // namespace scenepose
