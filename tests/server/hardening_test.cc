// Issue 13: one caller must not be able to end the process, exhaust its memory or reach what
// it should not. Each test here failed before its fix (the issue's note says how).
#include <grpcpp/generic/generic_stub.h>

#include <chrono>
#include <fstream>
#include <thread>

#include "io/image_io.h"
#include "pipelines/registry.h"
#include "scenepose_client.h"
#include "server_fixture.h"
#include "time_scale.h"
#include "wire/error_details.h"

namespace scenepose {
namespace {

class HardeningTest : public ServerTest {
 protected:
  static v1::EstimateRequest Request(const std::string& id) {
    return testing::RequestFor(frame_->frame, id);
  }
  // The value of the first metric line starting with `prefix` + " "; -1 if none.
  static double Metric(const ServerRunner& server, const std::string& prefix) {
    std::istringstream in(const_cast<ServerRunner&>(server).service().metrics().Text());
    for (std::string line; std::getline(in, line);) {
      if (line.rfind(prefix + " ", 0) == 0) return std::stod(line.substr(prefix.size() + 1));
    }
    return -1;
  }
  // A w x h frame of constant depth (no object in it), raw 16-bit millimetres, no colour.
  static v1::EstimateRequest FlatRequest(const std::string& id, int w, int h) {
    v1::EstimateRequest r;
    v1::Frame* f = r.mutable_frame();
    f->set_frame_id(id);
    auto* k = f->mutable_depth_intrinsics();
    k->set_fx(500);
    k->set_fy(500);
    k->set_cx(w / 2.0);
    k->set_cy(h / 2.0);
    k->set_width(w);
    k->set_height(h);
    f->mutable_depth()->set_encoding(v1::DepthImage::DEPTH_ENCODING_RAW_UINT16_LE);
    f->mutable_depth()->set_metres_per_unit(0.001);
    std::string depth(static_cast<size_t>(w) * h * 2, '\0');
    for (size_t i = 0; i < depth.size(); i += 2) depth[i + 1] = 3;  // 768 mm
    f->mutable_depth()->set_data(depth);
    return r;
  }
};

TEST_F(HardeningTest, AnExceptionInAStageIsAnsweredInternalAndTheServerKeepsServing) {
  ServerRunnerOptions o;
  o.service.test_stage_hook = [](const std::string& frame_id) {
    if (frame_id == "throw") throw std::runtime_error("injected by the test");
    if (frame_id == "oom") throw std::bad_alloc();
  };
  auto server = StartServer(/*workers=*/1, /*queue=*/4, /*load=*/true, o);
  v1::EstimateResponse resp;
  grpc::Status s = Estimate(server->port(), Request("throw"), &resp);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INTERNAL) << s.error_message();
  EXPECT_NE(s.error_message().find("injected by the test"), std::string::npos) << s.error_message();
  ErrorDetails d;
  ASSERT_TRUE(ParseErrorDetails(s, &d));
  EXPECT_EQ(d.reason, "EXCEPTION");
  EXPECT_FALSE(d.metadata["request_id"].empty());
  EXPECT_EQ(d.metadata["frame_id"], "throw");

  s = Estimate(server->port(), Request("oom"), &resp);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
  ASSERT_TRUE(ParseErrorDetails(s, &d));
  EXPECT_EQ(d.reason, "OUT_OF_MEMORY");

  // The same worker answers the next request.
  s = Estimate(server->port(), Request("after"), &resp);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_GE(resp.detections_size(), 2);

  // In a stream the frame that throws is answered ERROR and the stream goes on.
  ClientOptions co;
  co.server = "127.0.0.1:" + std::to_string(server->port());
  auto client = Client::Connect(co);
  ASSERT_TRUE(client.ok()) << client.status();
  auto stream = (*client)->OpenStream(120000);
  for (const char* id : {"s0", "throw", "s2"}) ASSERT_TRUE(stream->Write(Request(id)));
  stream->WritesDone();
  std::vector<v1::EstimateResponse> answers;
  for (v1::EstimateResponse r; stream->Read(&r);) answers.push_back(r);
  ASSERT_TRUE(stream->Finish().ok());
  ASSERT_EQ(answers.size(), 3u);
  EXPECT_EQ(answers[0].frame_status(), v1::EstimateResponse::FRAME_STATUS_OK);
  EXPECT_EQ(answers[1].frame_status(), v1::EstimateResponse::FRAME_STATUS_ERROR);
  EXPECT_EQ(answers[1].error_code(), grpc::StatusCode::INTERNAL);
  EXPECT_EQ(answers[2].frame_status(), v1::EstimateResponse::FRAME_STATUS_OK);
  EXPECT_EQ(Metric(*server, R"(scenepose_exceptions_total{where="Estimate"})"), 2);
  EXPECT_EQ(Metric(*server, R"(scenepose_exceptions_total{where="StreamEstimate"})"), 1);
}

TEST_F(HardeningTest, FramesAboveMaxPixelsAreRefusedFromTheirIntrinsics) {
  EXPECT_EQ(ServiceOptions{}.max_pixels, 1920u * 1080u);
  const Intrinsics& k = frame_->frame.intrinsics;
  const uint64_t pixels = static_cast<uint64_t>(k.width) * k.height;
  {
    ServerRunnerOptions o;
    o.service.max_pixels = pixels - 1;
    auto server = StartServer(1, 4, true, o);
    v1::EstimateResponse resp;
    const grpc::Status s = Estimate(server->port(), Request("big"), &resp);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
    EXPECT_NE(s.error_message().find("--max-pixels"), std::string::npos) << s.error_message();
    EXPECT_NE(s.error_message().find(std::to_string(pixels) + " pixels"), std::string::npos)
        << s.error_message();
    o.service.max_pixels = pixels;
    auto exact = StartServer(1, 4, true, o);
    EXPECT_TRUE(Estimate(exact->port(), Request("fits"), &resp).ok());
  }
  // The default refuses a decompression bomb: a few kB of PNG claiming 4000 x 3000 pixels.
  auto server = StartServer(1, 4);
  DepthImage flat(4000, 3000);
  std::fill(flat.data.begin(), flat.data.end(), 0.8f);
  auto png = EncodeDepthPng(flat, 0.001);
  ASSERT_TRUE(png.ok());
  ASSERT_LT(png->size(), 200u * 1024u);
  v1::EstimateRequest bomb = FlatRequest("bomb", 4000, 3000);
  bomb.mutable_frame()->mutable_depth()->set_encoding(v1::DepthImage::DEPTH_ENCODING_PNG16);
  bomb.mutable_frame()->mutable_depth()->set_data(*png);
  v1::EstimateResponse resp;
  const grpc::Status s = Estimate(server->port(), bomb, &resp);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
  EXPECT_NE(s.error_message().find("12000000 pixels"), std::string::npos) << s.error_message();
}

TEST_F(HardeningTest, ARequestAboveItsMemoryBudgetIsRefusedBeforeItAllocates) {
  ServerRunnerOptions o;
  o.service.request_memory_bytes = 1 << 20;  // 1 MiB: less than preprocessing a 640 x 480 frame
  auto server = StartServer(1, 4, true, o);
  v1::EstimateResponse resp;
  const grpc::Status s = Estimate(server->port(), Request("budget"), &resp);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
  EXPECT_NE(s.error_message().find("--request-memory-mb"), std::string::npos) << s.error_message();
  EXPECT_NE(s.error_message().find("preprocessing a"), std::string::npos) << s.error_message();
  ErrorDetails d;
  ASSERT_TRUE(ParseErrorDetails(s, &d));
  EXPECT_EQ(d.reason, "REQUEST_MEMORY");
}

TEST_F(HardeningTest, ANewestOnlyStreamThatIsNeverReadHoldsABoundedBuffer) {
  ServerRunnerOptions o;
  o.service.stream_max_buffered = 4;
  // Every frame takes at least 20 ms, so nearly every one waits and is skipped for a newer one.
  o.service.test_stage_hook = [](const std::string&) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  };
  auto server = StartServer(/*workers=*/1, /*queue=*/4, true, o);
  auto stub = v1::Perception::NewStub(Channel(server->port()));
  grpc::ClientContext ctx;
  Deadline(&ctx, 60000);
  auto stream = stub->StreamEstimate(&ctx);
  v1::EstimateRequest r = FlatRequest("f", 32, 24);
  r.set_newest_only(true);
  // Sends and never reads. Each skipped answer is ~60 bytes, so a few thousand of them fill
  // the client's receive window and the server can no longer write.
  std::atomic<int> written{0};
  std::thread writer([&] {
    for (int i = 0; i < 6000 && stream->Write(r); ++i) written = i + 1;
  });
  // Until the sender is held back (no write for a second), or 30 s.
  int last = -1;
  for (int i = 0; i < 300 && written < 6000; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (i % 10 == 9) {
      if (written == last) break;
      last = written;
    }
  }
  const double most = Metric(*server, "scenepose_stream_buffered_max");
  ctx.TryCancel();
  writer.join();
  // stream_max_buffered, + 1 for the frame that was in flight, + 1 for a skip by the read that
  // was already under way when the buffer filled.
  EXPECT_LE(most, 4 + 1 + 1) << written << " frames written";
  EXPECT_GE(most, 1);
  EXPECT_LT(written, 6000) << "the sender was never held back";
}

TEST_F(HardeningTest, RepeatedObjectIdsRunRegistrationOnceAndTooManyIdsAreRefused) {
  auto bundle = LoadBundle(*bundle_dir_, {});
  ASSERT_TRUE(bundle.ok()) << bundle.status();
  const Pipeline pipeline(*bundle);
  const int id = (*bundle)->objects().front().id;
  PipelineRequest once;
  once.object_ids = {id};
  once.verification = VerificationMode::kNone;
  PipelineRequest thrice = once;
  thrice.object_ids = {id, id, id};
  auto a = pipeline.Run(frame_->frame, once);
  auto b = pipeline.Run(frame_->frame, thrice);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_GT(a->stats.samples, 0);
  EXPECT_EQ(a->stats.samples, b->stats.samples);
  EXPECT_EQ(a->detections.size(), b->detections.size());
  PipelineRequest many = once;
  for (int i = 0; i < 100000; ++i) many.object_ids.push_back(1000 + i);
  auto c = pipeline.Run(frame_->frame, many);
  EXPECT_EQ(c.status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(HardeningTest, AdminIsOffWithoutATokenAndLoadsOnlyInsideTheModelsRoot) {
  const fs::path bundle(*bundle_dir_);
  {
    auto server = StartServer(1, 4);
    ClientOptions co;
    co.server = "127.0.0.1:" + std::to_string(server->port());
    auto client = Client::Connect(co);
    ASSERT_TRUE(client.ok());
    v1::ReloadBundleResponse r;
    const grpc::Status s = (*client)->ReloadBundle(bundle.string(), &r);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED) << s.error_message();
    ErrorDetails d;
    ASSERT_TRUE(ParseErrorDetails(s, &d));
    EXPECT_EQ(d.reason, "ADMIN_DISABLED");
  }
  ServerRunnerOptions o;
  o.listen = "0.0.0.0:0";
  o.admin_insecure_loopback = true;
  EXPECT_EQ(ServerRunner::Start(o).status().code(), absl::StatusCode::kInvalidArgument);

  // With a token: the bundle's own folder and its siblings load; outside the root, or through
  // a symlink that leads outside, PERMISSION_DENIED.
  o = {};
  o.admin_token = "admin";
  auto server = StartServer(1, 4, true, o);
  ClientOptions co;
  co.server = "127.0.0.1:" + std::to_string(server->port());
  co.token = "admin";  // the Admin token (Perception asks for none here)
  auto client = Client::Connect(co);
  ASSERT_TRUE(client.ok());
  v1::ReloadBundleResponse r;
  grpc::Status s = (*client)->ReloadBundle(bundle.string(), &r);
  ASSERT_TRUE(s.ok()) << s.error_message();
  const fs::path outside =
      fs::temp_directory_path() / ("scenepose_outside_" + std::to_string(::getpid()));
  fs::remove_all(outside);
  fs::copy(bundle, outside, fs::copy_options::recursive);
  const fs::path link = bundle.parent_path() / "link_to_outside";
  fs::remove(link);
  fs::create_directory_symlink(outside, link);
  for (const fs::path& p : {outside, link, bundle / ".." / ".." / outside.filename()}) {
    s = (*client)->ReloadBundle(p.string(), &r);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED)
        << p << ": " << s.error_message();
    ErrorDetails d;
    ASSERT_TRUE(ParseErrorDetails(s, &d));
    EXPECT_EQ(d.reason, "OUTSIDE_MODELS_ROOT");
    EXPECT_NE(s.error_message().find("--models-root"), std::string::npos);
  }
  // --models-root widens it.
  o.models_root = outside.parent_path().string();
  auto wide = StartServer(1, 4, true, o);
  co.server = "127.0.0.1:" + std::to_string(wide->port());
  auto wide_client = Client::Connect(co);
  ASSERT_TRUE(wide_client.ok());
  s = (*wide_client)->ReloadBundle(outside.string(), &r);
  EXPECT_TRUE(s.ok()) << s.error_message();
  fs::remove(link);
  fs::remove_all(outside);
}

// grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo with one list_services request,
// through the generic stub (the reflection protos are not installed for C++ clients).
grpc::Status ListServices(int port, std::string* answer) {
  auto channel =
      grpc::CreateChannel("127.0.0.1:" + std::to_string(port), grpc::InsecureChannelCredentials());
  grpc::GenericStub stub(channel);
  grpc::ClientContext ctx;
  ctx.set_deadline(testing::DeadlineIn(std::chrono::seconds(10)));
  const std::string list_services("\x3a\x00", 2);  // field 7 (list_services), empty string
  grpc::Slice slice(list_services);
  grpc::ByteBuffer request(&slice, 1), response;
  std::mutex mu;
  std::condition_variable cv;
  bool done = false;
  grpc::Status status;
  stub.UnaryCall(&ctx, "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo",
                 grpc::StubOptions(), &request, &response, [&](grpc::Status s) {
                   std::lock_guard<std::mutex> lock(mu);
                   status = s;
                   done = true;
                   cv.notify_all();
                 });
  std::unique_lock<std::mutex> lock(mu);
  cv.wait(lock, [&] { return done; });
  std::vector<grpc::Slice> slices;
  if (status.ok() && response.Dump(&slices).ok()) {
    for (const auto& sl : slices)
      answer->append(reinterpret_cast<const char*>(sl.begin()), sl.size());
  }
  return status;
}

TEST_F(HardeningTest, ReflectionIsOnByDefaultAndNoReflectionTurnsItOff) {
  auto server = StartServer(1, 4);
  std::string answer;
  const grpc::Status on = ListServices(server->port(), &answer);
  ASSERT_TRUE(on.ok()) << on.error_message();
  EXPECT_NE(answer.find("scenepose.v1.Perception"), std::string::npos);
  ServerRunnerOptions o;
  o.reflection = false;
  auto off = StartServer(1, 4, true, o);
  EXPECT_EQ(ListServices(off->port(), &answer).error_code(), grpc::StatusCode::UNIMPLEMENTED);
  EXPECT_EQ(Health(off->port(), ""), HealthCheckResponse::SERVING);  // probes stay open
}

}  // namespace
}  // namespace scenepose
