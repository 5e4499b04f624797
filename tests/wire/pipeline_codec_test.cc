#include <cmath>
// The wire <-> lib boundary: round trips of every depth and colour encoding, registration of
// colour from another camera, and the status mapping.
#include <gtest/gtest.h>

#include <functional>
#include <limits>

#include "io/image_io.h"
#include "wire/pipeline_codec.h"

namespace scenepose {
namespace {
namespace v1 = ::scenepose::v1;

Frame TestFrame() {
  Frame f;
  f.frame_id = "f1";
  f.timestamp_s = 12.5;
  f.intrinsics = Intrinsics{500, 500, 31.5, 23.5, 64, 48};
  f.depth = DepthImage(64, 48);
  f.color = ColorImage(64, 48);
  for (int v = 0; v < 48; ++v)
    for (int u = 0; u < 64; ++u) {
      f.depth.at(u, v) = 0.5f + 0.001f * (u + v);
      f.color.at(u, v) = Rgb8{static_cast<uint8_t>(4 * u), static_cast<uint8_t>(5 * v), 77};
    }
  return f;
}

TEST(PipelineCodecTest, EveryEncodingRoundTrips) {
  const Frame f = TestFrame();
  for (bool png : {true, false}) {
    for (const char* color : {"png", "raw", "jpeg", "none"}) {
      FrameEncoding enc;
      enc.depth_png = png;
      enc.color = color;
      v1::Frame wire;
      ASSERT_TRUE(FrameToProto(f, enc, &wire).ok());
      auto back = FrameFromProto(wire);
      ASSERT_TRUE(back.ok()) << back.status();
      EXPECT_EQ(back->frame_id, "f1");
      EXPECT_DOUBLE_EQ(back->timestamp_s, 12.5);
      for (size_t i = 0; i < f.depth.size(); ++i)
        ASSERT_NEAR(back->depth.data[i], f.depth.data[i], 5e-4);
      if (std::string(color) == "none") {
        EXPECT_TRUE(back->color.empty());
      } else if (std::string(color) == "jpeg") {
        EXPECT_NEAR(back->color.at(40, 30).r, 160, 12);  // lossy
      } else {
        EXPECT_EQ(back->color.data, f.color.data) << color;
      }
    }
  }
}

TEST(PipelineCodecTest, ImagesOfAnotherSizeAreRefusedFromTheirHeaders) {
  const Frame f = TestFrame();
  v1::Frame wire;
  ASSERT_TRUE(FrameToProto(f, FrameEncoding{}, &wire).ok());
  // The same 64 x 48 PNG under intrinsics for 640 x 480: refused before decoding.
  v1::Frame wrong = wire;
  wrong.mutable_depth_intrinsics()->set_width(640);
  wrong.mutable_depth_intrinsics()->set_height(480);
  auto back = FrameFromProto(wrong);
  ASSERT_EQ(back.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(back.status().message().find("depth PNG header says 64 x 48; intrinsics say 640 x 480"),
            std::string::npos)
      << back.status();
  // A JPEG colour image of another size than the depth.
  wrong = wire;
  auto small = EncodeColorImage(ColorImage(32, 24), 90);
  ASSERT_TRUE(small.ok());
  wrong.mutable_color()->set_encoding(v1::ColorImage::COLOR_ENCODING_JPEG);
  wrong.mutable_color()->set_data(*small);
  back = FrameFromProto(wrong);
  ASSERT_EQ(back.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(back.status().message().find("colour image header says 32 x 24; expected 64 x 48"),
            std::string::npos)
      << back.status();
}

// Issue 13: cameras no sensor has are refused on the wire, so no back-projected coordinate
// overflows a float (or an int grid cell) inside the pipelines; the bounds themselves pass.
TEST(PipelineCodecTest, AbsurdCamerasAndDepthScalesAreRefusedAndTheBoundsPass) {
  v1::Frame wire;
  ASSERT_TRUE(FrameToProto(TestFrame(), FrameEncoding{}, &wire).ok());
  auto refused = [&](const std::function<void(v1::Frame*)>& change, const std::string& says) {
    v1::Frame w = wire;
    change(&w);
    auto f = FrameFromProto(w);
    EXPECT_EQ(f.status().code(), absl::StatusCode::kInvalidArgument) << says;
    EXPECT_NE(f.status().message().find(says), std::string::npos) << f.status();
  };
  refused([](v1::Frame* w) { w->mutable_depth_intrinsics()->set_fx(1e-30); },
          "fx = 1e-30 pixels; expected 1 to 100000");
  refused([](v1::Frame* w) { w->mutable_depth_intrinsics()->set_fy(2e5); }, "fy = 200000 pixels");
  refused([](v1::Frame* w) { w->mutable_depth_intrinsics()->set_cx(1e300); },
          "cx = 1e+300 pixels; expected within -64 to 128");
  refused([](v1::Frame* w) { w->mutable_depth_intrinsics()->set_cy(-49); }, "cy = -49 pixels");
  refused([](v1::Frame* w) { w->mutable_depth()->set_metres_per_unit(1e30); },
          "expected > 0 and at most 0.01");
  refused(
      [](v1::Frame* w) {
        auto* t = w->mutable_color()->mutable_depth_to_color();
        for (double r : {1, 0, 0, 0, 1, 0, 0, 0, 1}) t->add_rotation(r);
        t->mutable_translation_m()->set_x(1e30);
      },
      "expected at most 10 m");
  v1::Frame edge = wire;  // every bound itself is accepted
  edge.mutable_depth_intrinsics()->set_fx(1);
  edge.mutable_depth_intrinsics()->set_fy(1e5);
  edge.mutable_depth_intrinsics()->set_cx(-64);
  edge.mutable_depth_intrinsics()->set_cy(96);
  edge.mutable_depth()->set_metres_per_unit(0.01);
  EXPECT_TRUE(FrameFromProto(edge).ok()) << FrameFromProto(edge).status();
  // --max-pixels: 64 x 48 = 3072 pixels pass a limit of 3072 and not one of 3071.
  EXPECT_TRUE(FrameFromProto(wire, 3072).ok());
  auto over = FrameFromProto(wire, 3071);
  EXPECT_EQ(over.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(over.status().message().find("64 x 48 = 3072 pixels; this server takes at most 3071"),
            std::string::npos)
      << over.status();
}

// Float-to-int conversions of grid coordinates clamp instead of overflowing (UB).
TEST(PipelineCodecTest, GridCoordinatesClampNaNInfinityAndHugeValues) {
  EXPECT_EQ(GridCoord(2.5), 2);
  EXPECT_EQ(GridCoord(-2.5), -3);
  EXPECT_EQ(GridCoord(1e30), (1 << 20) - 1);
  EXPECT_EQ(GridCoord(-1e30), -(1 << 20));
  EXPECT_EQ(GridCoord(std::numeric_limits<double>::infinity()), (1 << 20) - 1);
  EXPECT_EQ(GridCoord(std::nan("")), -(1 << 20));
  EXPECT_EQ(CeilClamped(2.5, 0, 10), 3);
  EXPECT_EQ(CeilClamped(std::numeric_limits<double>::infinity(), 0, 10), 10);
  EXPECT_EQ(FloorClamped(-7.0, 0, 10), 0);
  EXPECT_EQ(CellOf(Vec3f(1e30f, -1e30f, 0.01f), 100.0f),
            Eigen::Vector3i((1 << 20) - 1, -(1 << 20), 1));
}

TEST(PipelineCodecTest, RegistersColourFromAnotherCamera) {
  const Frame f = TestFrame();
  v1::Frame wire;
  FrameEncoding enc;
  enc.color = "none";
  ASSERT_TRUE(FrameToProto(f, enc, &wire).ok());
  // A colour camera with twice the resolution, 1 cm to the right of the depth camera:
  // depth pixel u at depth z lands at colour column 2 u + 0.5 - 10 / z.
  const Intrinsics ck{1000, 1000, 63.5, 47.5, 128, 96};
  ColorImage big(128, 96);
  for (int v = 0; v < 96; ++v)
    for (int u = 0; u < 128; ++u)
      big.at(u, v) = Rgb8{static_cast<uint8_t>(u), static_cast<uint8_t>(v), 0};
  v1::ColorImage* c = wire.mutable_color();
  c->set_encoding(v1::ColorImage::COLOR_ENCODING_PNG);
  c->set_data(*EncodeColorImage(big));
  c->mutable_intrinsics()->set_fx(ck.fx);
  c->mutable_intrinsics()->set_fy(ck.fy);
  c->mutable_intrinsics()->set_cx(ck.cx);
  c->mutable_intrinsics()->set_cy(ck.cy);
  c->mutable_intrinsics()->set_width(128);
  c->mutable_intrinsics()->set_height(96);
  for (double r : {1, 0, 0, 0, 1, 0, 0, 0, 1}) c->mutable_depth_to_color()->add_rotation(r);
  c->mutable_depth_to_color()->mutable_translation_m()->set_x(-0.01);  // colour camera at +1 cm
  auto back = FrameFromProto(wire);
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->color.width, 64);
  int checked = 0;
  for (int v = 5; v < 40; v += 7) {
    for (int u = 5; u < 50; u += 9) {
      const Eigen::Vector3d p =
          f.intrinsics.BackProject(u, v, f.depth.at(u, v)) + Eigen::Vector3d(-0.01, 0, 0);
      const Eigen::Vector2d uv = ck.Project(p);
      const int cu = static_cast<int>(std::lround(uv.x())),
                cv = static_cast<int>(std::lround(uv.y()));
      if (!big.Contains(cu, cv)) {
        EXPECT_EQ(back->color.at(u, v), (Rgb8{0, 0, 0})) << "outside the colour image";
        continue;
      }
      ++checked;
      EXPECT_EQ(back->color.at(u, v).r, cu) << u << "," << v;
      EXPECT_EQ(back->color.at(u, v).g, cv);
    }
  }
  EXPECT_GT(checked, 10);
  // A rotation that is not a rotation is refused.
  c->mutable_depth_to_color()->set_rotation(0, 2.0);
  EXPECT_EQ(FrameFromProto(wire).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(PipelineCodecTest, RequestOptionsAndStatusMapping) {
  v1::EstimateRequest r;
  r.add_object_ids(3);
  r.set_score_threshold(0.25f);
  r.set_max_instances_per_object(2);
  r.mutable_workspace()->mutable_min_m()->set_z(0.2);
  r.mutable_workspace()->mutable_max_m()->set_x(1);
  r.mutable_workspace()->mutable_max_m()->set_y(1);
  r.mutable_workspace()->mutable_max_m()->set_z(2);
  r.mutable_workspace()->mutable_min_m()->set_x(-1);
  r.mutable_workspace()->mutable_min_m()->set_y(-1);
  auto o = RequestFromProto(r);
  ASSERT_TRUE(o.ok()) << o.status();
  EXPECT_EQ(o->object_ids, std::vector<int>{3});
  EXPECT_FLOAT_EQ(o->score_threshold, 0.25f);
  ASSERT_TRUE(o->workspace.has_value());
  EXPECT_FLOAT_EQ(o->workspace->min.z(), 0.2f);
  r.set_score_threshold(std::nanf(""));
  EXPECT_EQ(RequestFromProto(r).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ToGrpcStatus(absl::InvalidArgumentError("x")).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(ToGrpcStatus(absl::ResourceExhaustedError("x")).error_code(),
            grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_EQ(ToGrpcStatus(absl::NotFoundError("x")).error_message(), "x");
  EXPECT_TRUE(ToGrpcStatus(absl::OkStatus()).ok());
  // With details: the code, the message and the details survive the crossing.
  const grpc::Status rich = ToGrpcStatus(absl::PermissionDeniedError("outside"),
                                         {"OUTSIDE_MODELS_ROOT", {{"models_dir", "/x"}}, -1, ""});
  EXPECT_EQ(rich.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(rich.error_message(), "outside");
  ErrorDetails back;
  ASSERT_TRUE(ParseErrorDetails(rich, &back));
  EXPECT_EQ(back.reason, "OUTSIDE_MODELS_ROOT");
  EXPECT_EQ(back.metadata.at("models_dir"), "/x");
}

TEST(PipelineCodecTest, VerificationSupportWorkspaceTargetsAndRawScore) {
  v1::EstimateRequest r;
  r.set_verification("local");
  r.mutable_support_workspace()->set_enabled(true);
  r.mutable_support_workspace()->set_max_height_m(0.3);
  r.add_object_ids(9);  // superseded by the targets
  auto* t = r.add_targets();
  t->set_object_id(4);
  t->set_instances(2);
  r.add_targets()->set_object_id(3);
  auto o = RequestFromProto(r);
  ASSERT_TRUE(o.ok()) << o.status();
  EXPECT_EQ(o->verification, VerificationMode::kLocal);
  ASSERT_TRUE(o->support_workspace.has_value());
  EXPECT_DOUBLE_EQ(o->support_workspace->margin_m,
                   SupportWorkspaceOptions{}.margin_m);  // 0 = the default
  EXPECT_DOUBLE_EQ(o->support_workspace->max_height_m, 0.3);
  EXPECT_EQ(o->object_ids, (std::vector<int>{4, 3}));
  EXPECT_EQ(o->instance_limits.at(4), 2);
  EXPECT_EQ(o->instance_limits.at(3), 0);
  r.mutable_support_workspace()->set_enabled(false);
  EXPECT_FALSE(RequestFromProto(r)->support_workspace.has_value());
  // Bad values are refused with INVALID_ARGUMENT.
  v1::EstimateRequest bad = r;
  bad.set_verification("fancy");
  EXPECT_EQ(RequestFromProto(bad).status().code(), absl::StatusCode::kInvalidArgument);
  bad = r;
  bad.mutable_support_workspace()->set_enabled(true);
  bad.mutable_support_workspace()->set_margin_m(-0.1);
  EXPECT_EQ(RequestFromProto(bad).status().code(), absl::StatusCode::kInvalidArgument);
  bad.mutable_support_workspace()->set_margin_m(std::nan(""));
  EXPECT_EQ(RequestFromProto(bad).status().code(), absl::StatusCode::kInvalidArgument);
  bad = r;
  bad.add_targets()->set_object_id(4);
  EXPECT_EQ(RequestFromProto(bad).status().code(), absl::StatusCode::kInvalidArgument)
      << "a target twice";
  // Results: the calibrated score, the raw one and what ran.
  PipelineResult res;
  res.verification = VerificationMode::kGlobal;
  res.calibrated = true;
  Detection d;
  d.object_id = 4;
  d.score = 0.82;
  d.raw_score = 0.97;
  res.detections.push_back(d);
  v1::EstimateResponse resp;
  ResultToProto(res, false, &resp);
  EXPECT_EQ(resp.verification(), "global");
  EXPECT_TRUE(resp.calibrated());
  ASSERT_EQ(resp.detections_size(), 1);
  EXPECT_FLOAT_EQ(resp.detections(0).score(), 0.82f);
  EXPECT_FLOAT_EQ(resp.detections(0).raw_score(), 0.97f);
  EXPECT_NEAR(DetectionFromProto(resp.detections(0)).raw_score, 0.97, 1e-6);
}

TEST(PipelineCodecTest, SegmentationOptionAndConfidenceImage) {
  v1::EstimateRequest r;
  r.set_pipeline("midlevel");
  r.set_segmentation("predicted");
  r.set_registration("GO");
  auto o = RequestFromProto(r);
  ASSERT_TRUE(o.ok()) << o.status();
  EXPECT_EQ(o->pipeline, "midlevel");
  EXPECT_EQ(o->segmentation, SegmentationChoice::kPredicted);
  EXPECT_EQ(o->registration, "GO");
  r.set_segmentation("foreground");
  ASSERT_TRUE(RequestFromProto(r).ok());
  EXPECT_EQ(RequestFromProto(r)->segmentation, SegmentationChoice::kForeground);
  r.set_segmentation("groundtruth");  // offline only: a client has no ground truth to send
  EXPECT_EQ(RequestFromProto(r).status().code(), absl::StatusCode::kInvalidArgument);

  PipelineResult res;
  res.labels = LabelImage(3, 2, 0);
  res.labels.data = {0, 1, 2, 300, 2, 1};
  res.confidence = Image<float>(3, 2, 0.0f);
  res.confidence.data = {0.0f, 1.0f, 0.5f, 0.25f, 2.0f, -1.0f};
  v1::EstimateResponse out;
  ResultToProto(res, true, &out);
  const std::string& l = out.label_image().labels_uint16_le();
  ASSERT_EQ(l.size(), 12u);
  EXPECT_EQ(uint8_t(l[6]) | (uint8_t(l[7]) << 8), 300);
  // What a client reads back (wire/frame_codec) is what the server sent.
  const LabelImage back = LabelsFromProto(out.label_image());
  EXPECT_EQ((std::pair{back.width, back.height}), (std::pair{3, 2}));
  EXPECT_EQ(back.data, res.labels.data);
  v1::LabelImage torn = out.label_image();
  torn.mutable_labels_uint16_le()->pop_back();
  EXPECT_TRUE(LabelsFromProto(torn).empty());
  const std::string& c = out.label_image().confidence_u8();
  ASSERT_EQ(c.size(), 6u);
  EXPECT_EQ(std::vector<uint8_t>(c.begin(), c.end()),
            (std::vector<uint8_t>{0, 255, 128, 64, 255, 0}));
  // Without segmentation there is no confidence image.
  res.confidence = Image<float>();
  v1::EstimateResponse plain;
  ResultToProto(res, true, &plain);
  EXPECT_TRUE(plain.label_image().confidence_u8().empty());
}

TEST(PipelineCodecTest, TexturedDetectionFieldsRoundTrip) {
  v1::EstimateRequest r;
  r.set_pipeline("textured");
  r.set_registration("RANSAC");
  auto o = RequestFromProto(r);
  ASSERT_TRUE(o.ok()) << o.status();
  // Whether it is one of the pipeline's: the pipeline's plug-in says (Pipeline::Check).
  EXPECT_EQ(o->registration, "RANSAC");
  v1::EstimateRequest typo = r;
  typo.set_recognizer("fast");
  EXPECT_EQ(RequestFromProto(typo).status().code(), absl::StatusCode::kInvalidArgument);
  PipelineResult res;
  Detection d;
  d.object_id = 13;
  d.object_name = "cereal_box";
  d.score = 0.75;
  d.fit_error_m = 0.0017;
  d.inliers = 42;
  d.inlier_fraction = 0.875;
  d.pose.translation() = Eigen::Vector3d(0.1, -0.2, 0.9);
  res.detections.push_back(d);
  v1::EstimateResponse out;
  ResultToProto(res, false, &out);
  ASSERT_EQ(out.detections_size(), 1);
  EXPECT_EQ(out.detections(0).inliers(), 42);
  EXPECT_FLOAT_EQ(out.detections(0).inlier_fraction(), 0.875f);
  const Detection back = DetectionFromProto(out.detections(0));
  EXPECT_EQ(back.inliers, 42);
  EXPECT_NEAR(back.inlier_fraction, 0.875, 1e-7);
  EXPECT_NEAR(back.fit_error_m, 0.0017, 1e-12);
  EXPECT_NEAR((back.pose.translation() - d.pose.translation()).norm(), 0.0, 1e-9);
  // Rotations other than the identity survive the trip, including one near 180 degrees
  // (where a quaternion's w is near 0).
  for (double angle : {2.1, M_PI - 1e-4, 0.3}) {
    Detection r = d;
    r.pose.linear() =
        Eigen::AngleAxisd(angle, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()).toRotationMatrix();
    PipelineResult rr;
    rr.detections.push_back(r);
    v1::EstimateResponse wire;
    ResultToProto(rr, false, &wire);
    ASSERT_EQ(wire.detections_size(), 1);
    const Detection again = DetectionFromProto(wire.detections(0));
    EXPECT_LT((again.pose.linear() - r.pose.linear()).norm(), 1e-6) << angle;
    EXPECT_LT((again.pose.linear().transpose() * again.pose.linear() - Eigen::Matrix3d::Identity())
                  .norm(),
              1e-6);
    EXPECT_NEAR((again.pose.translation() - r.pose.translation()).norm(), 0.0, 1e-9);
  }
}

}  // namespace
}  // namespace scenepose
