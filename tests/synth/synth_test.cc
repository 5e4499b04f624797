#include <gtest/gtest.h>

#include "synth/hand_tools.h"
#include "synth/procedural_objects.h"
#include "synth/scene_generator.h"
#include "test_support.h"

namespace scenepose {
namespace {

using testing::ProceduralSynthObjects;

TEST(ProceduralObjectsTest, FourDistinctCentredObjects) {
  const auto set = ProceduralObjectSet();
  ASSERT_EQ(set.size(), 4u);
  std::vector<double> diameters;
  for (const auto& o : set) {
    EXPECT_TRUE(o.mesh.has_colors()) << o.name;
    const Box3 b = BoundingBox(o.mesh.vertices);
    EXPECT_LT((0.5f * (b.min + b.max)).norm(), 1e-5) << o.name;
    diameters.push_back(Diameter(o.mesh.vertices));
  }
  EXPECT_NEAR(BoundingBox(set[0].mesh.vertices).Extent().z(), 0.24, 1e-5);  // link length
  EXPECT_LT(diameters[1], 0.08);                                            // node is small
  EXPECT_GT(diameters[2], 0.28);                                            // hammer is long
}

TEST(SceneGeneratorTest, DeterministicForASeed) {
  const auto objects = ProceduralSynthObjects();
  SceneGeneratorOptions o;
  o.seed = 11;
  auto a = GenerateScene(objects, o), b = GenerateScene(objects, o);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->objects.size(), b->objects.size());
  for (size_t i = 0; i < a->objects.size(); ++i) {
    EXPECT_EQ(a->objects[i].object_id, b->objects[i].object_id);
    EXPECT_TRUE(a->objects[i].object_to_world.isApprox(b->objects[i].object_to_world));
  }
  auto fa = RenderSceneFrame(objects, *a, 1, o), fb = RenderSceneFrame(objects, *b, 1, o);
  ASSERT_TRUE(fa.ok() && fb.ok());
  EXPECT_EQ(fa->frame.depth.data, fb->frame.depth.data);
  o.seed = 12;
  auto c = GenerateScene(objects, o);
  EXPECT_FALSE(c->objects[0].object_to_world.isApprox(a->objects[0].object_to_world));
}

TEST(SceneGeneratorTest, ObjectsRestOnTheTableWithoutInterpenetration) {
  const auto objects = ProceduralSynthObjects();
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    SceneGeneratorOptions o;
    o.seed = seed;
    o.min_objects = o.max_objects = 5;
    auto s = GenerateScene(objects, o);
    ASSERT_TRUE(s.ok());
    std::vector<std::vector<Eigen::Vector3d>> world;
    for (const auto& p : s->objects) {
      std::vector<Eigen::Vector3d> pts;
      double zmin = 1e9;
      for (const auto& q : objects[p.object_index].surface.points) {
        pts.push_back(p.object_to_world * q.cast<double>());
        zmin = std::min(zmin, pts.back().z());
      }
      EXPECT_NEAR(zmin, 0.0, 1e-9) << "resting on the table top";
      world.push_back(pts);
    }
    // Footprints are disjoint, so no two surfaces come closer than one grid cell in xy.
    for (size_t i = 0; i < world.size(); ++i)
      for (size_t j = i + 1; j < world.size(); ++j) {
        double best = 1e9;
        for (size_t a = 0; a < world[i].size(); a += 7)
          for (size_t b = 0; b < world[j].size(); b += 7)
            best = std::min(best, (world[i][a] - world[j][b]).head<2>().norm());
        EXPECT_GT(best, 0.003) << "seed " << seed << " objects " << i << ", " << j;
      }
  }
}

TEST(SceneGeneratorTest, GroundTruthAgreesWithTheRenderedLabels) {
  const auto objects = ProceduralSynthObjects();
  SceneGeneratorOptions o;
  o.seed = 4;
  auto s = GenerateScene(objects, o);
  ASSERT_TRUE(s.ok());
  auto f = RenderSceneFrame(objects, *s, 0, o);
  ASSERT_TRUE(f.ok());
  ASSERT_FALSE(f->gt.empty());
  const Intrinsics k = Intrinsics::Default();
  for (const auto& g : f->gt) {
    const auto& obj = objects[g.object_id - 1];
    ASSERT_EQ(obj.id, g.object_id);
    EXPECT_GE(g.visib_fract, 0.0);
    EXPECT_LE(g.visib_fract, 1.0);
    // Surface points of the object at its pose that the camera sees land on pixels with its
    // label and the same depth.
    int checked = 0, agree = 0;
    for (size_t i = 0; i < obj.surface.size(); i += 5) {
      const Eigen::Vector3d p = g.pose * obj.surface.points[i].cast<double>();
      const Eigen::Vector2d uv = k.Project(p);
      const int u = std::lround(uv.x()), v = std::lround(uv.y());
      if (!f->frame.depth.Contains(u, v)) continue;
      if (std::abs(f->frame.depth.at(u, v) - p.z()) > 0.002) continue;  // occluded or back
      ++checked;
      agree += f->labels.at(u, v) == g.object_id;
    }
    if (g.visib_fract > 0.2) {
      EXPECT_GT(checked, 50);
      EXPECT_GT(agree, 0.9 * checked) << obj.name;
    }
  }
}

TEST(SceneGeneratorTest, RejectsBadOptions) {
  const auto objects = ProceduralSynthObjects();
  SceneGeneratorOptions o;
  o.min_objects = 4;
  o.max_objects = 2;
  EXPECT_EQ(GenerateScene(objects, o).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(GenerateScene({}, SceneGeneratorOptions{}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace scenepose
