// The textured pipeline end to end: a bundle trained (scenepose-train's library side) on
// rendered views of four small textured household objects finds them in rendered clutter, with
// SORSAC and with the RANSAC baseline; the real Kinect milk frame with a model trained on
// views rendered from the milk points; bad requests and corrupt model files.
#include "pipelines/textured/textured_pipeline.h"

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <thread>

#include "geometry/normals.h"
#include "geometry/voxel_grid.h"
#include "io/model_io.h"
#include "io/pcd_frame.h"
#include "pipeline/pipeline.h"
#include "pipelines/registry.h"
#include "render/rasterizer.h"
#include "synth/bop_writer.h"
#include "synth/procedural_objects.h"
#include "synth/training_views.h"
#include "test_support.h"
#include "workflow/trainer.h"

namespace scenepose {
namespace {
namespace fs = std::filesystem;

class TexturedPipelineTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(testing::FreshTempDir("textured"));
    // The four smallest (fewest mesh vertices: quick to render, scan and train).
    objects_ = new std::vector<SynthObject>(testing::WriteProceduralModels(
        "textured", (*root_ / "objects").string(), [](const ProceduralObject& p) {
          return p.name == "tea_box" || p.name == "juice_carton" || p.name == "soup_can" ||
                 p.name == "spice_jar";
        }));
    ASSERT_EQ(objects_->size(), 4u);
    for (SynthObject& o : *objects_) {
      // Placement only needs footprints and resting heights: a coarser surface is enough.
      auto coarse = VoxelDownsample(o.surface, {0.006});
      ASSERT_TRUE(coarse.ok());
      o.surface = coarse->cloud;
    }
    const std::string views = (*root_ / "views").string();
    ASSERT_NO_FATAL_FAILURE(
        testing::WriteTrainingViews(*objects_, testing::TexturedViews(), views));
    TrainOptions o;
    o.pipeline = "textured";
    o.objects_dir = (*root_ / "objects").string();
    o.views_dir = views;
    o.out_dir = (*root_ / "bundle").string();
    o.calibrate = false;  // fast: the calibration has tests of its own
    auto b = testing::TrainAndLoad(o);
    ASSERT_NE(b, nullptr);
    bundle_ = new std::shared_ptr<const ModelBundle>(b);
    scenes_ = new std::vector<RenderedFrame>();
    for (uint64_t seed : {3, 4, 5}) scenes_->push_back(Scene(seed));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete bundle_;
    delete objects_;
    delete scenes_;
    delete root_;
  }
  static RenderedFrame Scene(uint64_t seed) {
    SceneGeneratorOptions so = SceneGeneratorOptions::ForPreset(ScenePreset::kTextured);
    so.seed = seed;
    so.frames = 1;
    auto s = GenerateScene(*objects_, so);
    EXPECT_TRUE(s.ok()) << s.status();
    auto f = RenderSceneFrame(*objects_, *s, 0, so);
    EXPECT_TRUE(f.ok()) << f.status();
    return *f;
  }
  // Detections matching a ground-truth pose by ADD(-S) < 0.1 diameter (BOP's recall measure)
  // and wrong ones; `gt_count` = instances at least half visible.
  static std::pair<int, int> Score(const RenderedFrame& f,
                                   const std::vector<Detection>& dets,
                                   int* gt_count) {
    int found = 0, wrong = 0;
    std::vector<char> used(f.gt.size(), 0);
    for (const auto& d : dets) {
      const BundleObject* o = (*bundle_)->Find(d.object_id);
      bool ok = false;
      for (size_t g = 0; g < f.gt.size() && !ok; ++g) {
        if (used[g] || f.gt[g].object_id != d.object_id) continue;
        double sum = 0;
        int n = 0;
        for (size_t i = 0; i < o->surface.size(); i += 20, ++n)
          sum += (d.pose * o->surface.points[i].cast<double>() -
                  f.gt[g].pose * o->surface.points[i].cast<double>())
                     .norm();
        if (sum / n < 0.1 * o->diameter_m) ok = (used[g] = 1);
      }
      ok ? ++found : ++wrong;
    }
    *gt_count = 0;
    for (const auto& g : f.gt) *gt_count += g.visib_fract >= 0.5;
    return {found, wrong};
  }
  static fs::path* root_;
  static std::shared_ptr<const ModelBundle>* bundle_;
  static std::vector<SynthObject>* objects_;
  static std::vector<RenderedFrame>* scenes_;
};
std::vector<RenderedFrame>* TexturedPipelineTest::scenes_ = nullptr;
fs::path* TexturedPipelineTest::root_ = nullptr;
std::shared_ptr<const ModelBundle>* TexturedPipelineTest::bundle_ = nullptr;
std::vector<SynthObject>* TexturedPipelineTest::objects_ = nullptr;

TEST_F(TexturedPipelineTest, FindsTheObjectsInRenderedClutterWithSorsacAndRansac) {
  const auto& b = **bundle_;
  EXPECT_EQ(b.default_pipeline(), "textured");
  const auto* textured = dynamic_cast<const TexturedPipeline*>(b.artefacts("textured"));
  ASSERT_NE(textured, nullptr);
  EXPECT_EQ(textured->model().objects().size(), 4u);
  for (const auto& o : textured->model().objects())
    EXPECT_GT(o.features.size(), 200u) << "object " << o.id;
  EXPECT_DOUBLE_EQ(textured->settings().options.plane.keep_above_m, 0.005);  // Eq. 1 v_tau
  EXPECT_DOUBLE_EQ(textured->settings().options.sorsac.tau, 0.8);
  const Pipeline pipeline(*bundle_);
  for (const char* sampler : {"SORSAC", "RANSAC"}) {
    int found = 0, wrong = 0, gt = 0;
    int64_t iterations = 0;
    for (size_t seed = 0; seed < scenes_->size(); ++seed) {
      const RenderedFrame& f = (*scenes_)[seed];
      PipelineRequest req;
      req.registration = sampler;
      req.want_labels = true;
      auto r = pipeline.Run(f.frame, req);
      ASSERT_TRUE(r.ok()) << r.status();
      EXPECT_EQ(r->pipeline, "textured");
      EXPECT_EQ(r->registration, sampler);
      int g = 0;
      const auto [fo, wr] = Score(f, r->detections, &g);
      found += fo, wrong += wr, gt += g;
      iterations += r->stats.hypotheses;
      for (const auto& d : r->detections) {
        EXPECT_GT(d.inliers, 5);
        EXPECT_GT(d.score, 0.0);
        EXPECT_LT(d.score, 1.0);
        EXPECT_LT(d.fit_error_m, 0.01);  // Eq. 2 below epsilon
        EXPECT_FALSE(d.object_name.empty());
      }
      EXPECT_EQ(r->labels.width, f.frame.intrinsics.width);
    }
    std::printf("%s: %d / %d half-visible instances found, %d wrong, %ld iterations\n", sampler,
                found, gt, wrong, static_cast<long>(iterations));
    EXPECT_GE(found, gt * 3 / 4) << sampler;
    EXPECT_EQ(wrong, 0) << sampler;
  }
}

// Every detection's object, score and pose, exactly (hexadecimal floats): answers must be
// identical, not close.
std::string Fingerprint(const std::vector<Detection>& dets) {
  std::string out;
  char buf[64];
  for (const auto& d : dets) {
    std::snprintf(buf, sizeof buf, "%d %a", d.object_id, d.score);
    out += buf;
    const Eigen::Matrix4d m = d.pose.matrix();
    for (int i = 0; i < 12; ++i) {
      std::snprintf(buf, sizeof buf, " %a", m(i / 4, i % 4));
      out += buf;
    }
    out += "\n";
  }
  return out;
}

// The trees of a bundle's FLANN indices (randomised kd-trees) must not depend on what the
// loading thread drew from its generator before (a reload runs on another thread, or after a
// first load on the same one). Before issue 13 the index build seeded std::srand, which
// OpenCV 4.6's FLANN does not use.
TEST_F(TexturedPipelineTest, ABundleLoadsToTheSameAnswersOnAnyThreadAfterAnything) {
  const std::string dir = (*root_ / "bundle").string();
  std::vector<std::string> answers;
  for (int variant = 0; variant < 3; ++variant) {
    std::thread loader([&] {
      for (int i = 0; i < 1000 * variant; ++i)
        (void)cv::theRNG().next();  // what the thread did before
      auto b = LoadBundle(dir);
      ASSERT_TRUE(b.ok()) << b.status();
      const Pipeline pipeline(*b);
      std::string all;
      for (const auto& f : *scenes_) {
        auto r = pipeline.Run(f.frame, {});
        ASSERT_TRUE(r.ok()) << r.status();
        all += Fingerprint(r->detections) + "|";
      }
      answers.push_back(all);
    });
    loader.join();
  }
  ASSERT_EQ(answers.size(), 3u);
  EXPECT_EQ(answers[0], answers[1]);
  EXPECT_EQ(answers[0], answers[2]);
}

// Two threads running 100 textured requests at once on one bundle (what two server workers
// do) give exactly the answers of one thread running them in turn.
TEST_F(TexturedPipelineTest, TwoConcurrentWorkersGiveTheSequentialAnswers) {
  const Pipeline pipeline(*bundle_);
  std::vector<std::string> sequential;
  for (const auto& f : *scenes_) {
    auto r = pipeline.Run(f.frame, {});
    ASSERT_TRUE(r.ok()) << r.status();
    sequential.push_back(Fingerprint(r->detections));
  }
  constexpr int kRequests = 100;
  std::vector<std::string> concurrent(kRequests);
  std::atomic<int> next{0};
  auto worker = [&] {
    for (int i; (i = next++) < kRequests;) {
      auto r = pipeline.Run((*scenes_)[i % scenes_->size()].frame, {});
      concurrent[i] = r.ok() ? Fingerprint(r->detections) : std::string(r.status().message());
    }
  };
  std::thread a(worker), b(worker);
  a.join();
  b.join();
  int differ = 0;
  for (int i = 0; i < kRequests; ++i) differ += concurrent[i] != sequential[i % sequential.size()];
  EXPECT_EQ(differ, 0) << "of " << kRequests;
}

TEST_F(TexturedPipelineTest, ObjectFilterBadRequestsAndCorruptFiles) {
  const Pipeline pipeline(*bundle_);
  const RenderedFrame& f = (*scenes_)[0];
  PipelineRequest one;
  one.object_ids = {(*objects_)[0].id};
  auto r = pipeline.Run(f.frame, one);
  ASSERT_TRUE(r.ok()) << r.status();
  for (const auto& d : r->detections) EXPECT_EQ(d.object_id, (*objects_)[0].id);
  PipelineRequest req;
  req.registration = "GO";  // an ObjRecRANSAC strategy
  EXPECT_EQ(pipeline.Run(f.frame, req).status().code(), absl::StatusCode::kInvalidArgument);
  req = PipelineRequest{};
  req.segmentation = SegmentationChoice::kPredicted;
  EXPECT_EQ(pipeline.Run(f.frame, req).status().code(), absl::StatusCode::kInvalidArgument);
  req.segmentation = SegmentationChoice::kForeground;
  EXPECT_EQ(pipeline.Run(f.frame, req).status().code(), absl::StatusCode::kInvalidArgument);
  req = PipelineRequest{};
  req.object_ids = {999};
  EXPECT_EQ(pipeline.Run(f.frame, req).status().code(), absl::StatusCode::kInvalidArgument);
  Frame grey_less = f.frame;
  grey_less.color = ColorImage();  // SIFT needs the image
  EXPECT_EQ(pipeline.Run(grey_less, PipelineRequest{}).status().code(),
            absl::StatusCode::kInvalidArgument);
  Frame empty_depth = f.frame;
  std::fill(empty_depth.depth.data.begin(), empty_depth.depth.data.end(), 0.0f);
  auto none = pipeline.Run(empty_depth, PipelineRequest{});  // nothing measured: nothing found
  ASSERT_TRUE(none.ok()) << none.status();
  EXPECT_TRUE(none->detections.empty());
  // The baseline pipeline of the same bundle still runs.
  req = PipelineRequest{};
  req.pipeline = "baseline";
  EXPECT_TRUE(pipeline.Run(f.frame, req).ok());
  // Corrupt model files and settings are refused at load, naming the problem.
  const fs::path src = *root_ / "bundle";
  const fs::path copy = *root_ / "broken";
  auto fresh = [&]() {
    fs::remove_all(copy);
    fs::copy(src, copy, fs::copy_options::recursive);
  };
  const fs::path feats = copy / "textured" / "features.bin";
  fresh();
  fs::remove(feats);
  auto b = LoadBundle(copy.string());
  EXPECT_EQ(b.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(b.status().message().find("features.bin"), std::string::npos) << b.status();
  fresh();
  fs::resize_file(feats, fs::file_size(feats) - 100);
  b = LoadBundle(copy.string());
  EXPECT_EQ(b.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(b.status().message().find("truncated"), std::string::npos) << b.status();
  fresh();
  { std::ofstream(feats, std::ios::binary | std::ios::app) << "extra"; }
  EXPECT_EQ(LoadBundle(copy.string()).status().code(), absl::StatusCode::kInvalidArgument);
  fresh();
  {
    std::fstream f(feats, std::ios::binary | std::ios::in | std::ios::out);
    f.write("XXXX", 4);
  }
  b = LoadBundle(copy.string());
  EXPECT_EQ(b.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(b.status().message().find("SPTX"), std::string::npos) << b.status();
  fresh();
  {  // NaN in a feature point
    std::fstream f(feats, std::ios::binary | std::ios::in | std::ios::out);
    f.seekp(12 + 32 + 12 * 4);
    const float nan = std::numeric_limits<float>::quiet_NaN();
    for (int i = 0; i < 4; ++i) f.write(reinterpret_cast<const char*>(&nan), 4);
  }
  EXPECT_EQ(LoadBundle(copy.string()).status().code(), absl::StatusCode::kInvalidArgument);
  fresh();
  {  // a typo in the settings
    std::ifstream in(copy / "manifest.json");
    std::string text((std::istreambuf_iterator<char>(in)), {});
    const auto at = text.find("\"tau\"");
    ASSERT_NE(at, std::string::npos);
    text.replace(at, 5, "\"tua\"");
    std::ofstream(copy / "manifest.json") << text;
  }
  b = LoadBundle(copy.string());
  EXPECT_EQ(b.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(b.status().message().find("tua"), std::string::npos) << b.status();
  fs::remove_all(copy);
}

// The real Kinect frame: milk_color.pcd was cut out of it (pose = identity). Training views
// are rendered from those points seen from around the recording direction (never from it).
TEST(TexturedMilkTest, FindsTheMilkCartonInTheRealKinectFrame) {
  SKIP_WITHOUT_SHARED_DATA();
  const std::string dir = testing::SharedData() + "/kinect_milk/";
  const fs::path root =
      fs::temp_directory_path() / ("scenepose_texmilk_" + std::to_string(::getpid()));
  fs::remove_all(root);
  auto g = LoadModel(dir + "milk_color.pcd", 1.0);
  ASSERT_TRUE(g.ok()) << g.status();
  ASSERT_TRUE(g->points.has_colors());
  SynthObject milk;
  milk.id = 1;
  milk.name = "milk_color";
  milk.points = g->points;
  NormalOptions no;
  no.radius_m = std::max(3.0 * MedianSpacing(milk.points.points), 0.005);
  auto normals = EstimateNormals(milk.points.points, no, g->sensor_origin);
  ASSERT_TRUE(normals.ok());
  milk.points.normals = *normals;
  KeepWithNormals(&milk.points);
  milk.surface = milk.points;
  TrainingViewOptions vo;
  vo.viewpoints = "sensor";
  vo.background_views = 0;
  const std::string views = (root / "views").string();
  ASSERT_NO_FATAL_FAILURE(testing::WriteTrainingViews({milk}, vo, views));
  TrainOptions o;
  o.pipeline = "textured";
  o.objects_dir = dir + "milk_color.pcd";
  o.surface.point_normals = PointNormals::kSensor;
  o.views_dir = views;
  o.out_dir = (root / "bundle").string();
  o.calibrate = false;  // fast: the calibration has tests of its own
  auto report = TrainBundle(o);
  ASSERT_TRUE(report.ok()) << report.status();
  auto bundle = LoadBundle(o.out_dir);
  ASSERT_TRUE(bundle.ok()) << bundle.status();
  auto frame = LoadPcdFrame(dir + "milk_cartoon_all_small_clorox.pcd", Intrinsics::Default());
  ASSERT_TRUE(frame.ok()) << frame.status();
  const Pipeline pipeline(*bundle);
  // The model's origin is the Kinect's (about 1 m away), so the error is measured where the
  // carton is: at its centroid.
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : g->points.points) centroid += p.cast<double>();
  centroid /= static_cast<double>(g->points.size());
  for (const char* sampler : {"SORSAC", "RANSAC"}) {
    PipelineRequest req;
    req.registration = sampler;
    auto r = pipeline.Run(*frame, req);
    ASSERT_TRUE(r.ok()) << r.status();
    ASSERT_FALSE(r->detections.empty()) << sampler;
    const Detection& d = r->detections.front();
    const double angle = Eigen::AngleAxisd(d.pose.rotation()).angle() * 180.0 / M_PI;
    const double err = (d.pose * centroid - centroid).norm();
    std::printf(
        "milk %s: centroid error %.1f mm, R error %.2f deg, %d inliers, Eq. 2 residual %.1f mm, "
        "%ld iterations\n",
        sampler, err * 1e3, angle, d.inliers, d.fit_error_m * 1e3,
        static_cast<long>(r->stats.hypotheses));
    EXPECT_LT(err, 0.01) << sampler;
    EXPECT_LT(angle, 3.0) << sampler;
    EXPECT_EQ(r->detections.size(), 1u) << sampler;  // one carton, one detection
  }
  fs::remove_all(root);
}

}  // namespace
}  // namespace scenepose
