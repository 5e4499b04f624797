// In-process loopback tests of the service: health transitions, a real estimate, exact status
// codes for bad input, queue overload, and that the server keeps serving afterwards.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <atomic>
#include <condition_variable>
#include <filesystem>
#include <optional>

#include "eval/pose_metric.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "scenepose_client.h"
#include "server_fixture.h"
#include "server_runner.h"

namespace scenepose {
namespace {
namespace fs = std::filesystem;
namespace v1 = ::scenepose::v1;
using grpc::health::v1::HealthCheckResponse;

TEST_F(ServerTest, HealthIsNotServingUntilTheBundleIsLoaded) {
  auto server = StartServer(2, 8, /*load=*/false);
  EXPECT_EQ(Health(server->port(), ""), HealthCheckResponse::NOT_SERVING);
  EXPECT_EQ(Health(server->port(), "scenepose.v1.Perception"), HealthCheckResponse::NOT_SERVING);
  v1::EstimateResponse resp;
  EXPECT_EQ(
      Estimate(server->port(), testing::RequestFor(frame_->frame, "early"), &resp).error_code(),
      grpc::StatusCode::UNAVAILABLE);
  ASSERT_TRUE(server->LoadBundle(*bundle_dir_, {}).ok());
  EXPECT_EQ(Health(server->port(), ""), HealthCheckResponse::SERVING);
  EXPECT_EQ(Health(server->port(), "scenepose.v1.Perception"), HealthCheckResponse::SERVING);
}

TEST_F(ServerTest, EstimateReturnsCorrectPosesWithEchoedIds) {
  auto server = StartServer();
  v1::EstimateRequest req = testing::RequestFor(frame_->frame, "cam0/000123");
  req.set_return_label_image(true);
  v1::EstimateResponse resp;
  const grpc::Status s = Estimate(server->port(), req, &resp);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(resp.frame_id(), "cam0/000123");
  EXPECT_EQ(resp.timestamp().seconds(), 1765000000);
  EXPECT_EQ(resp.bundle_id(), "itest");
  EXPECT_EQ(resp.pipeline(), "baseline");
  EXPECT_GT(resp.compute_ms(), 0.0);
  ASSERT_GE(resp.detections_size(), 2);
  std::map<int, std::vector<Vec3f>> pm;
  for (const auto& o : *objects_) pm[o.id] = o.surface.points;
  std::vector<Detection> dets;
  for (const auto& d : resp.detections()) {
    dets.push_back(DetectionFromProto(d));
    EXPECT_GE(d.score(), 0.0f);
    EXPECT_LE(d.score(), 1.0f);
    // The quaternion is the same rotation as the matrix.
    const Eigen::Quaterniond q(d.quaternion().w(), d.quaternion().x(), d.quaternion().y(),
                               d.quaternion().z());
    EXPECT_TRUE(q.toRotationMatrix().isApprox(dets.back().pose.linear(), 1e-6));
    EXPECT_LE(d.box().x_min(), d.box().x_max());
  }
  const FrameMatch m = MatchFrame(dets, frame_->gt, pm);
  EXPECT_GE(m.tp, static_cast<int>(frame_->gt.size()) - 1) << m.tp << "/" << frame_->gt.size();
  ASSERT_TRUE(resp.has_label_image());
  EXPECT_EQ(resp.label_image().labels_uint16_le().size(), 640u * 480u * 2u);
  std::set<std::string> stages;
  for (const auto& t : resp.timings()) stages.insert(t.stage());
  for (const char* st : {"decode", "preprocess", "segment", "register", "labels"})
    EXPECT_TRUE(stages.count(st)) << st;
}

TEST_F(ServerTest, RequestIdsComeFromTheCallerOrTheServer) {
  auto server = StartServer();
  auto stub = v1::Perception::NewStub(Channel(server->port(), 64));
  const v1::EstimateRequest req = testing::RequestFor(frame_->frame, "cam0/7");
  auto call = [&](const char* id, v1::EstimateResponse* resp, std::string* trailer) {
    grpc::ClientContext ctx;
    Deadline(&ctx);
    if (id != nullptr) ctx.AddMetadata("x-request-id", id);
    const grpc::Status s = stub->Estimate(&ctx, req, resp);
    const auto& md = ctx.GetServerTrailingMetadata();
    const auto it = md.find("x-request-id");
    *trailer = it == md.end() ? "" : std::string(it->second.data(), it->second.size());
    return s;
  };
  v1::EstimateResponse a, b, c;
  std::string ta, tb, tc;
  ASSERT_TRUE(call("robot-7/frame-42", &a, &ta).ok());
  EXPECT_EQ(a.request_id(), "robot-7/frame-42");
  EXPECT_EQ(ta, "robot-7/frame-42");
  ASSERT_TRUE(call(nullptr, &b, &tb).ok());
  ASSERT_TRUE(call("has a space", &c, &tc).ok());  // not usable: the server makes one up
  EXPECT_EQ(b.request_id().rfind("sp-", 0), 0u) << b.request_id();
  EXPECT_EQ(c.request_id().rfind("sp-", 0), 0u) << c.request_id();
  EXPECT_NE(b.request_id(), c.request_id());
  EXPECT_EQ(tb, b.request_id());
  // Errors carry it too (trailing metadata; there is no response body).
  v1::EstimateRequest bad = req;
  bad.mutable_frame()->mutable_depth_intrinsics()->set_fx(0);
  v1::EstimateResponse r;
  std::string tr;
  grpc::ClientContext ctx;
  Deadline(&ctx);
  ctx.AddMetadata("x-request-id", "bad-1");
  EXPECT_EQ(stub->Estimate(&ctx, bad, &r).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  const auto& md = ctx.GetServerTrailingMetadata();
  ASSERT_NE(md.find("x-request-id"), md.end());
  EXPECT_EQ(
      std::string(md.find("x-request-id")->second.data(), md.find("x-request-id")->second.size()),
      "bad-1");
  // The periodic summary counts these four calls by status, then starts over.
  const std::string summary = server->service().TakeSummary();
  EXPECT_EQ(
      summary.rfind("4 Estimate calls / stream frames (OK 3, INVALID_ARGUMENT 1); compute p50 ", 0),
      0u)
      << summary;
  EXPECT_EQ(server->service().TakeSummary().rfind("0 Estimate calls / stream frames;", 0), 0u);
}

TEST_F(ServerTest, BadInputGetsExactCodesAndTheServerKeepsServing) {
  auto server = StartServer();
  const v1::EstimateRequest good = testing::RequestFor(frame_->frame, "good");
  struct Case {
    const char* name;
    std::function<void(v1::EstimateRequest&)> edit;
    grpc::StatusCode code;
    const char* says;
  };
  const std::vector<Case> cases = {
      {"depth size",
       [](auto& r) {
         r.mutable_frame()->mutable_depth()->set_encoding(
             v1::DepthImage::DEPTH_ENCODING_RAW_UINT16_LE);
         r.mutable_frame()->mutable_depth()->set_data(std::string(1000, '\0'));
       },
       grpc::StatusCode::INVALID_ARGUMENT, "expected width * height * 2 = 614400"},
      {"zero fx", [](auto& r) { r.mutable_frame()->mutable_depth_intrinsics()->set_fx(0); },
       grpc::StatusCode::INVALID_ARGUMENT, "fx"},
      {"nan fy",
       [](auto& r) { r.mutable_frame()->mutable_depth_intrinsics()->set_fy(std::nan("")); },
       grpc::StatusCode::INVALID_ARGUMENT, "fy"},
      {"zero width", [](auto& r) { r.mutable_frame()->mutable_depth_intrinsics()->set_width(0); },
       grpc::StatusCode::INVALID_ARGUMENT, "size"},
      {"missing depth", [](auto& r) { r.mutable_frame()->clear_depth(); },
       grpc::StatusCode::INVALID_ARGUMENT, "frame.depth is missing"},
      {"empty depth", [](auto& r) { r.mutable_frame()->mutable_depth()->clear_data(); },
       grpc::StatusCode::INVALID_ARGUMENT, "depth.data is empty"},
      {"zero scale", [](auto& r) { r.mutable_frame()->mutable_depth()->set_metres_per_unit(0); },
       grpc::StatusCode::INVALID_ARGUMENT, "metres_per_unit"},
      {"corrupt png",
       [](auto& r) { r.mutable_frame()->mutable_depth()->set_data("\x89PNG garbage"); },
       grpc::StatusCode::INVALID_ARGUMENT, "depth PNG"},
      {"no valid depth",
       [](auto& r) {
         r.mutable_frame()->mutable_depth()->set_encoding(
             v1::DepthImage::DEPTH_ENCODING_RAW_UINT16_LE);
         r.mutable_frame()->mutable_depth()->set_data(std::string(640 * 480 * 2, '\0'));
       },
       grpc::StatusCode::INVALID_ARGUMENT, "no valid"},
      {"colour size",
       [](auto& r) {
         r.mutable_frame()->mutable_color()->set_encoding(v1::ColorImage::COLOR_ENCODING_RAW_RGB8);
         r.mutable_frame()->mutable_color()->set_data(std::string(12, '\0'));
       },
       grpc::StatusCode::INVALID_ARGUMENT, "expected width * height * 3"},
      {"unknown object", [](auto& r) { r.add_object_ids(77); }, grpc::StatusCode::INVALID_ARGUMENT,
       "unknown object id 77"},
      {"score threshold", [](auto& r) { r.set_score_threshold(3); },
       grpc::StatusCode::INVALID_ARGUMENT, "score_threshold"},
      {"workspace", [](auto& r) { r.mutable_workspace()->mutable_max_m()->set_z(-1); },
       grpc::StatusCode::INVALID_ARGUMENT, "workspace"},
      {"pipeline", [](auto& r) { r.set_pipeline("nope"); }, grpc::StatusCode::INVALID_ARGUMENT,
       "unknown pipeline"},
  };
  for (const auto& c : cases) {
    v1::EstimateRequest req = good;
    c.edit(req);
    v1::EstimateResponse resp;
    const grpc::Status s = Estimate(server->port(), req, &resp);
    EXPECT_EQ(s.error_code(), c.code) << c.name << ": " << s.error_message();
    EXPECT_NE(s.error_message().find(c.says), std::string::npos)
        << c.name << ": " << s.error_message();
  }
  // A 100 MB message is refused by the transport before any work.
  v1::EstimateRequest huge = good;
  huge.mutable_frame()->mutable_color()->set_data(std::string(100u << 20, 'x'));
  v1::EstimateResponse resp;
  const grpc::Status s = Estimate(server->port(), huge, &resp, /*max_mb=*/256);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
  EXPECT_FALSE(s.error_message().empty());
  // Still serving.
  EXPECT_TRUE(Estimate(server->port(), good, &resp).ok());
  EXPECT_EQ(Health(server->port(), ""), HealthCheckResponse::SERVING);
}

TEST_F(ServerTest, AFullQueueAnswersResourceExhaustedAtOnce) {
  auto server = StartServer(/*workers=*/1, /*queue=*/1);
  const v1::EstimateRequest req = testing::RequestFor(frame_->frame, "burst");
  constexpr int kCalls = 6;
  const std::vector<grpc::Status> statuses = Burst(server->port(), req, kCalls);
  int ok = 0, exhausted = 0;
  for (const auto& s : statuses) {
    ok += s.ok();
    exhausted += s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED;
    if (!s.ok()) {
      EXPECT_NE(s.error_message().find("queue full"), std::string::npos) << s.error_message();
    }
  }
  EXPECT_GE(ok, 1);
  EXPECT_GE(exhausted, 1);
  EXPECT_EQ(ok + exhausted, kCalls);
}

TEST_F(ServerTest, ListObjectsAndServerInfoDescribeTheBundle) {
  auto server = StartServer(2, 5);
  auto stub = v1::Perception::NewStub(Channel(server->port()));
  grpc::ClientContext c1;
  Deadline(&c1);
  v1::ListObjectsResponse objects;
  ASSERT_TRUE(stub->ListObjects(&c1, v1::ListObjectsRequest(), &objects).ok());
  EXPECT_EQ(objects.bundle_id(), "itest");
  ASSERT_EQ(objects.objects_size(), 4);
  EXPECT_EQ(objects.objects(3).name(), "drill");
  EXPECT_GT(objects.objects(3).diameter_m(), 0.2);
  grpc::ClientContext c2;
  Deadline(&c2);
  v1::ServerInfo info;
  ASSERT_TRUE(stub->GetServerInfo(&c2, v1::GetServerInfoRequest(), &info).ok());
  EXPECT_EQ(info.workers(), 2u);
  EXPECT_EQ(info.queue_capacity(), 5u);
  EXPECT_EQ(info.default_pipeline(), "baseline");
  ASSERT_EQ(info.pipelines_size(), 1);
  EXPECT_EQ(info.recognizers(0), "orr");
  // What a request may name for each pipeline, as its plug-in declares it.
  ASSERT_EQ(info.pipeline_vocabulary_size(), 1);
  const v1::PipelineVocabulary& v = info.pipeline_vocabulary(0);
  auto list = [](const auto& field) {
    return std::vector<std::string>(field.begin(), field.end());
  };
  EXPECT_EQ(v.name(), "baseline");
  EXPECT_EQ(list(v.registrations()), (std::vector<std::string>{"B", "GB", "GO"}));
  EXPECT_EQ(list(v.segmentations()),
            std::vector<std::string>{"none"});  // no ground truth on the wire
  EXPECT_EQ(list(v.recognizers()), (std::vector<std::string>{"orr", "ppf", "union"}));
  // The client checks its flags against that, with the server's words.
  EXPECT_EQ(CheckChoices(info, "", "GB", "none", "orr"), "");
  EXPECT_EQ(CheckChoices(info, "baseline", "", "", ""), "");
  EXPECT_EQ(CheckChoices(info, "", "SORSAC", "", ""),
            "registration 'SORSAC' is not one of pipeline baseline's: B, GB, GO");
  EXPECT_EQ(CheckChoices(info, "", "", "predicted", ""),
            "segmentation 'predicted' is not one of pipeline baseline's: none");
  EXPECT_EQ(CheckChoices(info, "", "", "", "pcl"),  // loaded only with --enable-pcl
            "recognizer 'pcl' is not one of pipeline baseline's: orr, ppf, union");
  EXPECT_EQ(CheckChoices(info, "textured", "GB", "", ""),
            "pipeline 'textured' is not one of the server's: baseline");
  // And the server refuses what the client would.
  v1::EstimateRequest bad = testing::RequestFor(frame_->frame, "f");
  bad.set_registration("SORSAC");
  v1::EstimateResponse resp;
  const grpc::Status refused = Estimate(server->port(), bad, &resp);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(refused.error_message().find("is not one of pipeline baseline's; expected B, GB, GO"),
            std::string::npos)
      << refused.error_message();
}

// A lone request takes every idle core; the ones started while they are taken get one each
// (oversubscribed, never zero); released cores go to the next request.
TEST(CoreShareTest, ALoneRequestTakesTheIdleCoresAndLaterOnesAtLeastOne) {
  CoreShare share(3);
  {
    CoreShare::Lease a = share.Acquire();
    EXPECT_EQ(a.threads(), 3);
    CoreShare::Lease b = share.Acquire();
    EXPECT_EQ(b.threads(), 1);
    EXPECT_EQ(share.in_use(), 4);
  }
  EXPECT_EQ(share.in_use(), 0);
  CoreShare::Lease c = share.Acquire();
  EXPECT_EQ(c.threads(), 3);
  std::optional<CoreShare::Lease> d;
  {
    CoreShare::Lease moved = std::move(c);  // a moved-from lease releases nothing
    EXPECT_EQ(share.in_use(), 3);
  }
  EXPECT_EQ(share.in_use(), 0);
  d.emplace(share.Acquire());
  CoreShare::Lease e = share.Acquire();
  EXPECT_EQ(e.threads(), 1);
  d.reset();
  EXPECT_EQ(share.Acquire().threads(), 2);  // e still holds one
  EXPECT_EQ(CoreShare(0).Acquire().threads(), 1);
}

// With shared cores the answer says how many threads the pipeline had, and ServerInfo
// reports the sharing instead of a fixed count.
TEST_F(ServerTest, ALoneRequestRunsOnTheSharedCores) {
  ServerRunnerOptions o;
  o.service.shared_cores = 3;
  auto shared = StartServer(2, 8, true, o);
  v1::EstimateResponse resp;
  ASSERT_TRUE(Estimate(shared->port(), testing::RequestFor(frame_->frame, "f"), &resp).ok());
  EXPECT_EQ(resp.threads(), 3u);
  auto stub = v1::Perception::NewStub(Channel(shared->port()));
  grpc::ClientContext ctx;
  Deadline(&ctx);
  v1::ServerInfo info;
  ASSERT_TRUE(stub->GetServerInfo(&ctx, v1::GetServerInfoRequest(), &info).ok());
  EXPECT_EQ(info.shared_cores(), 3u);
  EXPECT_EQ(info.threads_per_worker(), 0u);

  auto fixed = StartServer(2, 8);  // ServiceOptions default: 1 thread per worker, no sharing
  v1::EstimateResponse one;
  ASSERT_TRUE(Estimate(fixed->port(), testing::RequestFor(frame_->frame, "f"), &one).ok());
  EXPECT_EQ(one.threads(), 1u);
}

}  // namespace
}  // namespace scenepose
