#include <gtest/gtest.h>

#include <memory>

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

// A 0.2 m square facing the camera at 1 m, textured with four 32 x 32 blocks (red, green / blue,
// white from the image's top row down), texture coordinates the OpenGL way (v up).
Mesh TexturedSquare() {
  Mesh m;
  m.vertices = {{-0.1f, -0.1f, 1.0f}, {0.1f, -0.1f, 1.0f}, {0.1f, 0.1f, 1.0f}, {-0.1f, 0.1f, 1.0f}};
  m.uvs = {{0.f, 1.f}, {1.f, 1.f}, {1.f, 0.f}, {0.f, 0.f}};  // camera y down: the top is v = 1
  m.triangles = {{0, 2, 1}, {0, 3, 2}};
  auto tex = std::make_shared<ColorImage>(64, 64);
  for (int v = 0; v < 64; ++v)
    for (int u = 0; u < 64; ++u)
      tex->at(u, v) = v < 32 ? (u < 32 ? Rgb8{255, 0, 0} : Rgb8{0, 255, 0})
                             : (u < 32 ? Rgb8{0, 0, 255} : Rgb8{255, 255, 255});
  m.texture = tex;
  return m;
}

TEST(RasterizerTest, TexturedMeshesSampleTheirTextureTheRightWayUp) {
  const Mesh square = TexturedSquare();
  ASSERT_TRUE(square.has_texture());
  RenderObject r;
  r.mesh = &square;
  RenderOptions o;
  o.shade = false;
  auto img = Render({r}, Intrinsics::Default(), o);
  ASSERT_TRUE(img.ok()) << img.status();
  // The square spans 525 * 0.1 = 52.5 px either side of the centre; each quarter's middle lies
  // 26 px in.
  EXPECT_EQ(img->color.at(320 - 26, 240 - 26), (Rgb8{255, 0, 0}));
  EXPECT_EQ(img->color.at(320 + 26, 240 - 26), (Rgb8{0, 255, 0}));
  EXPECT_EQ(img->color.at(320 - 26, 240 + 26), (Rgb8{0, 0, 255}));
  EXPECT_EQ(img->color.at(320 + 26, 240 + 26), (Rgb8{255, 255, 255}));
  // On the seam of two blocks (pixel 320 is 0.5 px right of the centre, cx = 319.5, so 0.8 of
  // a texel into the green one), bilinear: a blend of red and green that sums to one.
  const Rgb8 seam = img->color.at(320, 240 - 26);
  EXPECT_GT(seam.r, 20);
  EXPECT_GT(seam.g, 20);
  EXPECT_NEAR(seam.r + seam.g, 255, 2);
  EXPECT_EQ(seam.b, 0);
  // Without the texture the vertex colours (here none: the default grey) are drawn.
  Mesh plain = square;
  plain.texture = nullptr;
  r.mesh = &plain;
  auto grey = Render({r}, Intrinsics::Default(), o);
  ASSERT_TRUE(grey.ok());
  EXPECT_EQ(grey->color.at(320 - 26, 240 - 26), r.default_color);
}

TEST(RasterizerTest, BakedTextureColoursAndAppendKeepOneTexture) {
  Mesh square = TexturedSquare();
  square.BakeTextureColors();
  ASSERT_TRUE(square.has_colors());
  EXPECT_EQ(square.colors[0], (Rgb8{255, 0, 0}));      // uv (0, 1): the texture's top left
  EXPECT_EQ(square.colors[2], (Rgb8{255, 255, 255}));  // uv (1, 0): its bottom right
  Mesh both = square;
  both.Append(square);  // the same texture: kept
  EXPECT_TRUE(both.has_texture());
  Mesh other = TexturedSquare();  // another texture image: uvs dropped, colours kept
  other.BakeTextureColors();
  both.Append(other);
  EXPECT_FALSE(both.has_texture());
  EXPECT_TRUE(both.has_colors());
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
