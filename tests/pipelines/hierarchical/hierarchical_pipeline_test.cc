// The hierarchical pipeline end to end on rendered hand tools: trained from turntable views
// and one environment's object-free frames (small codebooks, liblinear: seconds, not the
// paper's sizes), it segments a cluttered frame of that environment better than chance,
// registers per class and refuses bad requests and broken artefacts.
#include "pipelines/hierarchical/hierarchical_pipeline.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "geometry/depth_cloud.h"
#include "pipelines/hierarchical/nms.h"
#include "pipelines/registry.h"
#include "synth/bop_writer.h"
#include "synth/procedural_objects.h"
#include "synth/scene_generator.h"
#include "synth/training_views.h"
#include "test_support.h"
#include "workflow/trainer.h"

namespace scenepose {
namespace {
namespace fs = std::filesystem;

class HierarchicalPipelineTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(testing::FreshTempDir("hierarchical"));
    int taken = 0;  // the set's first three
    objects_ = new std::vector<SynthObject>(
        testing::WriteProceduralModels("jhuscene", (*root_ / "objects").string(),
                                       [&](const ProceduralObject&) { return taken++ < 3; }));
    ASSERT_EQ(objects_->size(), 3u);
    TrainingViewOptions vo;
    vo.azimuths = 5;
    vo.random_views = 1;
    vo.background_views = 0;
    const std::string views = (*root_ / "views").string();
    ASSERT_NO_FATAL_FAILURE(testing::WriteTrainingViews(*objects_, vo, views));
    // The environment's object-free frames, as `scenepose-synth scenes --preset jhuscene` writes
    // them.
    const std::string bg = (*root_ / "bg").string();
    SceneGeneratorOptions so = SceneGeneratorOptions::ForPreset(ScenePreset::kJhuScene);
    so.environment = "office_desk";
    so.min_objects = so.max_objects = 0;
    so.frames = 3;
    so.seed = 11;
    auto empty = GenerateScene(*objects_, so);
    ASSERT_TRUE(empty.ok()) << empty.status();
    BopSceneWriter w(bg, bg + "/background", 1);
    w.SetInfo("environment", "office_desk");
    for (int i = 0; i < so.frames; ++i) {
      auto f = RenderSceneFrame(*objects_, *empty, i, so);
      ASSERT_TRUE(f.ok()) << f.status();
      ASSERT_TRUE(w.Add(i, *f).ok());
    }
    ASSERT_TRUE(w.Finish().ok());
    TrainOptions o;
    o.pipeline = "hierarchical";
    o.objects_dir = (*root_ / "objects").string();
    o.views_dir = views;
    o.background_dir = bg;
    o.out_dir = (*root_ / "bundle").string();
    o.settings["hierarchical"] =
        R"({"segmentation": {"codewords": 40, "codebook_samples": 4000, "soft_knn": 8,
        "sift_seeds": 60, "fpfh_seeds": 60, "seed_samples": 4000, "regions_per_order": 12,
        "svm": {"solver": "liblinear"}}})";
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
  static RenderedFrame Scene(uint64_t seed) {
    SceneGeneratorOptions so = SceneGeneratorOptions::ForPreset(ScenePreset::kJhuScene);
    so.environment = "office_desk";
    so.seed = seed;
    so.frames = 1;
    so.min_objects = so.max_objects = 3;
    auto s = GenerateScene(*objects_, so);
    EXPECT_TRUE(s.ok()) << s.status();
    auto f = RenderSceneFrame(*objects_, *s, 0, so);
    EXPECT_TRUE(f.ok()) << f.status();
    return *f;
  }
  static fs::path* root_;
  static std::shared_ptr<const ModelBundle>* bundle_;
  static std::vector<SynthObject>* objects_;
};
fs::path* HierarchicalPipelineTest::root_ = nullptr;
std::shared_ptr<const ModelBundle>* HierarchicalPipelineTest::bundle_ = nullptr;
std::vector<SynthObject>* HierarchicalPipelineTest::objects_ = nullptr;

TEST_F(HierarchicalPipelineTest, TrainsPerEnvironmentAndSegmentsAClutteredFrameBetterThanChance) {
  EXPECT_EQ((*bundle_)->default_pipeline(), "hierarchical");
  const auto* h = dynamic_cast<const HierarchicalPipeline*>((*bundle_)->artefacts("hierarchical"));
  ASSERT_NE(h, nullptr);
  ASSERT_EQ(h->model().environments.size(), 1u);
  EXPECT_EQ(h->model().environments[0].name, "office_desk");
  EXPECT_EQ(h->model().objects.size(), 4u);                                     // O_2..O_5
  EXPECT_DOUBLE_EQ(h->settings().registration.library.max_pair_width_m, 0.07);  // ICRA'16 Sec. VI
  const Pipeline pipeline(*bundle_);
  int64_t fg_right = 0, fg_gt = 0, obj_right = 0, labelled = 0;
  for (uint64_t seed : {21, 22}) {
    const RenderedFrame f = Scene(seed);
    PipelineRequest req;
    req.want_labels = true;
    req.verification = VerificationMode::kNone;
    req.threads = 2;
    auto r = pipeline.Run(f.frame, req);
    ASSERT_TRUE(r.ok()) << r.status();
    EXPECT_EQ(r->pipeline, "hierarchical");
    EXPECT_EQ(r->segmentation, SegmentationChoice::kPredicted);
    EXPECT_EQ(r->registration, "B");
    ASSERT_EQ(r->labels.size(), f.labels.size());
    bool has_nms = false;
    for (const auto& t : r->timings) has_nms |= t.stage == "nms";
    EXPECT_TRUE(has_nms);
    // Table III's "foreground seg + ORR": every class registered over the first stage's
    // foreground, which holds every pixel the object stage labelled.
    PipelineRequest fg = req;
    fg.segmentation = SegmentationChoice::kForeground;
    auto rf = pipeline.Run(f.frame, fg);
    ASSERT_TRUE(rf.ok()) << rf.status();
    EXPECT_EQ(rf->segmentation, SegmentationChoice::kForeground);
    std::vector<uint8_t> all(f.labels.size(), 1);
    auto hs = SegmentHierarchical(f.frame, all, h->model(), "office_desk", 2);
    ASSERT_TRUE(hs.ok()) << hs.status();
    ASSERT_EQ(hs->foreground.size(), f.labels.size());
    int64_t labelled_not_fg = 0, fg_pixels = 0;
    for (size_t i = 0; i < f.labels.size(); ++i) {
      labelled_not_fg += hs->labels.data[i] != 0 && hs->foreground.data[i] == 0;
      fg_pixels += hs->foreground.data[i] != 0;
    }
    EXPECT_EQ(labelled_not_fg, 0);
    EXPECT_GT(fg_pixels, 0);
    for (size_t i = 0; i < f.labels.size(); ++i) {
      const int gt = f.labels.data[i], p = r->labels.data[i];
      if (gt > 0) {
        ++fg_gt;
        fg_right += p > 0;
        if (p > 0) {
          ++labelled;
          obj_right += p == gt;
        }
      }
    }
  }
  ASSERT_GT(fg_gt, 1000);
  const double fg_recall = double(fg_right) / fg_gt,
               accuracy = labelled ? double(obj_right) / labelled : 0.0;
  std::printf("object pixels labelled %.3f; of those, the right object %.3f\n", fg_recall,
              accuracy);
  EXPECT_GT(fg_recall, 0.75);  // seen: 0.93
  EXPECT_GT(accuracy, 0.75);   // seen: 0.93; three objects, so chance is 1/3
}

// One test (each test of this suite is its own process under ctest, and each trains).
TEST_F(HierarchicalPipelineTest, BadRequestsAreInvalidArgumentAndBrokenArtefactsAreRefusedAtLoad) {
  const Pipeline pipeline(*bundle_);
  const RenderedFrame f = Scene(23);
  PipelineRequest req;
  req.environment = "kitchen";  // not trained
  auto r = pipeline.Run(f.frame, req);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << r.status();
  EXPECT_NE(r.status().message().find("office_desk"), std::string::npos) << r.status();
  req = {};
  req.registration = "SORSAC";
  EXPECT_EQ(pipeline.Run(f.frame, req).status().code(), absl::StatusCode::kInvalidArgument);
  req = {};
  req.segmentation = SegmentationChoice::kGroundTruth;  // without labels
  EXPECT_EQ(pipeline.Run(f.frame, req).status().code(), absl::StatusCode::kInvalidArgument);
  Frame grey = f.frame;
  grey.color = ColorImage();
  req = {};
  EXPECT_EQ(pipeline.Run(grey, req).status().code(), absl::StatusCode::kInvalidArgument);

  const fs::path copy = *root_ / "broken";
  fs::remove_all(copy);
  fs::copy(*root_ / "bundle", copy, fs::copy_options::recursive);
  { std::ofstream(copy / "hierarchical" / "objects_o3.svm", std::ios::trunc) << "SPSV"; }
  auto b = LoadBundle(copy.string());
  EXPECT_EQ(b.status().code(), absl::StatusCode::kInvalidArgument) << b.status();
  EXPECT_NE(b.status().message().find("objects_o3.svm"), std::string::npos) << b.status();
  fs::remove(copy / "hierarchical" / "environments.json");
  fs::copy_file(*root_ / "bundle" / "hierarchical" / "objects_o3.svm",
                copy / "hierarchical" / "objects_o3.svm", fs::copy_options::overwrite_existing);
  EXPECT_EQ(LoadBundle(copy.string()).status().code(), absl::StatusCode::kNotFound);
  fs::copy_file(*root_ / "bundle" / "hierarchical" / "environments.json",
                copy / "hierarchical" / "environments.json");
  ASSERT_TRUE(LoadBundle(copy.string()).ok());
  std::ifstream in(copy / "manifest.json");
  nlohmann::json m = nlohmann::json::parse(in);
  m["pipelines"]["hierarchical"]["default_environment"] = "kitchen";
  std::ofstream(copy / "manifest.json") << m.dump();
  b = LoadBundle(copy.string());
  EXPECT_EQ(b.status().code(), absl::StatusCode::kInvalidArgument) << b.status();
  EXPECT_NE(b.status().message().find("kitchen"), std::string::npos) << b.status();
}

// The class-consistency test (nms.min_class_share, ours) on one object rendered alone: its
// visible pixels all in its own region keep it, all in another's drop it, and a region that
// covers the left part of its silhouette gives that part's share exactly.
TEST_F(HierarchicalPipelineTest, ClassConsistencyDropsAPoseOutsideItsClassRegion) {
  const SynthObject& obj = objects_->front();
  const int other = (*objects_)[1].id;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = Eigen::Vector3d(0.02, -0.01, 0.6);
  pose.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix();
  const Frame f = testing::RenderAlone(obj, pose);
  auto cloud = BackProject(f.depth, f.intrinsics);
  ASSERT_TRUE(cloud.ok()) << cloud.status();
  Detection d;
  d.object_id = obj.id;
  d.pose = pose;
  LabelImage mine(f.intrinsics.width, f.intrinsics.height, obj.id),
      theirs(f.intrinsics.width, f.intrinsics.height, other);
  NmsOptions o;
  o.min_class_share = 0.5;
  const ModelBundle& b = **bundle_;
  auto kept = SuppressNonMaxima(b, {d}, cloud->points, f.intrinsics, o, &f.depth, &mine);
  ASSERT_TRUE(kept.ok()) << kept.status();
  EXPECT_EQ(kept->kept.size(), 1u);
  EXPECT_EQ(kept->inconsistent, 0);
  auto dropped = SuppressNonMaxima(b, {d}, cloud->points, f.intrinsics, o, &f.depth, &theirs);
  ASSERT_TRUE(dropped.ok()) << dropped.status();
  EXPECT_TRUE(dropped->kept.empty());
  EXPECT_EQ(dropped->inconsistent, 1);
  o.min_class_share = 0;  // off: the paper's suppression alone, labels not read
  auto off = SuppressNonMaxima(b, {d}, cloud->points, f.intrinsics, o);
  ASSERT_TRUE(off.ok()) << off.status();
  EXPECT_EQ(off->kept.size(), 1u);

  // The left part of the silhouette (columns below its middle) in the object's region.
  int lo = f.intrinsics.width, hi = -1;
  for (int v = 0; v < f.depth.height; ++v)
    for (int u = 0; u < f.depth.width; ++u)
      if (f.depth.at(u, v) > 0) lo = std::min(lo, u), hi = std::max(hi, u);
  ASSERT_LT(lo, hi);
  const int mid = (lo + hi) / 2;
  LabelImage left(f.intrinsics.width, f.intrinsics.height, other);
  size_t all = 0, in_left = 0;
  for (int v = 0; v < f.depth.height; ++v)
    for (int u = 0; u < f.depth.width; ++u) {
      if (u < mid) left.at(u, v) = obj.id;
      if (f.depth.at(u, v) > 0) ++all, in_left += u < mid;
    }
  EXPECT_DOUBLE_EQ(ClassShare(f.depth, f.depth, left, obj.id, 0.01), double(in_left) / double(all));
  EXPECT_DOUBLE_EQ(ClassShare(f.depth, f.depth, left, other, 0.01),
                   double(all - in_left) / double(all));
  // A rendering 5 cm behind the frame's surface sees none of it.
  DepthImage behind = f.depth;
  for (float& z : behind.data)
    if (z > 0) z += 0.05f;
  EXPECT_EQ(ClassShare(behind, f.depth, left, obj.id, 0.01), 0.0);

  // The test needs the frame's depth and labels of its size, and a share in [0, 1].
  o.min_class_share = 0.5;
  EXPECT_EQ(SuppressNonMaxima(b, {d}, cloud->points, f.intrinsics, o).status().code(),
            absl::StatusCode::kInvalidArgument);
  const LabelImage small(4, 4, obj.id);
  EXPECT_EQ(
      SuppressNonMaxima(b, {d}, cloud->points, f.intrinsics, o, &f.depth, &small).status().code(),
      absl::StatusCode::kInvalidArgument);
  o.min_class_share = 1.5;
  EXPECT_EQ(
      SuppressNonMaxima(b, {d}, cloud->points, f.intrinsics, o, &f.depth, &mine).status().code(),
      absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace scenepose
