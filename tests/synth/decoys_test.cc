// Decoys (synth/decoys.h): printed boxes read the right way up on every face, pictures have
// the scale they claim, each object's decoys carry the right object's appearance, and scenes
// place them as clutter that no ground truth names.
#include "synth/decoys.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "render/rasterizer.h"
#include "render/virtual_scan.h"
#include "synth/mesh_builder.h"
#include "synth/scene_generator.h"
#include "test_support.h"

namespace scenepose {
namespace {

constexpr Rgb8 kRed{255, 0, 0}, kGreen{0, 255, 0}, kBlue{0, 0, 255}, kWhite{255, 255, 255};

// A 2 x 2 print: red top-left, green top-right, blue bottom-left, white bottom-right.
std::shared_ptr<const ColorImage> Quadrants() {
  auto img = std::make_shared<ColorImage>(32, 32);
  for (int v = 0; v < 32; ++v)
    for (int u = 0; u < 32; ++u)
      img->at(u, v) = v < 16 ? (u < 16 ? kRed : kGreen) : (u < 16 ? kBlue : kWhite);
  return img;
}

// A vertex-coloured box object of one colour.
SynthObject BoxObject(int id, const Vec3f& size, Rgb8 color) {
  SynthObject s;
  s.id = id;
  s.name = "box" + std::to_string(id);
  s.mesh = MakeBox(size, Eigen::Isometry3f::Identity(), color);
  auto scan = ScanMesh(s.mesh, VirtualScanOptions{});
  EXPECT_TRUE(scan.ok()) << scan.status();
  s.surface = *scan;
  return s;
}

// The share of `image`'s pixels within 40 of `c` in every channel.
double Share(const ColorImage& image, Rgb8 c) {
  int n = 0;
  for (const Rgb8& p : image.data)
    n += std::abs(p.r - c.r) < 40 && std::abs(p.g - c.g) < 40 && std::abs(p.b - c.b) < 40;
  return static_cast<double>(n) / image.data.size();
}

TEST(PrintedBoxTest, EveryFaceShowsThePrintUprightAndUnmirrored) {
  const Mesh box =
      MakePrintedBox(Vec3f(0.2f, 0.2f, 0.2f), Eigen::Isometry3f::Identity(), Quadrants());
  ASSERT_TRUE(box.has_texture());
  ASSERT_TRUE(box.has_colors());
  RenderOptions ro;
  ro.shade = false;
  const Intrinsics k = Intrinsics::Default();
  // Each face seen head-on from outside, its second tangent axis up (MakeBox's (b, c) order).
  for (int a = 0; a < 3; ++a) {
    for (int s = -1; s <= 1; s += 2) {
      SCOPED_TRACE(::testing::Message() << "face " << (s > 0 ? "+" : "-") << "xyz"[a]);
      Eigen::Vector3d n = Eigen::Vector3d::Zero(), up = Eigen::Vector3d::Zero();
      n[a] = s;
      up[(a + 2) % 3] = 1;
      RenderObject r;
      r.mesh = &box;
      r.pose = LookAt(0.6 * n, Eigen::Vector3d::Zero(), up).inverse();
      auto out = Render({r}, k, ro);
      ASSERT_TRUE(out.ok()) << out.status();
      // The face spans about +-88 px around the image centre; sample its quadrants.
      const auto at = [&](int du, int dv) { return out->color.at(320 + du, 240 + dv); };
      const auto same = [](Rgb8 x, Rgb8 y) { return x.r == y.r && x.g == y.g && x.b == y.b; };
      EXPECT_TRUE(same(at(-40, -40), kRed));
      EXPECT_TRUE(same(at(40, -40), kGreen));
      EXPECT_TRUE(same(at(-40, 40), kBlue));
      EXPECT_TRUE(same(at(40, 40), kWhite));
    }
  }
}

TEST(PictureTest, APictureHasTheScaleItClaims) {
  SynthObject ball;
  ball.id = 1;
  const float radius = 0.05f;
  ball.mesh = MakeSphere(radius, Eigen::Isometry3f::Identity(), kRed, 32);
  for (const Eigen::Vector3d& dir :
       {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 1, 1).normalized()}) {
    auto p = PictureOf(ball, dir, 120);
    ASSERT_TRUE(p.ok()) << p.status();
    // The picture is the silhouette's box: 2 r across at its scale, the ball's bounding
    // sphere (r sqrt 3) making it 120 / sqrt 3 px.
    EXPECT_NEAR(p->image.width * p->metres_per_px, 2 * radius, 2 * p->metres_per_px);
    EXPECT_NEAR(p->image.width, 120 / std::sqrt(3.0), 2.0);
    EXPECT_NEAR(p->image.height, p->image.width, 1.0);
    // Red where the ball is, paper in the corners.
    EXPECT_GT(Share(p->image, kRed), 0.6);
    EXPECT_EQ(p->image.at(0, 0).g, 245);
  }
  EXPECT_EQ(PictureOf(ball, Eigen::Vector3d::Zero(), 120).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(PictureOf(SynthObject{}, Eigen::Vector3d::UnitZ(), 120).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(DecoysTest, EachObjectGetsABoxPrintedWithAnotherAndTwoCardsOfItself) {
  const std::vector<SynthObject> objects = {BoxObject(1, Vec3f(0.12f, 0.08f, 0.05f), kRed),
                                            BoxObject(2, Vec3f(0.06f, 0.06f, 0.15f), kBlue)};
  DecoyOptions o;
  o.seed = 5;
  auto d = MakeDecoys(objects, o);
  ASSERT_TRUE(d.ok()) << d.status();
  ASSERT_EQ(d->size(), 6u);
  for (size_t i = 0; i < 2; ++i) {
    SCOPED_TRACE(i);
    const Mesh& box = (*d)[3 * i].mesh;
    const Mesh& face = (*d)[3 * i + 1].mesh;
    const Mesh& card = (*d)[3 * i + 2].mesh;
    ASSERT_TRUE(box.has_texture() && face.has_texture() && card.has_texture());
    // The box: the object's extent, the other object's colour.
    const Vec3f extent = BoundingBox(objects[i].mesh.vertices).Extent();
    EXPECT_TRUE(BoundingBox(box.vertices).Extent().isApprox(extent, 1e-5));
    const Rgb8 own = i == 0 ? kRed : kBlue, other = i == 0 ? kBlue : kRed;
    EXPECT_GT(Share(*box.texture, other), 0.3);
    EXPECT_LT(Share(*box.texture, own), 0.01);
    // The face card: a side of the object at its own size (a crop of 60-100 % of it), in its
    // colour on paper.
    const Vec3f f = BoundingBox(face.vertices).Extent();
    EXPECT_NEAR(f.z(), o.card_thickness_m, 1e-6);
    std::vector<float> sides(extent.data(), extent.data() + 3), card_sides{f.x(), f.y()};
    std::sort(card_sides.begin(), card_sides.end());
    bool fits_a_side = false;
    for (int a = 0; a < 3; ++a) {
      std::vector<float> s2;
      for (int b = 0; b < 3; ++b)
        if (b != a) s2.push_back(sides[b]);
      std::sort(s2.begin(), s2.end());
      fits_a_side =
          fits_a_side ||
          (card_sides[0] <= s2[0] * 1.03f + 0.002f && card_sides[1] <= s2[1] * 1.03f + 0.002f &&
           card_sides[0] >= 0.55f * s2[0] && card_sides[1] >= 0.55f * s2[1]);
    }
    EXPECT_TRUE(fits_a_side) << f.transpose() << " vs " << extent.transpose();
    EXPECT_GT(Share(*face.texture, own), 0.3);
    EXPECT_LT(Share(*face.texture, other), 0.01);
    // The scaled card: thin, printed with the object's own colour.
    const Vec3f c = BoundingBox(card.vertices).Extent();
    EXPECT_NEAR(c.z(), o.card_thickness_m, 1e-6);
    EXPECT_GT(Share(*card.texture, own), 0.3);
    EXPECT_LT(Share(*card.texture, other), 0.01);
  }
  // Deterministic for a seed, different for another.
  auto again = MakeDecoys(objects, o);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ((*again)[2].mesh.vertices, (*d)[2].mesh.vertices);
  o.seed = 6;
  auto other = MakeDecoys(objects, o);
  ASSERT_TRUE(other.ok());
  EXPECT_NE((*other)[2].mesh.vertices, (*d)[2].mesh.vertices);
  // Bad options.
  o.min_crop = 0;
  EXPECT_EQ(MakeDecoys(objects, o).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(DecoysTest, ScenesPlaceDecoysAsClutterAndTiltObjectsWhenAsked) {
  const auto objects = testing::ProceduralSynthObjects();
  auto decoys = MakeDecoys(objects, DecoyOptions{});
  ASSERT_TRUE(decoys.ok()) << decoys.status();
  SceneGeneratorOptions g = SceneGeneratorOptions::ForPreset(ScenePreset::kTextured);
  g.seed = 3;
  g.frames = 1;
  g.decoys = *decoys;
  g.decoys_per_scene = 3;
  auto s = GenerateScene(objects, g);
  ASSERT_TRUE(s.ok()) << s.status();
  int placed = 0;
  for (const auto& d : s->distractors) placed += d.kind == "decoy";
  EXPECT_GE(placed, 2);
  EXPECT_LE(placed, 3);
  auto f = RenderSceneFrame(objects, *s, 0, g);
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_EQ(f->gt.size() <= s->objects.size(), true);  // decoys are no ground truth
  for (const auto& gt : f->gt) EXPECT_NE(gt.object_id, 0);
  // Resting objects have an axis straight up; leaning ones mostly do not.
  auto max_lean = [&](double tilt) {
    SceneGeneratorOptions t = SceneGeneratorOptions::ForPreset(ScenePreset::kTextured);
    t.max_tilt_deg = tilt;
    double worst = 0;
    for (uint64_t seed = 1; seed <= 4; ++seed) {
      t.seed = seed;
      auto sc = GenerateScene(objects, t);
      EXPECT_TRUE(sc.ok()) << sc.status();
      if (!sc.ok()) return -1.0;
      for (const auto& p : sc->objects) {
        // The angle between world up and the nearest object axis.
        const Eigen::Matrix3d R = p.object_to_world.linear();
        double best = 180;
        for (int a = 0; a < 3; ++a)
          best = std::min(best, std::acos(std::min(1.0, std::abs(R(2, a)))) * 180 / M_PI);
        worst = std::max(worst, best);
      }
    }
    return worst;
  };
  EXPECT_LT(max_lean(0), 1e-6);
  const double leaning = max_lean(30);
  EXPECT_GT(leaning, 5);
  EXPECT_LE(leaning, 30 + 1e-6);
  g.decoys_per_scene = -1;
  EXPECT_EQ(GenerateScene(objects, g).status().code(), absl::StatusCode::kInvalidArgument);
  g.decoys_per_scene = 0;
  g.max_tilt_deg = 91;
  EXPECT_EQ(GenerateScene(objects, g).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace scenepose
