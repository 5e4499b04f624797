#include "workflow/evaluator.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "eval/overlay.h"
#include "eval/segmentation_score.h"
#include "pipelines/registry.h"
#include "synth/bop_writer.h"
#include "test_support.h"

namespace scenepose {
namespace {
namespace fs = std::filesystem;

class EvaluatorTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(fs::temp_directory_path() /
                         ("scenepose_evaluator_" + std::to_string(::getpid())));
    fs::remove_all(*root_);
    bundle_ = new std::string(testing::TrainProceduralBundle(*root_));
    // A small dataset of the demo objects: models/ (mm) and one scene of three frames.
    const auto objects = testing::ProceduralSynthObjects();
    std::vector<BopModelEntry> models;
    for (const auto& p : ProceduralObjectSet()) models.push_back(BopModelOf(p));
    ASSERT_TRUE(WriteBopModels((*root_ / "ds" / "models").string(), models).ok());
    SceneGeneratorOptions so;
    so.seed = 17;
    so.frames = 3;
    auto spec = GenerateScene(objects, so);
    ASSERT_TRUE(spec.ok());
    BopSceneWriter w(((*root_) / "ds").string(), (*root_ / "ds" / "test").string(), 1);
    for (int f = 0; f < 3; ++f)
      ASSERT_TRUE(w.Add(f, *RenderSceneFrame(objects, *spec, f, so)).ok());
    ASSERT_TRUE(w.Finish().ok());
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
    delete bundle_;
  }
  static fs::path* root_;
  static std::string* bundle_;
};
fs::path* EvaluatorTest::root_ = nullptr;
std::string* EvaluatorTest::bundle_ = nullptr;

// The criterion on the written dataset, through the same io and P_M the tool uses: the
// ground-truth pose scores as correct, the same pose moved by 3 cm across the object does
// not. (Along the link's axis a 3 cm slide still passes: its truss repeats every 4 cm, so
// most points stay within delta_D = 1 cm of the surface. Stated below as a known answer.)
TEST_F(EvaluatorTest, GroundTruthPosesScoreCorrectAndMovedOnesDoNot) {
  auto ds = BopDataset::Open((*root_ / "ds").string());
  ASSERT_TRUE(ds.ok()) << ds.status();
  auto models = LoadEvalModels(ds->models_dir());
  ASSERT_TRUE(models.ok()) << models.status();
  EXPECT_TRUE(models->at(2).symmetric);  // the node's symmetries survived the BOP round trip
  const auto pm = PointsOf(*models);
  int checked = 0;
  for (const auto& ref : ds->frames()) {
    auto f = ds->Read(ref);
    ASSERT_TRUE(f.ok());
    for (const auto& g : f->gt) {
      Detection same;
      same.object_id = g.object_id;
      same.pose = g.pose;
      // Across: along the object's thinnest axis.
      const Eigen::Vector3f extent = BoundingBox(pm.at(g.object_id)).Extent();
      int thin, longest;
      extent.minCoeff(&thin);
      extent.maxCoeff(&longest);
      Detection moved = same;
      moved.pose.translation() += 0.03 * g.pose.linear().col(thin);
      EXPECT_EQ(MatchFrame({same}, {g}, pm).tp, 1);
      EXPECT_EQ(MatchFrame({moved}, {g}, pm).tp, 0) << "object " << g.object_id;
      if (g.object_id == 1) {
        Detection slid = same;
        slid.pose.translation() += 0.03 * g.pose.linear().col(longest);
        EXPECT_EQ(MatchFrame({slid}, {g}, pm).tp, 1) << "the link slid along its truss";
      }
      ++checked;
    }
  }
  EXPECT_GT(checked, 5);
}

TEST_F(EvaluatorTest, ReportsTrialsPerObjectAndTheJsonKeys) {
  auto bundle = LoadBundle(*bundle_);
  ASSERT_TRUE(bundle.ok());
  auto ds = BopDataset::Open((*root_ / "ds").string());
  auto models = LoadEvalModels(ds->models_dir());
  EvaluationOptions o;
  o.trials = 2;
  o.threads = 2;
  int frames_seen = 0, progress_calls = 0;
  o.on_frame = [&](const BopFrame& f, const PipelineResult& r, const FrameMatch& m,
                   const std::vector<GtInstance>& gt, double) {
    ++frames_seen;
    EXPECT_EQ(m.predictions, static_cast<int>(r.detections.size()));
    EXPECT_EQ(m.gt, static_cast<int>(gt.size()));
    // The overlay of a frame draws (and keeps the frame's size).
    std::vector<OverlayItem> items;
    for (const auto& d : r.detections)
      items.push_back({d.object_id, d.pose, OverlayItem::Kind::kCorrect, "x"});
    auto img = DrawOverlay(f.frame, items, *models);
    ASSERT_TRUE(img.ok()) << img.status();
    EXPECT_EQ(img->width, 640);
  };
  o.progress = [&](int, size_t, size_t) { ++progress_calls; };
  auto rep = EvaluateDataset(Pipeline(*bundle), *ds, *models, o);
  ASSERT_TRUE(rep.ok()) << rep.status();
  EXPECT_EQ(rep->frames, 3);
  EXPECT_EQ(frames_seen, 3);     // first trial only
  EXPECT_EQ(progress_calls, 6);  // every frame of every trial
  EXPECT_EQ(rep->trials, 2);
  EXPECT_EQ(rep->tp_per_trial.size(), 2u);
  EXPECT_GT(rep->gt_instances, 5);
  EXPECT_GE(rep->recall.mean, 0.6);
  EXPECT_GE(rep->precision.mean, 0.8);
  // Recall's mean and (sample) std are those of the per-trial recalls tp / gt.
  ASSERT_EQ(rep->tp_per_trial.size(), 2u);
  const double r0 = static_cast<double>(rep->tp_per_trial[0]) / rep->gt_instances;
  const double r1 = static_cast<double>(rep->tp_per_trial[1]) / rep->gt_instances;
  EXPECT_NEAR(rep->recall.mean, (r0 + r1) / 2, 1e-12);
  EXPECT_NEAR(rep->recall.std, std::abs(r0 - r1) / std::sqrt(2.0), 1e-12);
  EXPECT_GT(rep->ms_median, 0.0);
  EXPECT_TRUE(rep->stages_ms.count("register"));
  int per_object_gt = 0;
  for (const auto& [id, obj] : rep->per_object) per_object_gt += obj.gt;
  EXPECT_EQ(per_object_gt, rep->gt_instances);
  const auto j = nlohmann::json::parse(rep->ToJson());
  for (const char* key :
       {"pipeline", "segmentation", "registration", "frames", "gt_instances", "trials", "precision",
        "recall", "f1", "add_recall", "ms_per_frame", "stages_ms", "per_object"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["segmentation"], "none");
  EXPECT_EQ(j["registration"], "B");
  EXPECT_TRUE(j["ms_per_frame"].contains("p90"));
  EXPECT_TRUE(j["precision"].contains("std"));
  // Ground-truth segmentation (GS rows) is at least as good here and says so in the report.
  o.segmentation = SegmentationChoice::kGroundTruth;
  o.trials = 1;
  o.on_frame = nullptr;
  auto gs = EvaluateDataset(Pipeline(*bundle), *ds, *models, o);
  ASSERT_TRUE(gs.ok()) << gs.status();
  EXPECT_EQ(gs->segmentation, "groundtruth");
  EXPECT_GE(gs->recall.mean, 0.6);
  o.segmentation = SegmentationChoice::kPredicted;
  EXPECT_EQ(EvaluateDataset(Pipeline(*bundle), *ds, *models, o).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace scenepose

namespace scenepose {
namespace {

TEST(SegmentationScoreTest, PerClassAndForegroundCounts) {
  LabelImage truth(4, 2), pred(4, 2);
  DepthImage depth(4, 2, 1.0f);
  truth.data = {1, 1, 2, 0, 2, 2, 0, 0};
  pred.data = {1, 2, 2, 2, 0, 2, 1, 0};
  depth.at(3, 1) = 0.0f;  // no measurement: not a point
  const SegmentationCounts s = ScoreSegmentation(pred, truth, depth);
  // Foreground: predicted 6 object pixels, 5 truly object, 4 of them overlap.
  EXPECT_EQ(s.foreground.predictions, 6);
  EXPECT_EQ(s.foreground.gt, 5);
  EXPECT_EQ(s.foreground.tp, 4);
  // Class 1: predicted at 0 and 6, true at 0 and 1 -> 1 TP.
  EXPECT_EQ(s.per_class.at(1).tp, 1);
  EXPECT_EQ(s.per_class.at(1).predictions, 2);
  EXPECT_EQ(s.per_class.at(1).gt, 2);
  // Class 2: predicted at 1, 2, 3, 5; true at 2, 4, 5 -> 2 TP.
  EXPECT_EQ(s.per_class.at(2).tp, 2);
  EXPECT_EQ(s.per_class.at(2).predictions, 4);
  EXPECT_EQ(s.per_class.at(2).gt, 3);
  SegmentationCounts sum = s;
  sum.Add(s);
  EXPECT_EQ(sum.per_class.at(2).tp, 4);
}

}  // namespace
}  // namespace scenepose
