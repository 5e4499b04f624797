#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "io/bop_dataset.h"
#include "io/image_io.h"
#include "render/rasterizer.h"
#include "synth/bop_writer.h"
#include "synth/clutter.h"
#include "synth/mesh_builder.h"
#include "synth/procedural_objects.h"
#include "synth/sensor_model.h"
#include "synth/sensor_stats.h"
#include "synth/training_views.h"
#include "test_support.h"

namespace scenepose {
namespace {
namespace fs = std::filesystem;

/// A wall facing the camera at `z` metres, rendered clean.
RenderResult Wall(double z) {
  static const Mesh wall = MakeBox({4.0f, 4.0f, 0.01f}, At(0, 0, 0), Rgb8{128, 128, 128});
  RenderObject r{&wall, nullptr, Eigen::Isometry3d(Eigen::Translation3d(0, 0, z + 0.005)), 1};
  return *Render({r}, Intrinsics::Default(), RenderOptions{});
}

TEST(SensorModelTest, DepthNoiseStdAtOneMetreMatchesTheSetting) {
  SensorOptions o = SensorOptions::Clean();
  o.depth_noise_at_1m = 0.003;
  for (double z : {1.0, 2.0}) {
    auto f = SimulateSensor(Wall(z), Intrinsics::Default(), o, 7);
    ASSERT_TRUE(f.ok()) << f.status();
    double sum = 0, sum2 = 0;
    int n = 0;
    for (float d : f->depth.data) {
      if (!(d > 0)) continue;
      sum += d;
      sum2 += d * d;
      ++n;
    }
    const double mean = sum / n, std = std::sqrt(sum2 / n - mean * mean);
    const double expected = 0.003 * z * z;  // grows with the square of range
    std::printf("z = %.1f m: noise std %.5f m (configured %.5f)\n", z, std, expected);
    EXPECT_NEAR(std, expected, 0.2 * expected);
    EXPECT_NEAR(mean, z, 1e-4);
  }
}

TEST(SensorModelTest, QuantisationStepsGrowWithRangeSquared) {
  SensorOptions o = SensorOptions::Clean();
  o.quantum_at_1m = 0.004;
  // A slanted plane spans a range of depths; at 2 m the distinct values are 16 mm apart.
  auto f = SimulateSensor(Wall(2.0), Intrinsics::Default(), o, 1);
  ASSERT_TRUE(f.ok());
  const float q = 0.004f * 4.0f;
  for (size_t i = 0; i < f->depth.size(); i += 997) {
    const float d = f->depth.data[i];
    EXPECT_NEAR(std::round(d / q) * q, d, 1e-5);
  }
}

TEST(SensorModelTest, DropsGrazingAndEdgePixelsAndChangesIllumination) {
  const Mesh floor = MakeBox({4.0f, 0.01f, 8.0f}, At(0, 0, 0), Rgb8{100, 100, 100});
  RenderObject r{&floor, nullptr, Eigen::Isometry3d(Eigen::Translation3d(0, 0.3, 3.5)), 1};
  const RenderResult img = *Render({r}, Intrinsics::Default());
  SensorOptions o = SensorOptions::Clean();
  auto clean = SimulateSensor(img, Intrinsics::Default(), o, 1);
  o.max_incidence_deg = 80;  // the floor far away is seen at grazing angles
  auto grazing = SimulateSensor(img, Intrinsics::Default(), o, 1);
  ASSERT_TRUE(clean.ok() && grazing.ok());
  EXPECT_LT(grazing->ValidDepthCount(), clean->ValidDepthCount());
  o = SensorOptions::Clean();
  o.edge_dropout = 1.0;  // the floor's far edge against empty space loses its pixels
  auto edges = SimulateSensor(img, Intrinsics::Default(), o, 1);
  EXPECT_LT(edges->ValidDepthCount(), clean->ValidDepthCount());
  o = SensorOptions::Clean();
  o.gain_jitter = 0.3;
  o.temperature_jitter = 0.2;
  auto a = SimulateSensor(img, Intrinsics::Default(), o, 1),
       b = SimulateSensor(img, Intrinsics::Default(), o, 2);
  const Rgb8 ca = a->color.at(320, 400), cb = b->color.at(320, 400);
  EXPECT_FALSE(ca == cb) << "frames with different seeds see different illumination";
  EXPECT_EQ(clean->color.at(320, 400), img.color.at(320, 400));
  SensorOptions bad;
  bad.edge_dropout = 2;
  EXPECT_EQ(SimulateSensor(img, Intrinsics::Default(), bad, 1).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(ObjectSetsTest, SetsCoverWhatThePapersTest) {
  auto ln66 = ProceduralObjects("ln66");
  ASSERT_TRUE(ln66.ok());
  EXPECT_EQ(ln66->size(), 2u);
  auto tools = ProceduralObjects("jhuscene");
  ASSERT_TRUE(tools.ok());
  ASSERT_EQ(tools->size(), 10u);
  std::set<std::string> names;
  for (const auto& t : *tools) names.insert(t.name);
  for (const char* n : {"drill", "drill_b", "hammer", "mallet"}) EXPECT_TRUE(names.count(n)) << n;
  auto textured = ProceduralObjects("textured");
  ASSERT_TRUE(textured.ok());
  EXPECT_GE(textured->size(), 8u);
  // Each textured object carries a rich label: many distinct colours.
  for (const auto& t : *textured) {
    std::set<int> colours;
    for (const auto& c : t.mesh.colors) colours.insert(c.r << 16 | c.g << 8 | c.b);
    EXPECT_GT(colours.size(), 8u) << t.name;
  }
  auto all = ProceduralObjects("all");
  EXPECT_EQ(all->size(), ln66->size() + tools->size() + textured->size());
  std::set<int> ids;
  for (const auto& o : *all) EXPECT_TRUE(ids.insert(o.id).second) << "duplicate id " << o.id;
  EXPECT_EQ(ProceduralObjects("toys").status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ScenePresetsTest, Ln66StacksWithoutInterpenetrationAndRemovesTheBackground) {
  std::vector<SynthObject> objects;
  const auto set = ProceduralObjects("ln66");  // kept alive: *temporary would dangle in range-for
  for (const auto& p : *set) objects.push_back(testing::ToSynth(p));
  int stacked = 0;
  for (uint64_t seed = 1; seed <= 4; ++seed) {
    SceneGeneratorOptions o = SceneGeneratorOptions::ForPreset(ScenePreset::kLn66);
    o.seed = seed;
    o.frames = 1;
    auto s = GenerateScene(objects, o);
    ASSERT_TRUE(s.ok()) << s.status();
    EXPECT_GE(s->objects.size(), 4u);
    // The height-map drop's invariant: in every footprint cell two objects share, the one
    // placed later lies wholly above the earlier one (touching allowed, never inside).
    using Column = std::map<std::pair<int, int>, std::pair<double, double>>;  // cell -> z range
    std::vector<Column> columns;
    const double inv = 1.0 / o.footprint_cell_m;
    for (const auto& p : s->objects) {
      Column c;
      double zmin = 1e9;
      for (const auto& q : objects[p.object_index].surface.points) {
        const Eigen::Vector3d w = p.object_to_world * q.cast<double>();
        zmin = std::min(zmin, w.z());
        const auto key = std::make_pair(static_cast<int>(std::floor(w.x() * inv)),
                                        static_cast<int>(std::floor(w.y() * inv)));
        auto [it, fresh] = c.emplace(key, std::make_pair(w.z(), w.z()));
        if (!fresh)
          it->second = {std::min(it->second.first, w.z()), std::max(it->second.second, w.z())};
      }
      EXPECT_GE(zmin, -1e-9);
      stacked += zmin > 0.01;
      columns.push_back(std::move(c));
    }
    for (size_t i = 0; i < columns.size(); ++i)
      for (size_t j = i + 1; j < columns.size(); ++j)
        for (const auto& [cell, zj] : columns[j]) {
          auto it = columns[i].find(cell);
          if (it != columns[i].end()) {
            ASSERT_GE(zj.first, it->second.second - 1e-6)
                << "seed " << seed << ": object " << j << " dips into " << i;
          }
        }
    auto f = RenderSceneFrame(objects, *s, 0, o);
    ASSERT_TRUE(f.ok());
    for (size_t p = 0; p < f->labels.size(); ++p) {
      if (f->labels.data[p] == 0) {
        ASSERT_EQ(f->frame.depth.data[p], 0.0f) << "background depth left at " << p;
      }
    }
  }
  EXPECT_GT(stacked, 0) << "LN-66 scenes stack parts";
}

TEST(ScenePresetsTest, JhuSceneUsesItsEnvironmentsAndClutter) {
  std::vector<SynthObject> objects;
  const auto set = ProceduralObjects("jhuscene");
  for (const auto& p : *set) objects.push_back(testing::ToSynth(p));
  for (const auto& env : JhuSceneEnvironments()) {
    SceneGeneratorOptions o = SceneGeneratorOptions::ForPreset(ScenePreset::kJhuScene);
    o.environment = env;
    o.frames = 2;
    o.seed = 3;
    auto s = GenerateScene(objects, o);
    ASSERT_TRUE(s.ok()) << env << ": " << s.status();
    EXPECT_EQ(s->environment.name, env);
    EXPECT_GE(s->objects.size(), 3u) << env;
    EXPECT_GE(s->distractors.size(), 1u) << env;
    std::set<int> ids;
    for (const auto& p : s->objects)
      EXPECT_TRUE(ids.insert(p.object_id).second) << "tools do not repeat";
    auto f = RenderSceneFrame(objects, *s, 1, o);
    ASSERT_TRUE(f.ok());
    EXPECT_GE(f->gt.size(), 2u) << env;
  }
}

// `scenepose-synth scenes --preset jhuscene --scenes 50 --frames 2 --seed 52`, scene 13: its
// first camera stood behind one of robot_platform's uprights, closer than the sensor's range,
// and the frame held no depth at all (the evaluator stopped on it). Every camera of a sweep
// must see the objects now.
TEST(ScenePresetsTest, NoCameraOfASweepStandsBehindTheEnvironment) {
  std::vector<SynthObject> objects;
  const auto set = ProceduralObjects("jhuscene");
  for (const auto& p : *set) objects.push_back(testing::ToSynth(p));
  SceneGeneratorOptions o = SceneGeneratorOptions::ForPreset(ScenePreset::kJhuScene);
  o.frames = 2;
  o.environment = "robot_platform";
  o.seed = 52 * 7919 + 13;
  auto s = GenerateScene(objects, o);
  ASSERT_TRUE(s.ok()) << s.status();
  for (int i = 0; i < 2; ++i) {
    auto f = RenderSceneFrame(objects, *s, i, o);
    ASSERT_TRUE(f.ok()) << f.status();
    EXPECT_GT(f->frame.ValidDepthCount(), f->frame.depth.size() / 3) << "frame " << i;
    double visible = 0;
    for (const auto& g : f->gt) visible = std::max(visible, g.visib_fract);
    EXPECT_GT(visible, 0.3) << "frame " << i;
  }
}

TEST(ScenePresetsTest, ClutterHidesTheKnownObjectsAmongMoreUnknownOnesSeenByAKinect) {
  std::vector<SynthObject> objects;
  const auto set = ProceduralObjects("desk");
  ASSERT_TRUE(set.ok());
  ASSERT_EQ(set->size(), 8u);
  for (const auto& p : *set) objects.push_back(testing::ToSynth(p));
  // Unknown procedural objects: none known by name, none a look-alike (drill_b of the drill).
  const auto unknown = UnknownProceduralObjects(objects);
  const auto all = ProceduralObjects("all");
  EXPECT_LT(unknown.size(), all->size() - objects.size()) << "look-alikes are left out too";
  EXPECT_GT(unknown.size(), 4u);
  SceneGeneratorOptions o = SceneGeneratorOptions::ForPreset(ScenePreset::kClutter);
  o.frames = 1;
  o.seed = 5;
  auto s = GenerateScene(objects, o);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->environment.name, "cluttered_desk");
  EXPECT_GE(s->objects.size(), 5u);
  EXPECT_GE(s->distractors.size(), s->objects.size())
      << "at least as many unknown objects as known ones";
  std::set<std::string> kinds;
  for (const auto& d : s->distractors) kinds.insert(d.kind);
  EXPECT_GE(kinds.size(), 3u);
  // The camera 0.6-1.2 m from the objects' centre, looking down 30-70 degrees (+ jitter).
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const auto& p : s->objects) centre += p.object_to_world.translation();
  centre /= static_cast<double>(s->objects.size());
  const Eigen::Isometry3d& cam = s->camera_to_world[0];
  const double dist = (cam.translation() - centre).norm();
  const double down = std::asin(-(cam.linear() * Eigen::Vector3d::UnitZ()).z()) * 180 / M_PI;
  EXPECT_GT(dist, 0.55);
  EXPECT_LT(dist, 1.3);
  EXPECT_GT(down, 25.0);
  EXPECT_LT(down, 75.0);
  auto f = RenderSceneFrame(objects, *s, 0, o);
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_GE(f->gt.size(), 4u);
  int occluded = 0;
  for (const auto& g : f->gt) occluded += g.visib_fract < 0.9;
  EXPECT_GE(occluded, 1) << "dense: some known objects are partly hidden";
  // Structured light: depth goes missing near depth edges (shadows, ragged edges), far more
  // than with a clean sensor on the same scene.
  auto stats = MeasureSensorStats(f->frame.depth, f->frame.intrinsics);
  SceneGeneratorOptions clean_options = o;
  clean_options.sensor = SensorOptions::Clean();
  auto clean = RenderSceneFrame(objects, *s, 0, clean_options);
  auto clean_stats = MeasureSensorStats(clean->frame.depth, clean->frame.intrinsics);
  ASSERT_TRUE(stats.ok() && clean_stats.ok());
  EXPECT_GT(stats->edge_missing_fraction, clean_stats->edge_missing_fraction + 0.02);
  // Deterministic for a seed.
  auto again = RenderSceneFrame(objects, *GenerateScene(objects, o), 0, o);
  EXPECT_EQ(again->frame.depth.data, f->frame.depth.data);
}

TEST(ScenePresetsTest, ClutterPlacesAPartialScanThatHasNoUndersideToStackOn) {
  // A real object's model cut out of one sensor frame is one slanted surface (the milk carton
  // of ../shared/data): a 10 cm patch whose normal is (1, 1, 1) / sqrt(3). In every resting
  // orientation only a thin strip of it touches the table, so it never passes the stacking
  // test's 30 % contact; it must still find a free place on the desk.
  SynthObject patch;
  patch.id = 1;
  patch.name = "partial_scan";
  const Eigen::Vector3d n = Eigen::Vector3d::Ones().normalized();
  const Eigen::Vector3d u = n.cross(Eigen::Vector3d::UnitX()).normalized(), v = n.cross(u);
  for (int i = 0; i <= 40; ++i)
    for (int j = 0; j <= 40; ++j) {
      const Eigen::Vector3d p = 0.1 * ((i / 40.0 - 0.5) * u + (j / 40.0 - 0.5) * v);
      patch.points.points.push_back(p.cast<float>());
      patch.points.normals.push_back(n.cast<float>());
    }
  patch.surface = patch.points;
  SceneGeneratorOptions o = SceneGeneratorOptions::ForPreset(ScenePreset::kClutter);
  o.frames = 1;
  for (uint64_t seed : {3u, 4u}) {
    o.seed = seed;
    auto s = GenerateScene({patch}, o);
    ASSERT_TRUE(s.ok()) << s.status();
    ASSERT_EQ(s->objects.size(), 1u);
    EXPECT_NEAR(s->objects[0].object_to_world.translation().z(), 0.0, 0.1)
        << "on the table, not on clutter";
    EXPECT_GE(s->distractors.size(), 2u);
  }
}

TEST(TrainingViewsTest, TurntableRingsAndBackgroundViews) {
  const SynthObject drill = testing::ToSynth(ProceduralObjectSet()[3]);
  TrainingViewOptions o;
  o.azimuths = 4;
  o.random_views = 2;
  o.background_views = 2;
  auto views = RenderTrainingViews(drill, o);
  ASSERT_TRUE(views.ok()) << views.status();
  ASSERT_EQ(views->size(), 3u * 4u + 2u);
  for (const auto& v : *views) {
    ASSERT_EQ(v.gt.size(), 1u);
    EXPECT_EQ(v.gt[0].object_id, drill.id);
    EXPECT_GT(v.gt[0].visib_fract, 0.95);
  }
  // The first ring is at 30 degrees elevation: the optical axis points 30 degrees down.
  const Eigen::Vector3d axis_in_object =
      (*views)[0].gt[0].pose.inverse().linear() * Eigen::Vector3d::UnitZ();
  EXPECT_NEAR(std::asin(-axis_in_object.z()) * 180 / M_PI, 30.0, 0.5);
  auto bg = RenderBackgroundViews("shelf", o, {drill});
  ASSERT_TRUE(bg.ok()) << bg.status();
  ASSERT_EQ(bg->size(), 2u);
  EXPECT_TRUE((*bg)[0].gt.empty());
  EXPECT_GT((*bg)[0].frame.ValidDepthCount(), 10000u);
  for (int32_t l : (*bg)[0].labels.data) ASSERT_EQ(l, 0) << "no known object in a background view";
  // Unknown objects stand in the background views (a learned background class must see
  // unknown things); without them only the environment's props do.
  TrainingViewOptions bare = o;
  bare.background_unknown_objects = 0;
  auto empty = RenderBackgroundViews("shelf", bare, {drill});
  ASSERT_TRUE(empty.ok());
  int differ = 0;
  for (size_t i = 0; i < empty->at(0).frame.depth.size(); ++i)
    differ += std::abs(empty->at(0).frame.depth.data[i] - (*bg)[0].frame.depth.data[i]) > 0.02f;
  EXPECT_GT(differ, 3000);
}

TEST(BopWriterTest, MasksAndGtInfoRoundTrip) {
  const fs::path root =
      fs::temp_directory_path() / ("scenepose_bopw_" + std::to_string(::getpid()));
  fs::remove_all(root);
  const auto objects = testing::ProceduralSynthObjects();
  SceneGeneratorOptions o;
  o.seed = 9;
  o.frames = 1;
  auto s = GenerateScene(objects, o);
  auto f = RenderSceneFrame(objects, *s, 0, o);
  ASSERT_TRUE(f.ok());
  BopSceneWriter w(root.string(), (root / "test").string(), 1);
  w.SetInfo("preset", "table");
  ASSERT_TRUE(w.Add(0, *f).ok());
  ASSERT_TRUE(w.Finish().ok());
  std::ifstream in(root / "test" / "000001" / "scene_gt_info.json");
  const auto info = nlohmann::json::parse(in)["0"];
  ASSERT_EQ(info.size(), f->gt.size());
  for (size_t i = 0; i < f->gt.size(); ++i) {
    EXPECT_EQ(info[i]["px_count_visib"].get<int>(), f->gt_info[i].px_count_visib);
    EXPECT_EQ(info[i]["bbox_visib"].size(), 4u);
    const std::string name = "000000_" + BopId(static_cast<int>(i)) + ".png";
    auto mask = ReadLabelPng((root / "test" / "000001" / "mask_visib" / name).string());
    ASSERT_TRUE(mask.ok()) << mask.status();
    int on = 0;
    for (int v : mask->data) on += v == 255;
    EXPECT_EQ(on, f->gt_info[i].px_count_visib);
  }
  auto ds = BopDataset::Open(root.string());
  ASSERT_TRUE(ds.ok());
  auto back = ds->Read(ds->frames()[0]);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->labels.data, f->labels.data);
  fs::remove_all(root);
}

// Camera poses (issue 28): the reported pose is the true one moved by the requested error
// (RMS over frames near the setting, seeded), the BOP files carry both (cam_R_w2c and
// cam_R_w2c_true) and read back; orbit keeps one elevation and distance, random does not;
// a corrupt cam_R_w2c is INVALID_ARGUMENT naming the file.
TEST(CameraTrajectoryTest, TrajectoriesAndNoisyPosesRoundTripThroughBop) {
  const fs::path root =
      fs::temp_directory_path() / ("scenepose_traj_" + std::to_string(::getpid()));
  fs::remove_all(root);
  const auto objects = testing::ProceduralSynthObjects();
  SceneGeneratorOptions o;
  o.seed = 5;
  o.frames = 12;
  o.camera_pose_noise_m = 0.005;
  o.camera_pose_noise_deg = 1.0;
  for (auto t : {CameraTrajectory::kOrbit, CameraTrajectory::kRandom}) {
    o.trajectory = t;
    o.jitter_deg = 0.0;
    auto s = GenerateScene(objects, o);
    ASSERT_TRUE(s.ok()) << s.status();
    std::set<long> heights;
    for (const auto& c : s->camera_to_world) heights.insert(std::lround(c.translation().z() * 1e4));
    if (t == CameraTrajectory::kOrbit) {
      EXPECT_EQ(heights.size(), 1u) << "an orbit keeps one elevation and distance";
    } else {
      EXPECT_GT(heights.size(), 6u);
    }
  }
  o.trajectory = CameraTrajectory::kArc;
  o.jitter_deg = 4.0;
  auto s = GenerateScene(objects, o);
  ASSERT_TRUE(s.ok());
  BopSceneWriter w(root.string(), (root / "test").string(), 1);
  double sum_t = 0.0, sum_r = 0.0;
  std::vector<RenderedFrame> frames;
  for (int i = 0; i < o.frames; ++i) {
    auto f = RenderSceneFrame(objects, *s, i, o);
    ASSERT_TRUE(f.ok());
    ASSERT_TRUE(f->frame.camera_to_world.has_value());
    EXPECT_TRUE(f->true_camera_to_world.isApprox(s->camera_to_world[i], 1e-12));
    const Eigen::Isometry3d e = f->true_camera_to_world.inverse() * *f->frame.camera_to_world;
    sum_r += std::pow(Eigen::AngleAxisd(e.rotation()).angle() * 180.0 / M_PI, 2);
    sum_t += (f->frame.camera_to_world->translation() - f->true_camera_to_world.translation())
                 .squaredNorm();
    ASSERT_TRUE(w.Add(i, *f).ok());
    frames.push_back(*std::move(f));
  }
  EXPECT_NEAR(std::sqrt(sum_t / o.frames), 0.005, 0.0025);
  EXPECT_NEAR(std::sqrt(sum_r / o.frames), 1.0, 0.5);
  ASSERT_TRUE(w.Finish().ok());
  auto ds = BopDataset::Open(root.string());
  ASSERT_TRUE(ds.ok()) << ds.status();
  for (int i = 0; i < o.frames; ++i) {
    auto back = ds->Read(ds->frames()[i]);
    ASSERT_TRUE(back.ok()) << back.status();
    const int im = back->ref.im_id;
    ASSERT_TRUE(back->frame.camera_to_world.has_value());
    ASSERT_TRUE(back->true_camera_to_world.has_value());
    EXPECT_TRUE(back->frame.camera_to_world->isApprox(*frames[im].frame.camera_to_world, 1e-6))
        << im;
    EXPECT_TRUE(back->true_camera_to_world->isApprox(frames[im].true_camera_to_world, 1e-6)) << im;
  }
  auto poses = ReadSceneCameraPoses((root / "test" / "000001" / "scene_camera.json").string());
  ASSERT_TRUE(poses.ok()) << poses.status();
  EXPECT_EQ(poses->size(), static_cast<size_t>(o.frames));
  // A rotation that is not one.
  const fs::path cam = root / "test" / "000001" / "scene_camera.json";
  nlohmann::json j;
  {
    std::ifstream in(cam);
    j = nlohmann::json::parse(in);
  }
  j["0"]["cam_R_w2c"] = {2, 0, 0, 0, 1, 0, 0, 0, 1};
  std::ofstream(cam) << j.dump();
  const auto broken = BopDataset::Open(root.string());
  const absl::Status st =
      broken.ok() ? broken->Read(broken->frames()[0]).status() : broken.status();
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(std::string(st.message()).find("cam_R_w2c"), std::string::npos) << st;
  EXPECT_EQ(ReadSceneCameraPoses(cam.string()).status().code(), absl::StatusCode::kInvalidArgument);
  fs::remove_all(root);
}

}  // namespace
}  // namespace scenepose
