#include <gtest/gtest.h>

#include "render/rasterizer.h"
#include "render/virtual_scan.h"
#include "synth/mesh_builder.h"

namespace scenepose {
namespace {

Eigen::Isometry3d Translation(double x, double y, double z) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

TEST(RasterizerTest, BoxFaceDepthIsExact) {
  const Mesh box = MakeBox({0.2f, 0.2f, 0.2f}, At(0, 0, 0), Rgb8{200, 100, 50});
  RenderObject r;
  r.mesh = &box;
  r.pose = Translation(0.0, 0.0, 1.0);
  r.instance_id = 7;
  RenderOptions o;
  o.shade = false;
  auto img = Render({r}, Intrinsics::Default(), o);
  ASSERT_TRUE(img.ok()) << img.status();
  // Front face at z = 0.9 covers |x| <= 0.1 m: 525 * 0.1 / 0.9 = 58.3 px around the centre.
  EXPECT_NEAR(img->depth.at(320, 240), 0.9f, 1e-5);
  EXPECT_NEAR(img->depth.at(320 + 55, 240 - 55), 0.9f, 1e-5);
  EXPECT_EQ(img->depth.at(320 + 62, 240), 0.0f);
  EXPECT_EQ(img->instance.at(320, 240), 7);
  EXPECT_EQ(img->instance.at(0, 0), 0);
  EXPECT_EQ(img->color.at(320, 240), (Rgb8{200, 100, 50}));
  EXPECT_GT(img->normal.at(320, 240).dot(Vec3f(0, 0, -1)), 0.999f);
}

TEST(RasterizerTest, NearerObjectWinsTheDepthTest) {
  const Mesh a = MakeBox({0.1f, 0.1f, 0.1f}, At(0, 0, 0), Rgb8{255, 0, 0});
  const Mesh b = MakeBox({0.4f, 0.4f, 0.1f}, At(0, 0, 0), Rgb8{0, 255, 0});
  RenderObject near_obj{&a, nullptr, Translation(0, 0, 0.8), 1};
  RenderObject far_obj{&b, nullptr, Translation(0, 0, 1.2), 2};
  for (const auto& order : {std::vector<RenderObject>{near_obj, far_obj},
                            std::vector<RenderObject>{far_obj, near_obj}}) {
    auto img = Render(order, Intrinsics::Default());
    ASSERT_TRUE(img.ok());
    EXPECT_EQ(img->instance.at(320, 240), 1);
    EXPECT_NEAR(img->depth.at(320, 240), 0.75f, 1e-5);
    EXPECT_EQ(img->instance.at(320 + 80, 240), 2);  // the far box spans +-91 px
    EXPECT_NEAR(img->depth.at(320 + 80, 240), 1.15f, 1e-5);
  }
}

TEST(RasterizerTest, ClipsTrianglesBehindTheCamera) {
  // A floor quad reaching behind the camera: the visible part is still drawn, with the
  // exact plane depth.
  const Mesh floor = MakeBox({4.0f, 0.01f, 4.0f}, At(0, 0, 0), Rgb8{90, 90, 90});
  RenderObject r{&floor, nullptr, Translation(0, 0.5, 0), 1};
  auto img = Render({r}, Intrinsics::Default());
  ASSERT_TRUE(img.ok());
  // Row v sees y = 0.495 (top face) at depth z = 0.495 * 525 / (v - 239.5).
  const int v = 400;
  EXPECT_NEAR(img->depth.at(320, v), 0.495 * 525 / (v - 239.5), 1e-4);
  EXPECT_EQ(img->depth.at(320, 100), 0.0f);  // above the horizon
}

TEST(RasterizerTest, SplatsRenderAPointPlane) {
  OrientedPoints pts;
  for (float x = -0.1f; x <= 0.1f; x += 0.002f)
    for (float y = -0.1f; y <= 0.1f; y += 0.002f) {
      pts.points.emplace_back(x, y, 0.0f);
      pts.normals.emplace_back(0, 0, -1);
    }
  RenderObject r;
  r.points = &pts;
  r.pose = Translation(0, 0, 1.0);
  auto img = Render({r}, Intrinsics::Default());
  ASSERT_TRUE(img.ok());
  int holes = 0;
  for (int v = 200; v < 280; ++v)
    for (int u = 280; u < 360; ++u) {
      holes += img->depth.at(u, v) == 0.0f;
      if (img->depth.at(u, v) > 0) {
        EXPECT_NEAR(img->depth.at(u, v), 1.0f, 1e-5);
      }
    }
  EXPECT_EQ(holes, 0);
  // Seen from behind, outward-facing splats are culled.
  r.pose.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY()).toRotationMatrix();
  img = Render({r}, Intrinsics::Default());
  EXPECT_EQ(img->depth.at(320, 240), 0.0f);
}

TEST(RasterizerTest, RejectsBadInput) {
  const Mesh box = MakeBox({0.1f, 0.1f, 0.1f}, At(0, 0, 0), Rgb8{});
  RenderObject r{&box, nullptr, Translation(0, 0, 1), 0};
  EXPECT_EQ(Render({r}, Intrinsics::Default()).status().code(), absl::StatusCode::kInvalidArgument);
  RenderObject empty;
  EXPECT_EQ(Render({empty}, Intrinsics::Default()).status().code(),
            absl::StatusCode::kInvalidArgument);
  Mesh broken = box;
  broken.triangles.push_back({0, 1, 999});
  RenderObject b{&broken, nullptr, Translation(0, 0, 1), 1};
  EXPECT_EQ(Render({b}, Intrinsics::Default()).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(VirtualScanTest, ScanOfABoxHasOnlyOuterSurfaceWithOutwardNormals) {
  // Two overlapping boxes: the scan must not contain the faces buried inside the union.
  Mesh m = MakeBox({0.1f, 0.1f, 0.1f}, At(0, 0, 0), Rgb8{});
  m.Append(MakeBox({0.1f, 0.1f, 0.1f}, At(0.05f, 0, 0), Rgb8{}));
  auto scan = ScanMesh(m, VirtualScanOptions{});
  ASSERT_TRUE(scan.ok());
  ASSERT_GT(scan->size(), 1000u);
  for (size_t i = 0; i < scan->size(); ++i) {
    const Vec3f& p = scan->points[i];
    // Union spans x in [-0.05, 0.1]; every sample is on its boundary.
    const float dx = std::min(std::abs(p.x() + 0.05f), std::abs(p.x() - 0.1f));
    const float dy = std::abs(std::abs(p.y()) - 0.05f), dz = std::abs(std::abs(p.z()) - 0.05f);
    ASSERT_LT(std::min({dx, dy, dz}), 1e-3f) << p.transpose();
    const Vec3f centre(0.025f, 0, 0);
    EXPECT_GT(scan->normals[i].dot(p - centre), 0.0f);
  }
}

TEST(VirtualScanTest, OrientsFlippedPointNormalsOutward) {
  const Mesh box = MakeBox({0.1f, 0.06f, 0.08f}, At(0, 0, 0), Rgb8{});
  auto scan = ScanMesh(box, VirtualScanOptions{});
  ASSERT_TRUE(scan.ok());
  OrientedPoints flipped = *scan;
  for (size_t i = 0; i < flipped.size(); i += 2) flipped.normals[i] = -flipped.normals[i];
  auto seen = OrientNormalsByVisibility(&flipped, VirtualScanOptions{});
  ASSERT_TRUE(seen.ok());
  EXPECT_GT(*seen, static_cast<int>(0.95 * flipped.size()));
  size_t outward = 0;
  for (size_t i = 0; i < flipped.size(); ++i)
    outward += flipped.normals[i].dot(flipped.points[i]) > 0;
  EXPECT_GT(outward, static_cast<size_t>(0.98 * flipped.size()));
}

}  // namespace
}  // namespace scenepose
