#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "geometry/depth_cloud.h"
#include "geometry/depth_normals.h"
#include "geometry/normals.h"
#include "geometry/support_plane.h"
#include "geometry/support_workspace.h"
#include "geometry/surface_sampling.h"
#include "geometry/voxel_grid.h"
#include "io/image_io.h"
#include "io/pcd_frame.h"
#include "synth/mesh_builder.h"
#include "test_support.h"

namespace scenepose {
namespace {

// Known answer: PCL's grabber wrote the PCD from this depth TIFF with fx = fy = 525,
// cx = 320, cy = 240 and 0.001 m per unit; our back-projection must agree within 1e-6 m.
TEST(DepthCloudTest, MatchesThePclGrabberOnTheRealKinectFrame) {
  SKIP_WITHOUT_SHARED_DATA();
  const std::string base = testing::SharedData() + "/kinect_frame/frame_20121214T142255.814212";
  auto depth = ReadDepthImage(base + "_depth.tiff", 0.001);
  ASSERT_TRUE(depth.ok()) << depth.status();
  auto pcd = LoadOrganizedPcd(base + ".pcd");
  ASSERT_TRUE(pcd.ok()) << pcd.status();
  const Intrinsics k{525, 525, 320, 240, 640, 480};
  auto cloud = BackProject(*depth, k);
  ASSERT_TRUE(cloud.ok());
  size_t compared = 0, invalid_agree = 0;
  double worst = 0.0;
  for (size_t i = 0; i < cloud->points.size(); ++i) {
    const Vec3f& ours = cloud->points[i];
    const Vec3f& theirs = pcd->cloud.points[i];
    if (!theirs.allFinite()) {
      invalid_agree += !cloud->valid(i);
      continue;
    }
    ASSERT_TRUE(cloud->valid(i)) << "pixel " << i;
    worst = std::max(worst, static_cast<double>((ours - theirs).cwiseAbs().maxCoeff()));
    ++compared;
  }
  EXPECT_GT(compared, 200000u);
  EXPECT_LT(worst, 1e-6);
  EXPECT_EQ(invalid_agree + compared, cloud->points.size());
}

TEST(DepthCloudTest, RejectsMismatchedIntrinsics) {
  DepthImage d(10, 10, 1.0f);
  EXPECT_EQ(BackProject(d, Intrinsics::Default()).status().code(),
            absl::StatusCode::kInvalidArgument);
  Intrinsics k{0, 525, 4.5, 4.5, 10, 10};
  EXPECT_EQ(BackProject(d, k).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(VoxelGridTest, OneCentroidPerCell) {
  OrientedPoints in;
  // Two cells of 1 cm: 8 points each, plus a NaN that must be skipped.
  for (int c = 0; c < 2; ++c)
    for (int i = 0; i < 8; ++i)
      in.points.emplace_back(0.001f + 0.002f * (i & 1) + 0.01f * c,
                             0.001f + 0.002f * ((i >> 1) & 1), 0.001f + 0.002f * (i >> 2));
  in.points.emplace_back(std::nanf(""), 0.0f, 0.0f);
  auto r = VoxelDownsample(in, {0.01});
  ASSERT_TRUE(r.ok());
  ASSERT_EQ(r->cloud.size(), 2u);
  EXPECT_LT((r->cloud.points[0] - Vec3f(0.002f, 0.002f, 0.002f)).norm(), 1e-6);
  EXPECT_LT((r->cloud.points[1] - Vec3f(0.012f, 0.002f, 0.002f)).norm(), 1e-6);
  EXPECT_EQ(VoxelDownsample(in, {0.0}).status().code(), absl::StatusCode::kInvalidArgument);
}

/// A 1 x 1 m table at z = 1 m seen from the camera, with a 10 cm box on it.
std::vector<Vec3f> PlaneAndBox(int* box_points) {
  std::vector<Vec3f> pts;
  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0.0f, 0.001f);
  for (float x = -0.5f; x <= 0.5f; x += 0.01f)
    for (float y = -0.5f; y <= 0.5f; y += 0.01f) pts.emplace_back(x, y, 1.0f + noise(rng));
  *box_points = 0;
  for (float x = -0.05f; x <= 0.05f; x += 0.005f)
    for (float y = -0.05f; y <= 0.05f; y += 0.005f) {
      pts.emplace_back(x, y, 0.9f);  // top face, 10 cm towards the camera
      ++*box_points;
    }
  return pts;
}

TEST(SupportPlaneTest, FindsTheTableAndKeepsTheBox) {
  int box = 0;
  const std::vector<Vec3f> pts = PlaneAndBox(&box);
  auto r = FindSupportPlane(pts, SupportPlaneOptions{});
  ASSERT_TRUE(r.ok());
  ASSERT_TRUE(r->found);
  EXPECT_GT(std::abs(r->normal.z()), 0.999f);
  EXPECT_LT(r->normal.z(), 0.0f);  // towards the camera
  EXPECT_NEAR(r->d, 1.0f, 0.003f);
  EXPECT_EQ(static_cast<int>(r->kept.size()), box);
  for (int i : r->kept) EXPECT_NEAR(pts[i].z(), 0.9f, 1e-6);
  // Same seed, same plane.
  auto again = FindSupportPlane(pts, SupportPlaneOptions{});
  EXPECT_EQ(again->kept, r->kept);
  // Refined on a subsample of 100 points: the same plane, and the inlier count and the kept
  // points still over all of them.
  SupportPlaneOptions sub;
  sub.max_fit_points = 100;
  ASSERT_LT(sub.max_fit_points * 10, static_cast<int>(pts.size()));
  auto s = FindSupportPlane(pts, sub);
  ASSERT_TRUE(s.ok() && s->found);
  EXPECT_NEAR(s->d, r->d, 1e-4f);
  EXPECT_GT(s->normal.dot(r->normal), 0.99999f);
  EXPECT_EQ(s->inliers, r->inliers);
  EXPECT_EQ(s->kept, r->kept);
  sub.max_fit_points = 99;
  EXPECT_EQ(FindSupportPlane(pts, sub).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(SupportWorkspaceTest, KeepsWhatStandsOnTheTableNotBesideOrAboveIt) {
  int box = 0;
  std::vector<Vec3f> pts = PlaneAndBox(&box);  // table z = 1 m, x and y in [-0.5, 0.5]
  // A shelf beside the table (outside its outline), a lamp arm high above it.
  const size_t beside = pts.size();
  for (float y = -0.2f; y <= 0.2f; y += 0.01f) pts.emplace_back(0.7f, y, 0.8f);
  const size_t high = pts.size();
  for (float x = -0.1f; x <= 0.1f; x += 0.01f)
    pts.emplace_back(x, 0.0f, 0.3f);  // 0.7 m above the table
  auto plane = FindSupportPlane(pts, SupportPlaneOptions{});
  ASSERT_TRUE(plane.ok() && plane->found);
  const SupportOutline outline = SupportOutline::Of(*plane, pts, 0.01);
  EXPECT_NEAR(outline.area_m2(), 1.0, 0.03);
  SupportWorkspaceOptions o;
  int kept_box = 0, kept_beside = 0, kept_high = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    const bool in = outline.Contains(pts[i], 0.01, o);
    if (i >= high) {
      kept_high += in;
    } else if (i >= beside) {
      kept_beside += in;
    } else if (std::abs(pts[i].z() - 0.9f) < 1e-6) {
      kept_box += in;
    } else {
      EXPECT_FALSE(in) << "the table itself is not above the table";
    }
  }
  EXPECT_EQ(kept_box, box);
  EXPECT_EQ(kept_beside, 0);
  EXPECT_EQ(kept_high, 0);
  // The margin: 2 cm past the edge is in with the default 3 cm, out with 1 cm.
  const Vec3f near_edge(0.52f, 0.0f, 0.95f);
  EXPECT_TRUE(outline.Contains(near_edge, 0.01, o));
  o.margin_m = 0.01;
  EXPECT_FALSE(outline.Contains(near_edge, 0.01, o));
  o.max_height_m = 0.8;
  EXPECT_TRUE(outline.Contains(Vec3f(0.0f, 0.0f, 0.3f), 0.01, o));
  // No plane: an empty outline contains nothing.
  EXPECT_FALSE(
      SupportOutline::Of(SupportPlaneResult{}, pts, 0.01).Contains(Vec3f(0, 0, 0.9f), 0.01, o));
  o.max_height_m = 0.0;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
}

TEST(SupportPlaneTest, NoPlaneIsAResultNotAnError) {
  std::vector<Vec3f> pts;
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(-1, 1);
  for (int i = 0; i < 2000; ++i) pts.emplace_back(u(rng), u(rng), 2 + u(rng));
  auto r = FindSupportPlane(pts, SupportPlaneOptions{});
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(r->found);
  EXPECT_EQ(r->kept.size(), pts.size());
  SupportPlaneOptions bad;
  bad.iterations = 0;
  EXPECT_EQ(FindSupportPlane(pts, bad).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(NormalsTest, PlaneNormalsFaceTheCamera) {
  std::vector<Vec3f> pts;
  for (float x = -0.1f; x <= 0.1f; x += 0.004f)
    for (float y = -0.1f; y <= 0.1f; y += 0.004f) pts.emplace_back(x, y, 0.8f + 0.5f * x);
  auto n = EstimateNormals(pts, {0.012, 2});
  ASSERT_TRUE(n.ok());
  const Vec3f expected = Vec3f(0.5f, 0.0f, -1.0f).normalized();
  for (const auto& v : *n) {
    ASSERT_TRUE(v.allFinite());
    EXPECT_GT(v.dot(expected), 0.999f);
  }
  // An isolated point has no normal.
  pts.emplace_back(5.0f, 5.0f, 5.0f);
  n = EstimateNormals(pts, {0.012, 1});
  EXPECT_FALSE(n->back().allFinite());
}

TEST(SurfaceSamplingTest, SamplesLieOnTheBoxWithOutwardNormals) {
  const Mesh box = MakeBox({0.2f, 0.1f, 0.05f}, At(0, 0, 0), Rgb8{10, 20, 30});
  auto s = SampleSurface(box, {3000, 9});
  ASSERT_TRUE(s.ok());
  ASSERT_EQ(s->size(), 3000u);
  int on_top = 0;
  for (size_t i = 0; i < s->size(); ++i) {
    const Vec3f& p = s->points[i];
    const Vec3f& n = s->normals[i];
    // On the surface: one coordinate at its half-extent, and the normal along that axis.
    const Eigen::Vector3f h(0.1f, 0.05f, 0.025f);
    const Eigen::Vector3f r = p.cwiseAbs().cwiseQuotient(h);
    int axis;
    EXPECT_NEAR(r.maxCoeff(&axis), 1.0f, 1e-4);
    EXPECT_NEAR(n[axis] * (p[axis] > 0 ? 1 : -1), 1.0f, 1e-5);
    on_top += axis == 2 && p.z() > 0;
    EXPECT_EQ(s->colors[i], (Rgb8{10, 20, 30}));
  }
  // Area-weighted: the top face is 0.02 of 0.035 m^2 total / 2 faces.
  EXPECT_NEAR(on_top / 3000.0, 0.02 / 0.07, 0.03);
}

// Depths that are finite but near zero (the pipeline fuzzer's input
// tests/fuzz/regressions/pipeline_near_zero_depth_normals) asked for a neighbourhood wider than
// int; it is bounded by the image and the frame is answered.
TEST(DepthNormalsTest, NearZeroDepthsAreBoundedByTheImage) {
  const Intrinsics k = Intrinsics::Default();
  DepthImage depth(k.width, k.height, 1e-12f);
  DepthNormalOptions o;
  o.stride_px = 64;
  auto r = DepthNormals(depth, k, {}, o);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_LE(r->points.size(), static_cast<size_t>((k.width / 64 + 1) * (k.height / 64 + 1)));
}

}  // namespace
}  // namespace scenepose
