// The structured-light Kinect v1 model of the clutter preset: known-answer cases of each
// effect, the statistics measurement itself, and the model against the real Kinect frames
// of ../shared/data (each frame's own geometry simulated, its noise on planar patches and its
// missing depth near depth edges within 25 % of the real frame's).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "io/image_io.h"
#include "io/pcd_frame.h"
#include "render/rasterizer.h"
#include "synth/mesh_builder.h"
#include "synth/sensor_model.h"
#include "synth/sensor_stats.h"
#include "test_support.h"

namespace scenepose {
namespace {

/// A 20 cm square plate at 1 m in front of a wall at 2 m, rendered clean.
RenderResult PlateBeforeWall(Rgb8 plate_color = Rgb8{128, 128, 128}) {
  static const Mesh wall = MakeBox({4.0f, 4.0f, 0.01f}, At(0, 0, 2.005f), Rgb8{128, 128, 128});
  const Mesh plate = MakeBox({0.2f, 0.2f, 0.01f}, At(0, 0, 1.005f), plate_color);
  auto r = Render({{&wall, nullptr, Eigen::Isometry3d::Identity(), 1},
                   {&plate, nullptr, Eigen::Isometry3d::Identity(), 2}},
                  Intrinsics::Default());
  EXPECT_TRUE(r.ok()) << r.status();
  return *r;
}

/// Missing pixels of row `v` within 40 columns left and right of the plate (instance 2).
std::pair<int, int> HoleWidths(const Frame& f, const RenderResult& r, int v) {
  int first = -1, last = -1;
  for (int u = 0; u < r.instance.width; ++u)
    if (r.instance.at(u, v) == 2) {
      if (first < 0) first = u;
      last = u;
    }
  int left = 0, right = 0;
  for (int u = first - 1; u >= first - 40; --u) left += !(f.depth.at(u, v) > 0);
  for (int u = last + 1; u <= last + 40; ++u) right += !(f.depth.at(u, v) > 0);
  return {left, right};
}

TEST(KinectModelTest, ProjectorShadowAndTheRegisteredCameraLoseTheExpectedColumns) {
  const RenderResult r = PlateBeforeWall();
  SensorOptions o = SensorOptions::Clean();
  o.baseline_m = 0.075;
  o.projector_side = 1;
  // Unregistered: the projector 7.5 cm to the right shadows f b (1/z_near - 1/z_far) =
  // 525 * 0.075 * 0.5 = 19.7 columns left of the plate, nothing on its right. (The test keeps
  // half a pixel lit, so slanted surfaces do not shadow themselves: 19.2 expected.)
  auto f = SimulateSensor(r, Intrinsics::Default(), o, 1);
  ASSERT_TRUE(f.ok()) << f.status();
  auto [left, right] = HoleWidths(*f, r, 240);
  EXPECT_NEAR(left, 19.2, 1.0);
  EXPECT_EQ(right, 0);
  // Registered to a colour camera 2.5 cm towards the projector: 525 * 0.05 * 0.5 = 13.1 on the
  // left, and 525 * 0.025 * 0.5 = 6.6 columns the IR camera cannot see on the right.
  o.registration_offset_m = 0.025;
  f = SimulateSensor(r, Intrinsics::Default(), o, 1);
  std::tie(left, right) = HoleWidths(*f, r, 240);
  EXPECT_NEAR(left, 12.6, 1.0);
  EXPECT_NEAR(right, 6.1, 1.0);
  // The correlation window lets the plate's depth grow 2 columns into both holes.
  o.edge_fattening_px = 2;
  f = SimulateSensor(r, Intrinsics::Default(), o, 1);
  std::tie(left, right) = HoleWidths(*f, r, 240);
  EXPECT_NEAR(left, 10.6, 1.0);
  EXPECT_NEAR(right, 4.1, 1.0);
  int first = 0;
  while (r.instance.at(first, 240) != 2) ++first;
  EXPECT_NEAR(f->depth.at(first - 1, 240), 1.0, 1e-3)
      << "the column left of the plate takes the plate's depth";
  // The other side.
  o = SensorOptions::Clean();
  o.baseline_m = 0.075;
  o.projector_side = -1;
  f = SimulateSensor(r, Intrinsics::Default(), o, 1);
  std::tie(left, right) = HoleWidths(*f, r, 240);
  EXPECT_EQ(left, 0);
  EXPECT_NEAR(right, 19.2, 1.0);
}

TEST(KinectModelTest, DisparityDomainNoiseAndStepsGrowWithRangeSquared) {
  static const Mesh wall = MakeBox({6.0f, 6.0f, 0.01f}, At(0, 0, 0), Rgb8{128, 128, 128});
  for (double z : {1.0, 2.0}) {
    auto r = Render({{&wall, nullptr, Eigen::Isometry3d(Eigen::Translation3d(0, 0, z + 0.005)), 1}},
                    Intrinsics::Default());
    SensorOptions o = SensorOptions::Clean();
    o.disparity_domain = true;
    o.depth_noise_at_1m = 0.002;
    auto f = SimulateSensor(*r, Intrinsics::Default(), o, 3);
    ASSERT_TRUE(f.ok());
    double sum = 0, sum2 = 0;
    int n = 0;
    for (float d : f->depth.data)
      if (d > 0) sum += d, sum2 += d * d, ++n;
    const double mean = sum / n, std = std::sqrt(sum2 / n - mean * mean);
    EXPECT_NEAR(std, 0.002 * z * z, 0.1 * 0.002 * z * z) << "z = " << z;
    // Steps: inverse depth is a multiple of the quantum, so depth steps are ~ q z^2.
    o = SensorOptions::Clean();
    o.disparity_domain = true;
    o.quantum_at_1m = 0.003;
    f = SimulateSensor(*r, Intrinsics::Default(), o, 3);
    const double d = f->depth.at(320, 240), k = std::round(1.0 / (d * 0.003));
    EXPECT_NEAR(1.0 / (d * 0.003), k, 1e-3) << "inverse depth is a multiple of the step";
    EXPECT_NEAR(1.0 / ((k - 1) * 0.003) - d, 0.003 * z * z, 0.05 * 0.003 * z * z)
        << "the next level is q z^2 away";
  }
}

TEST(KinectModelTest, DarkAndShinySurfacesLoseDepthInBlobs) {
  const RenderResult black = PlateBeforeWall(Rgb8{10, 10, 10});
  SensorOptions o = SensorOptions::Clean();
  o.dark_luminance = 0.08;
  o.dark_dropout = 0.9;
  auto f = SimulateSensor(black, Intrinsics::Default(), o, 5);
  ASSERT_TRUE(f.ok());
  int plate = 0, lost = 0, wall_lost = 0, isolated = 0;
  for (int v = 1; v + 1 < 480; ++v)
    for (int u = 1; u + 1 < 640; ++u) {
      const bool missing = !(f->depth.at(u, v) > 0);
      if (black.instance.at(u, v) != 2) {
        wall_lost += missing;
        continue;
      }
      ++plate;
      lost += missing;
      // A lost pixel with all four neighbours measured: salt-and-pepper, not a blob.
      isolated += missing && f->depth.at(u - 1, v) > 0 && f->depth.at(u + 1, v) > 0 &&
                  f->depth.at(u, v - 1) > 0 && f->depth.at(u, v + 1) > 0;
    }
  // Luminance 10/255 = 0.039: the chance is 0.9 * (1 - 0.039 / 0.08) = 0.46.
  EXPECT_NEAR(static_cast<double>(lost) / plate, 0.46, 0.12);
  EXPECT_EQ(wall_lost, 0) << "the grey wall is bright enough";
  EXPECT_LT(isolated, lost / 20) << "losses come in blobs";
  // Shiny pixels (a mask from the caller) lose their share, the rest nothing.
  const RenderResult grey = PlateBeforeWall();
  Image<uint8_t> shiny(640, 480, 0);
  for (size_t i = 0; i < shiny.size(); ++i) shiny.data[i] = grey.instance.data[i] == 2;
  o = SensorOptions::Clean();
  o.specular_dropout = 0.6;
  f = SimulateSensor(grey, Intrinsics::Default(), o, 5, &shiny);
  plate = lost = wall_lost = 0;
  for (size_t i = 0; i < shiny.size(); ++i) {
    const bool missing = !(f->depth.data[i] > 0);
    if (shiny.data[i]) {
      ++plate;
      lost += missing;
    } else {
      wall_lost += missing;
    }
  }
  EXPECT_NEAR(static_cast<double>(lost) / plate, 0.6, 0.15);
  EXPECT_EQ(wall_lost, 0);
  Image<uint8_t> wrong(10, 10, 0);
  EXPECT_EQ(SimulateSensor(grey, Intrinsics::Default(), o, 5, &wrong).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(SensorStatsTest, MeasuresKnownNoiseStepsAndEdgeHoles) {
  // A tilted plane with 2 mm noise at 1 m in inverse depth: the patches measure it.
  static const Mesh wall = MakeBox({6.0f, 6.0f, 0.01f}, At(0, 0, 0), Rgb8{128, 128, 128});
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translate(Eigen::Vector3d(0, 0, 1.5));
  T.rotate(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitX()));
  auto r = Render({{&wall, nullptr, T, 1}}, Intrinsics::Default());
  SensorOptions o = SensorOptions::Clean();
  o.disparity_domain = true;
  o.depth_noise_at_1m = 0.002;
  auto f = SimulateSensor(*r, Intrinsics::Default(), o, 1);
  auto s = MeasureSensorStats(f->depth, Intrinsics::Default());
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_GT(s->planar_patches, 1000);
  // A 3-parameter fit of 49 pixels leaves sqrt(46 / 49) of the noise.
  EXPECT_NEAR(s->planar_noise_at_1m, 0.002 * std::sqrt(46.0 / 49.0), 0.0002);
  EXPECT_NEAR(s->missing_fraction, 0.0, 1e-9);
  o = SensorOptions::Clean();
  o.disparity_domain = true;
  o.quantum_at_1m = 0.003;
  f = SimulateSensor(*r, Intrinsics::Default(), o, 1);
  s = MeasureSensorStats(f->depth, Intrinsics::Default());
  EXPECT_NEAR(s->quantum_at_1m, 0.003, 0.0003);
  // The 5-pixel band reaches 5 columns into the plate's 19-column shadow (all missing) and
  // every missing band pixel lies left of the near side. The band runs round the whole plate
  // (4 sides x 11 px x ~200 px), so those ~1000 missing pixels are ~11 % of it.
  const RenderResult plate = PlateBeforeWall();
  o = SensorOptions::Clean();
  o.baseline_m = 0.075;
  f = SimulateSensor(plate, Intrinsics::Default(), o, 1);
  s = MeasureSensorStats(f->depth, Intrinsics::Default());
  EXPECT_NEAR(s->shadow_left_share, 1.0, 1e-9);
  EXPECT_NEAR(s->edge_missing_fraction, 0.11, 0.03);
  SensorStatsOptions bad;
  bad.patch_px = 4;
  EXPECT_EQ(MeasureSensorStats(f->depth, Intrinsics::Default(), bad).status().code(),
            absl::StatusCode::kInvalidArgument);
  Intrinsics small = Intrinsics::Default();
  small.width = 320;
  EXPECT_EQ(MeasureSensorStats(f->depth, small).status().code(),
            absl::StatusCode::kInvalidArgument);
}

void ExpectLikeTheRealFrame(const Frame& real, const char* name) {
  auto measured = MeasureSensorStats(real.depth, real.intrinsics);
  ASSERT_TRUE(measured.ok()) << measured.status();
  auto sim = ResimulateFrame(real, SensorOptions::KinectV1(), 1);
  ASSERT_TRUE(sim.ok()) << sim.status();
  auto simulated = MeasureSensorStats(sim->depth, sim->intrinsics);
  ASSERT_TRUE(simulated.ok());
  std::printf(
      "%s: planar noise at 1 m real %.2f mm, model %.2f mm; missing near depth edges real %.1f %%, "
      "model %.1f %%; "
      "steps at 1 m real %.2f mm, model %.2f mm; shadows left of the near side real %.0f %%, model "
      "%.0f %%\n",
      name, 1e3 * measured->planar_noise_at_1m, 1e3 * simulated->planar_noise_at_1m,
      100 * measured->edge_missing_fraction, 100 * simulated->edge_missing_fraction,
      1e3 * measured->quantum_at_1m, 1e3 * simulated->quantum_at_1m,
      100 * measured->shadow_left_share, 100 * simulated->shadow_left_share);
  EXPECT_GT(measured->planar_patches, 1000);
  EXPECT_GT(simulated->planar_patches, 1000);
  EXPECT_NEAR(simulated->planar_noise_at_1m / measured->planar_noise_at_1m, 1.0, 0.25);
  EXPECT_NEAR(simulated->edge_missing_fraction / measured->edge_missing_fraction, 1.0, 0.25);
  EXPECT_NEAR(simulated->quantum_at_1m / measured->quantum_at_1m, 1.0, 0.25);
}

TEST(KinectModelTest, StatisticsMatchTheRealMilkFrame) {
  SKIP_WITHOUT_SHARED_DATA();
  auto f = LoadPcdFrame(testing::SharedData() + "/kinect_milk/milk_cartoon_all_small_clorox.pcd",
                        Intrinsics::Default());
  ASSERT_TRUE(f.ok()) << f.status();
  ExpectLikeTheRealFrame(*f, "kinect_milk");
}

TEST(KinectModelTest, StatisticsMatchTheRealOfficeFrame) {
  SKIP_WITHOUT_SHARED_DATA();
  const std::string stem = testing::SharedData() + "/kinect_frame/frame_20121214T142255.814212";
  Frame f;
  auto depth = ReadDepthImage(stem + "_depth.tiff", 0.001);
  auto color = ReadColorImage(stem + "_rgb.tiff");
  ASSERT_TRUE(depth.ok() && color.ok());
  f.depth = std::move(*depth);
  f.color = std::move(*color);
  f.intrinsics = Intrinsics::Default();
  f.intrinsics.cx = 320;  // the frame's XML
  f.intrinsics.cy = 240;
  ExpectLikeTheRealFrame(f, "kinect_frame");
}

}  // namespace
}  // namespace scenepose
