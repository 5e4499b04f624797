#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "core/scratch_budget.h"
#include "eval/pose_metric.h"
#include "io/bop_dataset.h"
#include "pipeline/preprocess.h"
#include "registration/ppf_recognizer.h"
#include "render/rasterizer.h"
#include "synth/sensor_model.h"
#include "test_support.h"
#include "workflow/trainer.h"

namespace scenepose {
namespace {

using testing::ProceduralSynthObjects;
using testing::RenderAlone;

PpfLibrary LibraryOf(const std::vector<SynthObject>& objects, const PpfModelOptions& mo = {}) {
  PpfLibrary lib;
  for (const auto& s : objects) {
    const double diameter = Diameter(s.surface.points);
    auto m = PpfModel::Build(s.id, s.surface, diameter, mo);
    EXPECT_TRUE(m.ok()) << m.status();
    if (m.ok()) lib[s.id] = {std::make_shared<const PpfModel>(*std::move(m)), s.name, false};
  }
  return lib;
}

absl::StatusOr<RecognitionResult> Recognize(const Recognizer& rec,
                                            const Frame& f,
                                            std::vector<int> ids,
                                            uint64_t seed,
                                            int threads = 2,
                                            bool keep_overlapping = true) {
  PreprocessOptions po;
  po.remove_support_plane = false;
  auto scene = Preprocess(f, po);
  if (!scene.ok()) return scene.status();
  RecognitionRequest req;
  req.object_ids = std::move(ids);
  req.seed = seed;
  req.threads = threads;
  req.keep_overlapping = keep_overlapping;
  return rec.Recognize(scene->View(), req);
}

/// The candidate of the heaviest pose cluster (Detection::inliers holds its votes).
const Detection& MostVoted(const std::vector<Detection>& d) {
  return *std::max_element(d.begin(), d.end(), [](const Detection& a, const Detection& b) {
    return a.inliers < b.inliers;
  });
}

Eigen::Isometry3d Oblique() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(1.1, Eigen::Vector3d::UnitX()) *
                Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.02, -0.03, 0.8);
  return T;
}

class PpfTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    objects_ = new std::vector<SynthObject>(ProceduralSynthObjects());
    library_ = new PpfLibrary(LibraryOf(*objects_));
  }
  static void TearDownTestSuite() {
    delete objects_;
    delete library_;
  }
  static std::vector<SynthObject>* objects_;
  static PpfLibrary* library_;
};
std::vector<SynthObject>* PpfTest::objects_ = nullptr;
PpfLibrary* PpfTest::library_ = nullptr;

// The smallest known-answer case: one mesh at a known pose, rendered through the Kinect v1
// model (disparity noise and steps, shadows, dropouts); the most-voted candidate is the truth.
TEST_F(PpfTest, FindsAKinectRenderedObjectAlone) {
  const PpfRecognizer ppf(*library_, {});
  for (const auto& obj : *objects_) {
    const Eigen::Isometry3d T = Oblique();
    auto res = Recognize(ppf, RenderAlone(obj, T, true), {obj.id}, 7);
    ASSERT_TRUE(res.ok()) << res.status();
    ASSERT_FALSE(res->detections.empty()) << obj.name << ": nothing found";
    const Detection& d = MostVoted(res->detections);
    std::printf("%s: %ld pairs, %ld poses, %zu candidates, %.0f ms; most votes %d, re-score %.3f\n",
                obj.name.c_str(), static_cast<long>(res->stats.samples),
                static_cast<long>(res->stats.hypotheses), res->detections.size(), res->stats.ms,
                d.inliers, d.raw_score);
    EXPECT_EQ(d.object_id, obj.id);
    EXPECT_TRUE(PoseCorrect(d.pose, T, obj.surface.points)) << obj.name;
    EXPECT_LT((d.pose.translation() - T.translation()).norm(), 0.01) << obj.name;
  }
}

// Two copies of one object side by side: both are proposed (voting needs no random pair to
// land on one instance, and clusters keep the places apart).
TEST_F(PpfTest, FindsTwoInstancesOfOneObject) {
  const PpfRecognizer ppf(*library_, {});
  const SynthObject& drill = objects_->back();
  Eigen::Isometry3d a = Oblique(), b = Oblique();
  a.translation().x() -= 0.12;
  b.translation().x() += 0.12;
  b.rotate(Eigen::AngleAxisd(1.3, Eigen::Vector3d::UnitZ()));
  RenderObject ra, rb;
  ra.mesh = rb.mesh = &drill.mesh;
  ra.pose = a;
  rb.pose = b;
  auto img = Render({ra, rb}, Intrinsics::Default());
  ASSERT_TRUE(img.ok());
  auto f = SimulateSensor(*img, Intrinsics::Default(), SensorOptions::KinectV1(), 5);
  ASSERT_TRUE(f.ok()) << f.status();
  auto res = Recognize(ppf, *f, {drill.id}, 3);
  ASSERT_TRUE(res.ok()) << res.status();
  for (const auto& truth : {a, b}) {
    bool found = false;
    for (const auto& d : res->detections)
      found = found || PoseCorrect(d.pose, truth, drill.surface.points);
    EXPECT_TRUE(found) << "an instance at x = " << truth.translation().x()
                       << " has no correct candidate of " << res->detections.size();
  }
}

// Clutter: two frames of the clutter preset with its own eight desk objects (dense among
// unknown ones, the Kinect model). Each object at least half visible gets a correct
// candidate, but for one.
TEST(PpfClutterTest, ProposesMostObjectsOfClutterFrames) {
  auto desk = ProceduralObjects("desk");
  ASSERT_TRUE(desk.ok()) << desk.status();
  std::vector<SynthObject> objs;
  for (const auto& p : *desk) objs.push_back(testing::ToSynth(p));
  const std::vector<SynthObject>* objects_ = &objs;
  SceneGeneratorOptions g = SceneGeneratorOptions::ForPreset(ScenePreset::kClutter);
  g.frames = 2;
  g.seed = 31;
  auto spec = GenerateScene(*objects_, g);
  ASSERT_TRUE(spec.ok()) << spec.status();
  const PpfRecognizer ppf(LibraryOf(objs), {});
  int visible = 0, proposed = 0;
  for (int frame = 0; frame < g.frames; ++frame) {
    auto rf = RenderSceneFrame(*objects_, *spec, frame, g);
    ASSERT_TRUE(rf.ok()) << rf.status();
    auto scene = Preprocess(rf->frame, PreprocessOptions{});
    ASSERT_TRUE(scene.ok()) << scene.status();
    RecognitionRequest req;
    req.threads = 2;
    req.keep_overlapping = true;
    req.whole_scene = true;
    auto res = ppf.Recognize(scene->View(), req);
    ASSERT_TRUE(res.ok()) << res.status();
    for (const auto& gt : rf->gt) {
      if (gt.visib_fract < 0.5) continue;
      ++visible;
      const auto obj = std::find_if(objects_->begin(), objects_->end(),
                                    [&](const SynthObject& o) { return o.id == gt.object_id; });
      bool found = false;
      for (const auto& d : res->detections)
        found = found ||
                (d.object_id == gt.object_id && PoseCorrect(d.pose, gt.pose, obj->surface.points));
      proposed += found;
      std::printf("frame %d: %s %.2f visible: %s\n", frame, obj->name.c_str(), gt.visib_fract,
                  found ? "proposed" : "missed");
    }
  }
  std::printf("clutter frames: %d of %d instances >= 50 %% visible proposed\n", proposed, visible);
  ASSERT_GE(visible, 3);
  EXPECT_GE(proposed, visible - 1);
}

// The real frame (lmo_frame3, a Kinect v1 frame of a cluttered desk): the models built from
// the dataset's meshes as scenepose-train builds them; each object at least 79 % visible (the
// can, cat, driller, duck, glue bottle and hole punch) gets a correct candidate, but for one
// at most. ObjRecRANSAC proposed none of the eight here.
TEST(PpfRealFrameTest, ProposesTheVisibleObjectsOfLmoFrame3) {
  SKIP_WITHOUT_SHARED_DATA();
  const std::string root = testing::SharedData() + "/lmo_frame3";
  auto sources = DiscoverObjects(root + "/models");
  ASSERT_TRUE(sources.ok()) << sources.status();
  PpfLibrary lib;
  std::map<int, std::vector<Vec3f>> points;
  for (const auto& src : *sources) {
    auto g = LoadSource(src);
    ASSERT_TRUE(g.ok()) << g.status();
    auto surface = BuildSurface(*g, SurfaceOptions{});
    ASSERT_TRUE(surface.ok()) << surface.status();
    auto m = PpfModel::Build(src.id, *surface, Diameter(surface->points), {});
    ASSERT_TRUE(m.ok()) << m.status();
    lib[src.id] = {std::make_shared<const PpfModel>(*std::move(m)), src.name, src.symmetric};
    points[src.id] = surface->points;
  }
  auto ds = BopDataset::Open(root, "test");
  ASSERT_TRUE(ds.ok()) << ds.status();
  auto frame = ds->Read(ds->frames().front());
  ASSERT_TRUE(frame.ok()) << frame.status();
  auto scene = Preprocess(frame->frame, PreprocessOptions{});
  ASSERT_TRUE(scene.ok()) << scene.status();
  const PpfRecognizer ppf(lib, {});
  RecognitionRequest req;
  req.threads = 2;
  req.keep_overlapping = true;
  req.whole_scene = true;
  auto res = ppf.Recognize(scene->View(), req);
  ASSERT_TRUE(res.ok()) << res.status();
  int visible = 0, proposed = 0;
  for (const auto& gt : frame->gt) {
    if (gt.visib_fract < 0.79) continue;
    ++visible;
    bool found = false;
    for (const auto& d : res->detections)
      found = found ||
              (d.object_id == gt.object_id && PoseCorrect(d.pose, gt.pose, points[gt.object_id]));
    proposed += found;
    std::printf("object %d (%.2f visible): %s\n", gt.object_id, gt.visib_fract,
                found ? "proposed" : "missed");
  }
  std::printf("lmo_frame3: %d of %d proposed, %zu candidates, %.0f ms\n", proposed, visible,
              res->detections.size(), res->stats.ms);
  EXPECT_EQ(visible, 6);
  EXPECT_GE(proposed, visible - 1);
}

// Every random choice follows the seed; the thread count changes nothing.
TEST_F(PpfTest, SameSeedSameCandidatesOnAnyThreadCount) {
  const PpfRecognizer ppf(*library_, {});
  const SynthObject& obj = objects_->front();
  const Frame f = RenderAlone(obj, Oblique(), true);
  auto one = Recognize(ppf, f, {}, 11, 1);
  auto two = Recognize(ppf, f, {}, 11, 2);
  ASSERT_TRUE(one.ok() && two.ok());
  ASSERT_EQ(one->detections.size(), two->detections.size());
  for (size_t i = 0; i < one->detections.size(); ++i) {
    EXPECT_EQ(one->detections[i].object_id, two->detections[i].object_id);
    EXPECT_TRUE(one->detections[i].pose.isApprox(two->detections[i].pose, 1e-9)) << i;
  }
}

TEST_F(PpfTest, BadRequestsHaveClearErrors) {
  const PpfRecognizer ppf(*library_, {});
  const Frame f = RenderAlone(objects_->front(), Oblique(), false);
  EXPECT_EQ(Recognize(ppf, f, {999}, 1).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(Recognize(ppf, f, {}, 1, 0).status().code(), absl::StatusCode::kInvalidArgument);
  PreprocessOptions po;
  po.remove_support_plane = false;
  auto scene = Preprocess(f, po);
  ASSERT_TRUE(scene.ok());
  RecognitionRequest req;
  req.cancelled = [] { return true; };
  EXPECT_EQ(ppf.Recognize(scene->View(), req).status().code(), absl::StatusCode::kCancelled);
  ScratchBudget tiny(1000);
  RecognitionRequest small;
  small.scratch = &tiny;
  const auto r = ppf.Recognize(scene->View(), small);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kResourceExhausted) << r.status();
  EXPECT_EQ(tiny.used(), 0u);
  PpfOptions bad;
  bad.reference_stride = 0;
  EXPECT_EQ(PpfRecognizer(*library_, bad).Recognize(scene->View(), {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ppf.RawScore(scene->View(), 999, Oblique()).status().code(),
            absl::StatusCode::kInvalidArgument);
}

// A corrupt frame whose depths are finite but near zero (the pipeline fuzzer found one) put
// the scene sampling's stride beyond int; it is clamped to the image and the frame is answered.
TEST_F(PpfTest, NearZeroDepthsAreAnsweredWithoutOverflow) {
  const PpfRecognizer ppf(*library_, {});
  Frame f = RenderAlone(objects_->front(), Oblique(), false);
  for (float& z : f.depth.data) z = z > 0.0f ? 1e-30f : 0.0f;
  const auto r = Recognize(ppf, f, {}, 3);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->detections.empty());
}

// An empty class region (midlevel's calibration met one) samples to no points, and points
// without normals are an error.
TEST(PpfModelTest, NoPointsSampleToNoPointsAndMissingNormalsAreRefused) {
  auto none = SamplePpfPoints(OrientedPoints{}, 0.01, PpfModelOptions{});
  ASSERT_TRUE(none.ok()) << none.status();
  EXPECT_TRUE(none->empty());
  OrientedPoints bare;
  bare.points = {Vec3f(0, 0, 1), Vec3f(0.01f, 0, 1)};
  EXPECT_EQ(SamplePpfPoints(bare, 0.01, PpfModelOptions{}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

// Known answers of the quantities the table is built on.
TEST(PpfModelTest, AlphaQuantiserAndSpreadingKnownAnswers) {
  EXPECT_EQ(AlphaOf(Vec3f(0, 1, 0)), 0);
  EXPECT_EQ(AlphaOf(Vec3f(0, 0, -1)), 16384);  // a quarter turn about x brings it to +y
  EXPECT_EQ(AlphaOf(Vec3f(0, -1, 0)), 32768);
  EXPECT_NEAR(AlphaOf(Vec3f(0, 1, -1)), 8192, 2);
  const Vec3f n(0.3f, -0.5f, 0.8f);
  EXPECT_TRUE((RotationToX(n.normalized()) * n.normalized() - Vec3f::UnitX()).norm() < 1e-5);
  EXPECT_TRUE((RotationToX(-Vec3f::UnitX()) * -Vec3f::UnitX() - Vec3f::UnitX()).norm() < 1e-5);
  // Distance step 1 cm, diameter 10 cm: 11 distance bins; 30 angle bins, 15 for [0, pi].
  const PpfQuantizer q(0.01, 0.1, 30);
  EXPECT_EQ(q.distance_bins(), 11);
  EXPECT_EQ(q.feature_angle_bins(), 15);
  PpfKey key;
  // Two points 3.5 cm apart along x, normals along +z and along x: angles 90, 90 and 90 deg.
  ASSERT_TRUE(
      q.Quantize(Vec3f(0, 0, 0), Vec3f::UnitZ(), Vec3f(0.035f, 0, 0), Vec3f::UnitX(), &key));
  EXPECT_EQ(key.bin[0], 3);
  EXPECT_NEAR(key.frac[0], 0.5, 1e-4);
  EXPECT_EQ(key.bin[1], 7);  // 90 deg in 12-deg bins: [84, 96)
  EXPECT_EQ(key.bin[2], 0);  // the second normal along the line
  EXPECT_EQ(key.bin[3], 7);
  EXPECT_FALSE(q.Quantize(Vec3f(0, 0, 0), Vec3f::UnitZ(), Vec3f(0.2f, 0, 0), Vec3f::UnitZ(),
                          &key));  // beyond the diameter
  EXPECT_FALSE(q.Quantize(Vec3f(0, 0, 0), Vec3f::UnitZ(), Vec3f(0, 0, 0), Vec3f::UnitZ(),
                          &key));  // one point
}

// A model written and read back is the same model; a damaged file is an error, not a crash.
TEST_F(PpfTest, ModelFileRoundTripAndCorruption) {
  const PpfModel& m = *library_->begin()->second.model;
  const std::string dir = ::testing::TempDir() + "/ppf_io";
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/m.ppf";
  ASSERT_TRUE(m.Write(path).ok());
  auto back = PpfModel::Read(path);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->object_id(), m.object_id());
  EXPECT_EQ(back->pairs(), m.pairs());
  EXPECT_EQ(back->points().size(), m.points().size());
  EXPECT_EQ(back->refine_points().size(), m.refine_points().size());
  EXPECT_DOUBLE_EQ(back->diameter_m(), m.diameter_m());
  for (int c = 0; c < m.quantizer().cells(); c += 97) {
    ASSERT_EQ(back->end(c) - back->begin(c), m.end(c) - m.begin(c)) << c;
    for (auto *a = m.begin(c), *b = back->begin(c); a != m.end(c); ++a, ++b) {
      EXPECT_EQ(a->reference, b->reference);
      EXPECT_EQ(a->alpha, b->alpha);
    }
  }
  EXPECT_EQ(PpfModel::Read(dir + "/missing.ppf").status().code(), absl::StatusCode::kNotFound);
  const auto size = std::filesystem::file_size(path);
  for (const auto cut : {size_t{3}, size_t{60}, size / 2, size - 1}) {
    std::filesystem::copy_file(path, dir + "/cut.ppf",
                               std::filesystem::copy_options::overwrite_existing);
    std::filesystem::resize_file(dir + "/cut.ppf", cut);
    EXPECT_EQ(PpfModel::Read(dir + "/cut.ppf").status().code(), absl::StatusCode::kInvalidArgument)
        << cut;
  }
  {
    std::fstream f(dir + "/cut.ppf", std::ios::in | std::ios::out | std::ios::binary);
    f.write("XXXXXXXX", 8);  // not the magic
  }
  EXPECT_EQ(PpfModel::Read(dir + "/cut.ppf").status().code(), absl::StatusCode::kInvalidArgument);
  PpfModelOptions bad;
  bad.angle_bins = 31;
  EXPECT_EQ(PpfModel::Build(1, objects_->front().surface, 0.1, bad).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(PpfModel::Build(1, objects_->front().surface, 0.0, {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  OrientedPoints no_normals;
  no_normals.points = objects_->front().surface.points;
  EXPECT_EQ(PpfModel::Build(1, no_normals, 0.1, {}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace scenepose
