#include "eval/pose_metric.h"

#include <gtest/gtest.h>

#include "geometry/surface_sampling.h"
#include "synth/hand_tools.h"
#include "synth/procedural_objects.h"

namespace scenepose {
namespace {

std::vector<Vec3f> PM(const Mesh& m) { return SampleSurface(m, {2000, 1})->points; }

Eigen::Isometry3d Pose(double angle, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  T.translation() = t;
  return T;
}

TEST(PoseCriterionTest, HandMadePoses) {
  const auto pm = PM(MakeLink());
  const Eigen::Isometry3d gt = Pose(0.3, {1, 1, 0}, {0.1, 0.0, 0.9});
  EXPECT_DOUBLE_EQ(PoseOverlap(gt, gt, pm, 0.01), 1.0);
  // 5 mm off: every point still has a partner within 1 cm.
  Eigen::Isometry3d near = gt;
  near.translation().x() += 0.005;
  EXPECT_TRUE(PoseCorrect(near, gt, pm));
  // 3 cm off along the long axis of a 24 cm bar is wrong.
  Eigen::Isometry3d off = gt;
  off.translation() += gt.linear() * Eigen::Vector3d(0.03, 0, 0);
  EXPECT_FALSE(PoseCorrect(off, gt, pm));
  // A quarter turn about a short axis is wrong.
  const Eigen::Isometry3d turned = gt * Pose(M_PI / 2, {1, 0, 0}, {0, 0, 0});
  EXPECT_FALSE(PoseCorrect(turned, gt, pm));
  // A quarter turn about the long axis of the square truss is counted correct: D is
  // symmetry-aware by construction and the link is nearly 4-fold symmetric (only the thinner
  // ring bars and one brace differ), so most points land within delta_D of the surface.
  const Eigen::Isometry3d rolled = gt * Pose(M_PI / 2, {0, 0, 1}, {0, 0, 0});
  const double d_rolled = PoseOverlap(rolled, gt, pm, 0.01);
  std::printf("D(link rolled 90 deg) = %.3f\n", d_rolled);
  EXPECT_GE(d_rolled, 0.7);
  EXPECT_LT(d_rolled, 1.0);
}

TEST(PoseCriterionTest, SymmetricNodeIsCorrectUnderItsSymmetry) {
  const auto pm = PM(MakeNode());
  const Eigen::Isometry3d gt = Pose(0.7, {0, 1, 1}, {0, 0.1, 0.8});
  for (const auto& axis :
       {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ()}) {
    const Eigen::Isometry3d sym = gt * Pose(M_PI / 2, axis, {0, 0, 0});
    EXPECT_TRUE(PoseCorrect(sym, gt, pm)) << axis.transpose();
    EXPECT_GT(AddError(sym, gt, pm, false), 0.01);  // plain ADD calls it wrong
    EXPECT_LT(AddError(sym, gt, pm, true), 0.002);  // ADD-S does not
  }
  // 45 degrees is not a symmetry, but at the paper's delta_D = 1 cm every point of a 5.5 cm
  // cube turned by 45 degrees still lies within 1 cm of its surface, so D cannot see it. With
  // a 2 mm tolerance (and P_M dense enough for it: 20000 samples, ~0.8 mm apart) the
  // symmetry still scores ~1 and the 45 degree turn does not.
  const Eigen::Isometry3d t45 = gt * Pose(M_PI / 4, Eigen::Vector3d::UnitZ(), {0, 0, 0});
  const Eigen::Isometry3d t90 = gt * Pose(M_PI / 2, Eigen::Vector3d::UnitZ(), {0, 0, 0});
  EXPECT_GT(PoseOverlap(t45, gt, pm, 0.01), 0.99);
  const auto dense = SampleSurface(MakeNode(), {20000, 2})->points;
  const double d45 = PoseOverlap(t45, gt, dense, 0.002), d90 = PoseOverlap(t90, gt, dense, 0.002);
  std::printf("delta 2 mm: D(node, 45 deg) = %.3f, D(node, 90 deg) = %.3f\n", d45, d90);
  EXPECT_GT(d90, 0.97);
  EXPECT_LT(d45, 0.7);
  // A 3 cm shift is wrong at 1 cm.
  Eigen::Isometry3d shifted = gt;
  shifted.translation().y() += 0.03;
  EXPECT_FALSE(PoseCorrect(shifted, gt, pm));
}

TEST(MatchFrameTest, GreedyByScoreOneMatchPerGroundTruth) {
  const auto pm = PM(MakeDrill());
  const std::map<int, std::vector<Vec3f>> models{{4, pm}};
  std::vector<GtInstance> gt(2);
  gt[0].object_id = gt[1].object_id = 4;
  gt[0].pose = Pose(0.1, {0, 0, 1}, {0.2, 0, 1});
  gt[1].pose = Pose(0.5, {0, 1, 0}, {-0.2, 0, 1});
  std::vector<Detection> pred(4);
  pred[0].object_id = 4;  // duplicate of gt[0], lower score
  pred[0].pose = gt[0].pose;
  pred[0].score = 0.5;
  pred[1].object_id = 4;  // gt[0]
  pred[1].pose = gt[0].pose;
  pred[1].score = 0.9;
  pred[2].object_id = 3;  // wrong object at gt[1]
  pred[2].pose = gt[1].pose;
  pred[2].score = 0.8;
  pred[3].object_id = 4;  // nowhere
  pred[3].pose = Pose(0, {0, 0, 1}, {0, 0.5, 2});
  pred[3].score = 0.7;
  const FrameMatch m = MatchFrame(pred, gt, models);
  EXPECT_EQ(m.tp, 1);
  EXPECT_EQ(m.matched_gt[1], 0);
  EXPECT_EQ(m.matched_gt[0], -1);
  EXPECT_EQ(m.matched_gt[2], -1);
  PrecisionRecall pr;
  pr.Add(m);
  EXPECT_DOUBLE_EQ(pr.precision(), 0.25);
  EXPECT_DOUBLE_EQ(pr.recall(), 0.5);
  EXPECT_NEAR(pr.f1(), 2 * 0.25 * 0.5 / 0.75, 1e-12);
}

}  // namespace
}  // namespace scenepose
