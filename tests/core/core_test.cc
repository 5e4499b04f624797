#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "core/frame.h"
#include "core/geometry_types.h"
#include "core/intrinsics.h"

namespace scenepose {
namespace {

TEST(IntrinsicsTest, DefaultIsTheKinectCamera) {
  const Intrinsics k = Intrinsics::Default();
  EXPECT_EQ(k.width, 640);
  EXPECT_EQ(k.height, 480);
  EXPECT_DOUBLE_EQ(k.fx, 525.0);
  EXPECT_DOUBLE_EQ(k.cx, 319.5);
  EXPECT_TRUE(k.Validate().ok());
}

TEST(IntrinsicsTest, RejectsZeroNegativeAndNonFiniteValues) {
  for (double bad : {0.0, -1.0, std::numeric_limits<double>::quiet_NaN(),
                     std::numeric_limits<double>::infinity()}) {
    Intrinsics k;
    k.fx = bad;
    const absl::Status s = k.Validate();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_NE(s.message().find("fx"), std::string::npos) << s;
  }
  Intrinsics k;
  k.cy = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(k.Validate().code(), absl::StatusCode::kInvalidArgument);
  k = Intrinsics{};
  k.width = 0;
  EXPECT_EQ(k.Validate().code(), absl::StatusCode::kInvalidArgument);
  k.width = 100000;
  EXPECT_EQ(k.Validate().code(), absl::StatusCode::kInvalidArgument);
}

TEST(IntrinsicsTest, ProjectInvertsBackProject) {
  const Intrinsics k = Intrinsics::Default();
  const Eigen::Vector3d p = k.BackProject(100.25, 400.5, 1.7);
  const Eigen::Vector2d uv = k.Project(p);
  EXPECT_NEAR(uv.x(), 100.25, 1e-9);
  EXPECT_NEAR(uv.y(), 400.5, 1e-9);
  EXPECT_NEAR(p.z(), 1.7, 1e-12);
}

TEST(IntrinsicsTest, ScaledKeepsPixelCentres) {
  const Intrinsics k = Intrinsics::Default().Scaled(0.2);
  EXPECT_EQ(k.width, 128);
  EXPECT_EQ(k.height, 96);
  EXPECT_DOUBLE_EQ(k.fx, 105.0);
  // The image centre stays the image centre.
  EXPECT_NEAR(k.cx, (k.width - 1) / 2.0, 1e-9);
}

TEST(FrameTest, ValidatesSizesAndValues) {
  Frame f;
  f.intrinsics = Intrinsics::Default();
  EXPECT_EQ(f.Validate().code(), absl::StatusCode::kInvalidArgument);  // no depth
  f.depth = DepthImage(640, 480, 1.0f);
  EXPECT_TRUE(f.Validate().ok());
  f.depth = DepthImage(320, 240, 1.0f);
  EXPECT_EQ(f.Validate().code(), absl::StatusCode::kInvalidArgument);
  f.depth = DepthImage(640, 480, 1.0f);
  f.depth.at(3, 4) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(f.Validate().code(), absl::StatusCode::kInvalidArgument);
  f.depth.at(3, 4) = -2.0f;
  EXPECT_EQ(f.Validate().code(), absl::StatusCode::kInvalidArgument);
  f.depth.at(3, 4) = 0.0f;
  EXPECT_EQ(f.ValidDepthCount(), 640u * 480u - 1u);
  f.color = ColorImage(10, 10);
  EXPECT_EQ(f.Validate().code(), absl::StatusCode::kInvalidArgument);
}

TEST(GeometryTypesTest, DiameterOfABoxIsItsDiagonal) {
  std::vector<Vec3f> pts;
  for (int i = 0; i < 8; ++i)
    pts.emplace_back(i & 1 ? 0.3f : 0.0f, i & 2 ? 0.4f : 0.0f, i & 4 ? 1.2f : 0.0f);
  EXPECT_NEAR(Diameter(pts), 1.3, 1e-6);
  // Many interior points do not change it (exercises the subsampled path).
  for (int i = 0; i < 6000; ++i) pts.emplace_back(0.15f, 0.2f, 1.2f * (i % 100) / 100.0f);
  EXPECT_NEAR(Diameter(pts), 1.3, 1e-6);
}

// camera_to_world (issue 28) must be a rigid transform; unset is fine.
TEST(FrameTest, CameraToWorldMustBeRigid) {
  Frame f;
  f.intrinsics = Intrinsics::Default();
  f.depth = DepthImage(f.intrinsics.width, f.intrinsics.height, 1.0f);
  EXPECT_TRUE(f.Validate().ok());
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.5, -0.2, 1.1);
  f.camera_to_world = T;
  EXPECT_TRUE(f.Validate().ok());
  f.camera_to_world->linear()(0, 0) = 1.5;
  EXPECT_EQ(f.Validate().code(), absl::StatusCode::kInvalidArgument);
  f.camera_to_world = T;
  f.camera_to_world->linear() = -T.linear();  // a reflection
  EXPECT_EQ(f.Validate().code(), absl::StatusCode::kInvalidArgument);
  f.camera_to_world = T;
  f.camera_to_world->translation().x() = std::nan("");
  EXPECT_EQ(f.Validate().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(std::string(f.Validate().message()).find("camera_to_world"), std::string::npos);
}

}  // namespace
}  // namespace scenepose
