#include "registration/obj_rec_ransac.h"

#include <gtest/gtest.h>

#include <random>

#include "eval/pose_metric.h"
#include "pipeline/preprocess.h"
#include "registration/pcl_obj_rec_ransac.h"
#include "render/rasterizer.h"
#include "synth/sensor_model.h"
#include "test_support.h"

namespace scenepose {
namespace {

using testing::LibraryFor;
using testing::ProceduralSynthObjects;
using testing::RenderAlone;

absl::StatusOr<RecognitionResult> Recognize(const Recognizer& orr,
                                            const Frame& f,
                                            std::vector<int> ids,
                                            uint64_t seed,
                                            bool remove_plane = true,
                                            int threads = 2) {
  PreprocessOptions po;
  po.remove_support_plane = remove_plane;
  auto scene = Preprocess(f, po);
  if (!scene.ok()) return scene.status();
  RecognitionRequest req;
  req.object_ids = std::move(ids);
  req.seed = seed;
  req.threads = threads;
  return orr.Recognize(scene->View(), req);
}

class ObjRecRansacTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    objects_ = new std::vector<SynthObject>(ProceduralSynthObjects());
    library_ = new std::shared_ptr<const ModelLibrary>(LibraryFor(*objects_));
  }
  static void TearDownTestSuite() {
    delete objects_;
    delete library_;
  }
  static std::vector<SynthObject>* objects_;
  static std::shared_ptr<const ModelLibrary>* library_;
};
std::vector<SynthObject>* ObjRecRansacTest::objects_ = nullptr;
std::shared_ptr<const ModelLibrary>* ObjRecRansacTest::library_ = nullptr;

// Smallest known-answer case: one object, clean depth, no clutter, at a fixed oblique
// orientation (the link seen end-on along its z axis shows only a flat square, which has no
// non-coplanar pair at its pair width).
TEST_F(ObjRecRansacTest, FindsObjectAlone) {
  const ObjRecRansac orr(*library_, {});
  for (const auto& obj : *objects_) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = (Eigen::AngleAxisd(1.1, Eigen::Vector3d::UnitX()) *
                  Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY()))
                     .toRotationMatrix();
    T.translation() = Eigen::Vector3d(0.02, -0.03, 0.7);
    auto res = Recognize(orr, RenderAlone(obj, T), {obj.id}, 7, /*remove_plane=*/false);
    ASSERT_TRUE(res.ok()) << res.status();
    ASSERT_FALSE(res->detections.empty()) << obj.name << ": nothing found";
    const Detection& d = res->detections.front();
    std::printf("%s: samples %ld hypotheses %ld accepted %ld, %.0f ms\n", obj.name.c_str(),
                static_cast<long>(res->stats.samples), static_cast<long>(res->stats.hypotheses),
                static_cast<long>(res->stats.accepted), res->stats.ms);
    EXPECT_EQ(d.object_id, obj.id);
    EXPECT_TRUE(PoseCorrect(d.pose, T, obj.surface.points)) << obj.name;
    EXPECT_LT((d.pose.translation() - T.translation()).norm(), 0.01) << obj.name;
    EXPECT_GT(d.score, 0.7) << obj.name;
    EXPECT_LT(d.fit_error_m, 0.003) << obj.name;
  }
}

Eigen::Isometry3f Perturbed(const Eigen::Isometry3d& T,
                            double mm,
                            double deg,
                            const Eigen::Vector3d& axis) {
  Eigen::Isometry3d P = T;
  P.linear() =
      Eigen::AngleAxisd(deg * M_PI / 180.0, axis.normalized()).toRotationMatrix() * T.linear();
  P.translation() += 0.001 * mm * axis.normalized();
  return P.cast<float>();
}

// The RANSAC loop's quick test continued by the full one (Screen twice) counts exactly what
// one Evaluate of the full prefix counts, at the true pose and at poses off by a few
// millimetres and degrees; at the true pose nearly every expected point matches.
TEST_F(ObjRecRansacTest, ScreenContinuedCountsAsOneEvaluate) {
  const auto& obj = objects_->front();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(1.1, Eigen::Vector3d::UnitX()) *
                Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.02, -0.03, 0.7);
  const Frame f = RenderAlone(obj, T);
  const std::vector<uint8_t> all(f.depth.size(), 1);
  const SceneView view(f.intrinsics, f.depth, all, nullptr, 0.01);
  const OrientedPoints& pts = (*library_)->Find(obj.id)->test_points;
  ASSERT_GT(pts.size(), 250u);
  for (const Eigen::Isometry3f& P :
       {T.cast<float>(), Perturbed(T, 4, 3, {1, 2, 0}), Perturbed(T, 15, 20, {0, 1, 1})}) {
    std::vector<int> one, two;
    const PoseEvaluation e = view.Evaluate(pts, 250, P, &one);
    PoseEvaluation s;
    view.Screen(pts, 40, P, &s, &two);
    EXPECT_EQ(s.tested, 40);
    view.Screen(pts, 250, P, &s, &two);
    EXPECT_EQ(s.tested, e.tested);
    EXPECT_EQ(s.expected, e.expected);
    EXPECT_EQ(s.matched, e.matched);
    EXPECT_EQ(s.penalty, e.penalty);
    EXPECT_EQ(s.occluded, e.occluded);
    EXPECT_EQ(s.sum_sq_m2, 0.0);  // Screen leaves the residuals out
    EXPECT_EQ(one, two);
  }
  const PoseEvaluation at_truth = view.Evaluate(pts, pts.size(), T.cast<float>());
  EXPECT_GT(at_truth.score(), 0.95);
  EXPECT_LT(at_truth.rms_m(), 0.001);
}

// Projective point-to-plane ICP from 5 mm and 4 degrees off comes back to the rendered pose
// within a millimetre and half a degree.
TEST_F(ObjRecRansacTest, RefineReturnsToTheTruePose) {
  const auto& obj = objects_->front();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(0.9, Eigen::Vector3d::UnitX()) *
                Eigen::AngleAxisd(-0.5, Eigen::Vector3d::UnitZ()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(-0.01, 0.02, 0.75);
  const Frame f = RenderAlone(obj, T);
  const std::vector<uint8_t> all(f.depth.size(), 1);
  const SceneView view(f.intrinsics, f.depth, all, nullptr, 0.01);
  const OrientedPoints& pts = (*library_)->Find(obj.id)->test_points;
  for (const Eigen::Vector3d& axis :
       {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 1), Eigen::Vector3d(1, -1, 1)}) {
    const Eigen::Isometry3f R = view.Refine(pts, Perturbed(T, 5, 4, axis), 30);
    const Eigen::Isometry3d Rd = R.cast<double>();
    EXPECT_LT((Rd.translation() - T.translation()).norm(), 0.001) << axis.transpose();
    EXPECT_LT(Eigen::AngleAxisd(Rd.linear().transpose() * T.linear()).angle(), 0.5 * M_PI / 180.0)
        << axis.transpose();
  }
}

// Started at the true pose, ICP stays there: on clean and on Kinect-like depth every object
// settles within half a millimetre and 0.6 degrees of the rendered pose. (With a 2 cm
// correspondence gate throughout, the node settled 2 mm and 3.5 degrees off even on clean
// depth: pixels of its other faces within the gate pulled the fit.)
TEST_F(ObjRecRansacTest, RefineStaysAtTheTruePose) {
  for (const auto& obj : *objects_) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = (Eigen::AngleAxisd(0.9, Eigen::Vector3d::UnitX()) *
                  Eigen::AngleAxisd(-0.5, Eigen::Vector3d::UnitZ()))
                     .toRotationMatrix();
    T.translation() = Eigen::Vector3d(-0.01, 0.02, 0.75);
    RenderObject ro;
    ro.mesh = &obj.mesh;
    ro.pose = T;
    auto img = Render({ro}, Intrinsics::Default());
    ASSERT_TRUE(img.ok());
    for (const bool noisy : {false, true}) {
      Frame f;
      f.intrinsics = Intrinsics::Default();
      f.depth = img->depth;
      if (noisy) {
        auto sf = SimulateSensor(*img, f.intrinsics, SensorOptions{}, 3);
        ASSERT_TRUE(sf.ok()) << sf.status();
        f = *std::move(sf);
      }
      const std::vector<uint8_t> all(f.depth.size(), 1);
      const SceneView view(f.intrinsics, f.depth, all, nullptr, 0.01);
      const OrientedPoints& pts = (*library_)->Find(obj.id)->test_points;
      const Eigen::Isometry3d R = view.Refine(pts, T.cast<float>(), 10).cast<double>();
      EXPECT_LT((R.translation() - T.translation()).norm(), 0.0005)
          << obj.name << (noisy ? " noisy" : " clean");
      EXPECT_LT(Eigen::AngleAxisd(R.linear().transpose() * T.linear()).angle(), 0.6 * M_PI / 180.0)
          << obj.name << (noisy ? " noisy" : " clean");
    }
  }
}

// Random rotations on a table, with the plane removed: at least 9 of 10 seeded runs.
TEST_F(ObjRecRansacTest, RecoversRandomRotationsOnTable) {
  const ObjRecRansac orr(*library_, {});
  for (const auto& obj : *objects_) {
    int correct = 0;
    for (int run = 0; run < 10; ++run) {
      SceneGeneratorOptions so;
      so.min_objects = so.max_objects = 1;
      so.frames = 1;
      so.seed = 100 + run;
      so.sensor.depth_noise_at_1m = 0.0015;
      std::vector<SynthObject> one{obj};
      auto scene = GenerateScene(one, so);
      ASSERT_TRUE(scene.ok());
      auto frame = RenderSceneFrame(one, *scene, 0, so);
      ASSERT_TRUE(frame.ok());
      ASSERT_EQ(frame->gt.size(), 1u);
      auto res = Recognize(orr, frame->frame, {obj.id}, 1000 + run);
      ASSERT_TRUE(res.ok()) << res.status();
      if (!res->detections.empty() &&
          PoseCorrect(res->detections.front().pose, frame->gt[0].pose, obj.surface.points)) {
        ++correct;
      }
    }
    EXPECT_GE(correct, 9) << obj.name;
  }
}

TEST_F(ObjRecRansacTest, SameSeedSamePoses) {
  const ObjRecRansac orr(*library_, {});
  SceneGeneratorOptions so;
  so.frames = 1;
  so.seed = 5;
  auto scene = GenerateScene(*objects_, so);
  ASSERT_TRUE(scene.ok());
  auto frame = RenderSceneFrame(*objects_, *scene, 0, so);
  ASSERT_TRUE(frame.ok());
  auto a = Recognize(orr, frame->frame, {}, 42);
  auto b = Recognize(orr, frame->frame, {}, 42);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->detections.size(), b->detections.size());
  ASSERT_FALSE(a->detections.empty());
  for (size_t i = 0; i < a->detections.size(); ++i) {
    EXPECT_EQ(a->detections[i].object_id, b->detections[i].object_id);
    EXPECT_TRUE(a->detections[i].pose.isApprox(b->detections[i].pose, 1e-9));
  }
  // Nor on the thread count: samples are drawn per fixed chunk, refinement runs in fixed
  // batches, so 1, 2 and 4 threads give the same detections for one seed.
  for (int threads : {1, 4}) {
    auto c = Recognize(orr, frame->frame, {}, 42, true, threads);
    ASSERT_TRUE(c.ok()) << c.status();
    ASSERT_EQ(c->detections.size(), a->detections.size()) << threads << " threads";
    for (size_t i = 0; i < a->detections.size(); ++i) {
      EXPECT_EQ(c->detections[i].object_id, a->detections[i].object_id) << threads << " threads";
      EXPECT_TRUE(c->detections[i].pose.isApprox(a->detections[i].pose, 1e-9))
          << threads << " threads";
      EXPECT_EQ(c->detections[i].score, a->detections[i].score) << threads << " threads";
    }
  }
}

// With verification to follow, recognition returns every distinct refined pose, and a
// symmetric object's equivalent poses are not distinct: the node (a cube's 24 rotations) alone
// on clean depth comes back as one candidate when its model says it is symmetric, and as
// several copies of the one instance, each a symmetry of the truth, when it does not.
TEST_F(ObjRecRansacTest, ASymmetricObjectsEquivalentPosesAreOneCandidate) {
  const SynthObject& node = (*objects_)[1];
  ASSERT_EQ(node.name, "node");
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitX()) *
                Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitY()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.01, 0.02, 0.6);
  const Frame f = RenderAlone(node, T);
  auto scene = Preprocess(f, PreprocessOptions{.remove_support_plane = false});
  ASSERT_TRUE(scene.ok()) << scene.status();
  std::vector<Eigen::Isometry3d> symmetries{Eigen::Isometry3d::Identity()};
  for (const auto& S : CubeSymmetries()) symmetries.push_back(S);
  // The symmetry of the truth a pose is within 2 mm and 3 degrees of, or -1.
  auto equivalent = [&](const Eigen::Isometry3d& P) {
    for (size_t k = 0; k < symmetries.size(); ++k) {
      const Eigen::Isometry3d G = T * symmetries[k];
      if ((P.translation() - G.translation()).norm() < 0.002 &&
          Eigen::AngleAxisd(P.linear().transpose() * G.linear()).angle() < 3 * M_PI / 180)
        return static_cast<int>(k);
    }
    return -1;
  };
  int copies[2] = {0, 0}, total[2] = {0, 0};
  for (bool symmetric : {true, false}) {
    auto lib = ModelLibrary::Build({{node.id, node.name, node.surface, 0.0, symmetric}}, {});
    ASSERT_TRUE(lib.ok()) << lib.status();
    const ObjRecRansac orr(*lib, {});
    RecognitionRequest req;
    req.seed = 3;
    req.threads = 2;
    req.keep_overlapping = true;
    req.whole_scene = true;
    auto res = orr.Recognize(scene->View(), req);
    ASSERT_TRUE(res.ok()) << res.status();
    for (const auto& d : res->detections) {
      const int k = equivalent(d.pose);
      copies[symmetric ? 0 : 1] += k >= 0;
    }
    total[symmetric ? 0 : 1] = static_cast<int>(res->detections.size());
    std::printf("symmetric %d: %zu candidates, %d of them a symmetry of the truth\n", symmetric,
                res->detections.size(), copies[symmetric ? 0 : 1]);
    ASSERT_FALSE(res->detections.empty());
    EXPECT_GE(equivalent(res->detections.front().pose), 0) << "symmetric " << symmetric;
  }
  EXPECT_EQ(copies[0], 1);
  EXPECT_GE(copies[1], 2);
  EXPECT_LT(4 * total[0], total[1]);  // here 2 against 47
}

TEST_F(ObjRecRansacTest, UnknownObjectIdIsInvalid) {
  const ObjRecRansac orr(*library_, {});
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation().z() = 0.7;
  auto res = Recognize(orr, RenderAlone(objects_->front(), T), {999}, 1, false);
  EXPECT_EQ(res.status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace scenepose

namespace scenepose {
namespace {

// PCL's port behind the same interface. It seeds itself from the clock, so runs differ; the
// test asserts the contract (status codes, score range) and that it finds a lone object in
// at least 2 of 5 runs (it did in 2-3 of 3 runs in each of four trials here, so a failure of
// this bound means the port or our wrapper broke, not bad luck: about 0.2 % at p = 0.85).
TEST(PclObjRecRansacTest, FindsALoneObjectThroughTheSameInterface) {
  const auto objects = testing::ProceduralSynthObjects();
  std::vector<ModelInput> in;
  for (const auto& s : objects) in.push_back({s.id, s.name, s.surface, 0.0});
  auto pcl = PclObjRecRansac::Create(in, {});
  ASSERT_TRUE(pcl.ok()) << pcl.status();
  const SynthObject& drill = objects[3];
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(1.1, Eigen::Vector3d::UnitX()) *
                Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.02, -0.03, 0.7);
  const Frame f = RenderAlone(drill, T);
  int found = 0;
  for (int run = 0; run < 5; ++run) {
    auto res = Recognize(**pcl, f, {drill.id}, 1, /*remove_plane=*/false);
    ASSERT_TRUE(res.ok()) << res.status();
    for (const auto& d : res->detections) {
      EXPECT_GE(d.score, 0.0);
      EXPECT_LE(d.score, 1.0);
    }
    if (!res->detections.empty() &&
        PoseCorrect(res->detections.front().pose, T, drill.surface.points))
      ++found;
  }
  std::printf("PCL ObjRecRANSAC found the lone drill in %d of 5 runs\n", found);
  EXPECT_GE(found, 2);
  auto bad = Recognize(**pcl, f, {999}, 1, false);
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace scenepose
