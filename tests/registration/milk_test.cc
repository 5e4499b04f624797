// The real Kinect milk frame (../shared/data/kinect_milk): milk.pcd was cut out of the scene,
// so its pose in the scene is the identity. Move the model by a known T, build a bundle from
// it, recognise it in the real scene and expect T^-1 back.
#include <gtest/gtest.h>

#include <filesystem>

#include "eval/pose_metric.h"
#include "io/model_io.h"
#include "io/pcd_frame.h"
#include "pipeline/pipeline.h"
#include "pipelines/registry.h"
#include "test_support.h"
#include "workflow/trainer.h"

namespace scenepose {
namespace {
namespace fs = std::filesystem;

TEST(MilkTest, RecognisesTheMovedModelInTheRealScene) {
  SKIP_WITHOUT_SHARED_DATA();
  const std::string dir = testing::SharedData() + "/kinect_milk/";
  auto milk = LoadModel(dir + "milk.pcd", 1.0);
  ASSERT_TRUE(milk.ok()) << milk.status();
  ASSERT_EQ(milk->points.size(), 13704u);

  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() =
      Eigen::AngleAxisd(0.8, Eigen::Vector3d(0.3, -1.0, 0.5).normalized()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.12, -0.35, -0.6);
  OrientedPoints moved;
  for (const auto& p : milk->points.points)
    moved.points.push_back((T * p.cast<double>()).cast<float>());
  moved.normals.assign(moved.size(), Vec3f(0, 0, 1));  // placeholder: the trainer re-estimates
  const fs::path root =
      fs::temp_directory_path() / ("scenepose_milk_" + std::to_string(::getpid()));
  fs::remove_all(root);
  fs::create_directories(root / "objects");
  // The moved file keeps the sensor position (T applied to the original origin) as VIEWPOINT.
  ASSERT_TRUE(SaveOrientedPointsPcd((root / "objects" / "milk.pcd").string(), moved,
                                    T.translation().cast<float>())
                  .ok());
  TrainOptions o;
  o.objects_dir = (root / "objects").string();
  o.out_dir = (root / "bundle").string();
  o.surface.point_normals = PointNormals::kSensor;  // a partial view cut from a frame
  o.calibrate = false;                              // fast: the calibration has tests of its own
  auto report = TrainBundle(o);
  ASSERT_TRUE(report.ok()) << report.status();
  auto bundle = LoadBundle(o.out_dir);
  ASSERT_TRUE(bundle.ok()) << bundle.status();

  auto frame = LoadPcdFrame(dir + "milk_cartoon_all_small_clorox.pcd", Intrinsics::Default());
  ASSERT_TRUE(frame.ok()) << frame.status();
  const Pipeline pipeline(*bundle);
  const Eigen::Isometry3d expected = T.inverse();
  int correct = 0;
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    PipelineRequest req;
    req.seed = seed;
    req.threads = 2;
    auto result = pipeline.Run(*frame, req);
    ASSERT_TRUE(result.ok()) << result.status();
    ASSERT_FALSE(result->detections.empty()) << "seed " << seed;
    const Detection& d = result->detections.front();
    const double dt = (d.pose.translation() - expected.translation()).norm();
    const double dr = Eigen::AngleAxisd(d.pose.linear() * expected.linear().transpose()).angle();
    std::printf(
        "seed %lu: score %.2f, fit %.1f mm, translation error %.1f mm, rotation error %.2f deg\n",
        static_cast<unsigned long>(seed), d.score, d.fit_error_m * 1e3, dt * 1e3, dr * 180 / M_PI);
    if (PoseCorrect(d.pose, expected, moved.points) && dt < 0.01) ++correct;
  }
  EXPECT_EQ(correct, 3);
  fs::remove_all(root);
}

}  // namespace
}  // namespace scenepose
