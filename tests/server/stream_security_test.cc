// In-process loopback tests of the production features: StreamEstimate (order, per-frame
// errors, newest_only skipping), bearer tokens, TLS and mutual TLS (throw-away certificates
// from openssl), structured error details, Admin.ReloadBundle with requests in flight, the
// Prometheus endpoint, and the client library's retries.
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <fstream>
#include <map>
#include <mutex>
#include <regex>
#include <set>
#include <thread>

#include "scenepose_client.h"
#include "server_fixture.h"
#include "wire/error_details.h"
#include "wire/frame_codec.h"

namespace scenepose {
namespace {

class ServiceFeatureTest : public ServerTest {
 protected:
  static std::unique_ptr<Client> ClientFor(int port, ClientOptions o = {}) {
    o.server = (o.tls_ca_file.empty() ? "127.0.0.1:" : "localhost:") + std::to_string(port);
    auto c = Client::Connect(o);
    EXPECT_TRUE(c.ok()) << c.status();
    return std::move(*c);
  }
  static v1::EstimateRequest Request(const std::string& id) {
    return testing::RequestFor(frame_->frame, id);
  }
  static v1::EstimateRequest BadRequest(const std::string& id) {
    v1::EstimateRequest r = Request(id);
    r.mutable_frame()->mutable_depth_intrinsics()->set_fx(0);
    return r;
  }
  // The first metric line `name{labels} value` whose text starts with `prefix`; -1 if none.
  static double Metric(const std::string& text, const std::string& prefix) {
    std::istringstream in(text);
    for (std::string line; std::getline(in, line);) {
      if (line.rfind(prefix + " ", 0) == 0) return std::stod(line.substr(prefix.size() + 1));
    }
    return -1;
  }
};

// Writes the requests from a second thread, reads every answer on this one.
std::vector<v1::EstimateResponse> RunStream(Client& client,
                                            const std::vector<v1::EstimateRequest>& requests,
                                            grpc::Status* finish) {
  auto stream = client.OpenStream(120000);
  std::thread writer([&] {
    for (const auto& r : requests)
      if (!stream->Write(r)) break;
    stream->WritesDone();
  });
  std::vector<v1::EstimateResponse> out;
  v1::EstimateResponse resp;
  while (stream->Read(&resp)) out.push_back(resp);
  writer.join();
  *finish = stream->Finish();
  return out;
}

// A tracking stream (track on its first frame): frames run in order, the first and every
// track_full_every-th run the full detection, the others are tracked from the previous
// frame, and every detection keeps its track id. Estimate refuses track.
TEST_F(ServiceFeatureTest, ATrackingStreamKeepsTrackIdsAndTracksBetweenFullDetections) {
  auto server = StartServer(/*workers=*/2, /*queue=*/8);
  auto client = ClientFor(server->port());
  std::vector<v1::EstimateRequest> reqs;
  for (int i = 0; i < 5; ++i) {
    reqs.push_back(Request("t" + std::to_string(i)));
    reqs.back().set_track(true);
    reqs.back().set_track_full_every(3);
  }
  grpc::Status finish;
  const auto answers = RunStream(*client, reqs, &finish);
  ASSERT_TRUE(finish.ok()) << finish.error_message();
  ASSERT_EQ(answers.size(), 5u);
  std::set<uint64_t> ids;
  for (const auto& d : answers[0].detections()) ids.insert(d.track_id());
  ASSERT_GE(ids.size(), 2u);
  EXPECT_EQ(ids.count(0), 0u);
  for (size_t i = 0; i < answers.size(); ++i) {
    ASSERT_EQ(answers[i].frame_status(), v1::EstimateResponse::FRAME_STATUS_OK)
        << answers[i].error_message();
    EXPECT_EQ(answers[i].frame_id(), "t" + std::to_string(i));
    EXPECT_EQ(answers[i].tracked(), i % 3 != 0) << "frame " << i;
    std::set<uint64_t> here;
    for (const auto& d : answers[i].detections()) here.insert(d.track_id());
    EXPECT_EQ(here, ids) << "frame " << i;  // the same frame each time: the same tracks
  }
  v1::EstimateResponse resp;
  v1::EstimateRequest unary = Request("u");
  unary.set_track(true);
  const grpc::Status s = client->Estimate(unary, &resp);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("StreamEstimate"), std::string::npos) << s.error_message();
}

// A fusing stream (fuse on its first frame, frames with camera_to_world): every answer
// carries the scene; the same view twice supports the same instances from views 0 and 1,
// reset_scene starts a new scene with new ids, a frame without its camera pose and a frame
// beyond fusion_max_views are answered on the stream with their codes. Estimate refuses fuse.
TEST_F(ServiceFeatureTest, AFusingStreamBuildsOneSceneInTheWorld) {
  auto server = StartServer(/*workers=*/2, /*queue=*/8);
  auto client = ClientFor(server->port());
  ASSERT_TRUE(frame_->frame.camera_to_world.has_value());
  std::vector<v1::EstimateRequest> reqs;
  for (int i = 0; i < 5; ++i) {
    reqs.push_back(Request("w" + std::to_string(i)));
    reqs.back().set_fuse(i == 0);
    reqs.back().set_fusion_max_views(3);
  }
  reqs[2].set_reset_scene(true);
  reqs[3].mutable_frame()->clear_camera_to_world();
  grpc::Status finish;
  const auto answers = RunStream(*client, reqs, &finish);
  ASSERT_TRUE(finish.ok()) << finish.error_message();
  ASSERT_EQ(answers.size(), 5u);
  for (int i : {0, 1, 2}) {
    ASSERT_EQ(answers[i].frame_status(), v1::EstimateResponse::FRAME_STATUS_OK)
        << answers[i].error_message();
    ASSERT_GE(answers[i].detections_size(), 2);
    for (const auto& d : answers[i].detections()) {
      const Detection got = DetectionFromProto(d);
      ASSERT_TRUE(got.pose_in_world.has_value());
      EXPECT_TRUE(got.pose_in_world->isApprox(*frame_->frame.camera_to_world * got.pose, 1e-5));
    }
  }
  EXPECT_EQ(answers[0].scene_views(), 1u);
  EXPECT_EQ(answers[1].scene_views(), 2u);
  EXPECT_EQ(answers[2].scene_views(), 1u);
  std::map<uint64_t, int> first;
  for (const auto& s : answers[0].scene_instances()) {
    first[s.id()] = s.object_id();
    EXPECT_EQ(std::vector<uint32_t>(s.views().begin(), s.views().end()), std::vector<uint32_t>{0});
  }
  ASSERT_GE(first.size(), 2u);
  int both = 0;
  for (const auto& s : answers[1].scene_instances()) {
    ASSERT_TRUE(first.count(s.id())) << "the same view started instance " << s.id();
    EXPECT_EQ(first[s.id()], s.object_id());
    both += s.views_size() == 2;
    EXPECT_GE(s.probability(), 0.0f);
    EXPECT_LE(s.probability(), 1.0f);
  }
  EXPECT_GE(both, 2);
  for (const auto& s : answers[2].scene_instances())
    EXPECT_GT(s.id(), first.rbegin()->first) << "reset keeps ids";
  bool timed = false;
  for (const auto& t : answers[2].timings()) timed = timed || t.stage() == "fuse";
  EXPECT_TRUE(timed);
  EXPECT_EQ(answers[3].frame_status(), v1::EstimateResponse::FRAME_STATUS_ERROR);
  EXPECT_EQ(answers[3].error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(answers[3].error_message().find("camera_to_world"), std::string::npos)
      << answers[3].error_message();
  // Views since the reset: w2, w4; max 3, so w4 fits. A second stream capped at one view:
  EXPECT_EQ(answers[4].frame_status(), v1::EstimateResponse::FRAME_STATUS_OK)
      << answers[4].error_message();
  std::vector<v1::EstimateRequest> capped = {Request("c0"), Request("c1")};
  capped[0].set_fuse(true);
  capped[0].set_fusion_max_views(1);
  const auto c = RunStream(*client, capped, &finish);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c[0].frame_status(), v1::EstimateResponse::FRAME_STATUS_OK);
  EXPECT_EQ(c[1].frame_status(), v1::EstimateResponse::FRAME_STATUS_ERROR);
  EXPECT_EQ(c[1].error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(c[1].error_message().find("max_views"), std::string::npos) << c[1].error_message();
  v1::EstimateResponse resp;
  v1::EstimateRequest unary = Request("u");
  unary.set_fuse(true);
  const grpc::Status s = client->Estimate(unary, &resp);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("StreamEstimate"), std::string::npos) << s.error_message();
}

TEST_F(ServiceFeatureTest, StreamAnswersEveryFrameInOrderAndABadFrameDoesNotEndIt) {
  auto server = StartServer(/*workers=*/2, /*queue=*/8);
  auto client = ClientFor(server->port());
  std::vector<v1::EstimateRequest> reqs = {Request("f0"), Request("f1"), BadRequest("f2"),
                                           Request("f3"), Request("f4")};
  grpc::Status finish;
  const auto answers = RunStream(*client, reqs, &finish);
  ASSERT_TRUE(finish.ok()) << finish.error_message();
  ASSERT_EQ(answers.size(), 5u);
  for (size_t i = 0; i < answers.size(); ++i) {
    EXPECT_EQ(answers[i].frame_id(), "f" + std::to_string(i));
    EXPECT_EQ(answers[i].timestamp().seconds(), 1765000000);
    if (i == 2) {
      EXPECT_EQ(answers[i].frame_status(), v1::EstimateResponse::FRAME_STATUS_ERROR);
      EXPECT_EQ(answers[i].error_code(), grpc::StatusCode::INVALID_ARGUMENT);
      EXPECT_NE(answers[i].error_message().find("fx"), std::string::npos)
          << answers[i].error_message();
      EXPECT_EQ(answers[i].detections_size(), 0);
    } else {
      EXPECT_EQ(answers[i].frame_status(), v1::EstimateResponse::FRAME_STATUS_OK);
      EXPECT_GE(answers[i].detections_size(), 2) << "frame " << i;
      EXPECT_GT(answers[i].compute_ms(), 0);
      EXPECT_EQ(answers[i].bundle_id(), "itest");
    }
  }
  // Frames of one stream get ids of their own under the stream's.
  EXPECT_NE(answers[0].request_id(), answers[1].request_id());
  EXPECT_EQ(answers[0].request_id().substr(0, answers[0].request_id().find('/')),
            answers[1].request_id().substr(0, answers[1].request_id().find('/')));
  const std::string metrics = server->service().metrics().Text();
  EXPECT_EQ(Metric(metrics, R"(scenepose_requests_total{code="OK",method="StreamEstimate"})"), 4);
  EXPECT_EQ(Metric(metrics,
                   R"(scenepose_requests_total{code="INVALID_ARGUMENT",method="StreamEstimate"})"),
            1);
}

TEST_F(ServiceFeatureTest, NewestOnlySkipsFramesThatWaitedAndRunsTheNewest) {
  auto server = StartServer(/*workers=*/1, /*queue=*/4);
  auto client = ClientFor(server->port());
  std::vector<v1::EstimateRequest> reqs;
  for (int i = 0; i < 6; ++i) {
    reqs.push_back(Request("n" + std::to_string(i)));
    reqs.back().set_newest_only(true);
  }
  grpc::Status finish;
  const auto answers = RunStream(*client, reqs, &finish);
  ASSERT_TRUE(finish.ok()) << finish.error_message();
  ASSERT_EQ(answers.size(), 6u);
  int ok = 0, skipped = 0;
  for (size_t i = 0; i < answers.size(); ++i) {
    EXPECT_EQ(answers[i].frame_id(), "n" + std::to_string(i));
    if (answers[i].frame_status() == v1::EstimateResponse::FRAME_STATUS_SKIPPED) {
      ++skipped;
      EXPECT_EQ(answers[i].detections_size(), 0);
      EXPECT_EQ(answers[i].compute_ms(), 0);
    } else {
      ASSERT_EQ(answers[i].frame_status(), v1::EstimateResponse::FRAME_STATUS_OK)
          << answers[i].error_message();
      ++ok;
      EXPECT_GE(answers[i].detections_size(), 2);
    }
  }
  // One worker, six frames written at once: the first runs, the newest runs, and at least one
  // frame that waited behind the first was replaced.
  EXPECT_EQ(answers[0].frame_status(), v1::EstimateResponse::FRAME_STATUS_OK);
  EXPECT_EQ(answers[5].frame_status(), v1::EstimateResponse::FRAME_STATUS_OK);
  EXPECT_GE(skipped, 1);
  EXPECT_EQ(ok + skipped, 6);
  const std::string metrics = server->service().metrics().Text();
  EXPECT_EQ(Metric(metrics, "scenepose_frames_skipped_total"), skipped);
  EXPECT_EQ(Metric(metrics, R"(scenepose_requests_total{code="SKIPPED",method="StreamEstimate"})"),
            skipped);
}

TEST_F(ServiceFeatureTest, WithoutNewestOnlyAStreamKeepsAtMostWorkersFramesOnThePool) {
  // One worker and a one-slot queue: a stream of 4 frames must never overflow the queue (it
  // holds its frames back, so none is refused) and every frame is computed.
  auto server = StartServer(/*workers=*/1, /*queue=*/1);
  auto client = ClientFor(server->port());
  std::vector<v1::EstimateRequest> reqs;
  for (int i = 0; i < 4; ++i) reqs.push_back(Request("q" + std::to_string(i)));
  grpc::Status finish;
  const auto answers = RunStream(*client, reqs, &finish);
  ASSERT_TRUE(finish.ok());
  ASSERT_EQ(answers.size(), 4u);
  for (size_t i = 0; i < answers.size(); ++i) {
    EXPECT_EQ(answers[i].frame_status(), v1::EstimateResponse::FRAME_STATUS_OK)
        << answers[i].error_message();
    // A frame put on the pool behind the one before waits about that frame's compute time;
    // held back in flow control it is queued only once the worker is free. A ratio of the
    // same frames' own times, not a wall-clock bound (was queue_ms < 50).
    if (i > 0) {
      EXPECT_LT(answers[i].queue_ms(), 0.5 * answers[i - 1].compute_ms())
          << "frame " << i << " waited on the pool instead of in flow control";
    }
  }
}

TEST_F(ServiceFeatureTest, ABearerTokenIsCheckedBeforeAnyWork) {
  ServerRunnerOptions o;
  o.service.auth_token = "s3cret-token";
  o.admin_token = "admin-token";
  auto server = StartServer(2, 8, true, o);
  const int port = server->port();
  v1::EstimateResponse resp;
  // No token, a wrong one: UNAUTHENTICATED with the reason, and nothing was queued or run.
  grpc::Status s = Estimate(port, Request("t"), &resp);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  ErrorDetails d;
  ASSERT_TRUE(ParseErrorDetails(s, &d));
  EXPECT_EQ(d.reason, "MISSING_TOKEN");
  ClientOptions wrong;
  wrong.token = "s3cret-tokeX";
  auto bad = ClientFor(port, wrong);
  s = bad->Estimate(Request("t"), &resp);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  ASSERT_TRUE(ParseErrorDetails(s, &d));
  EXPECT_EQ(d.reason, "BAD_TOKEN");
  v1::ListObjectsResponse objects;
  EXPECT_EQ(bad->ListObjects(&objects).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  grpc::Status finish;
  EXPECT_TRUE(RunStream(*bad, {Request("s")}, &finish).empty());
  EXPECT_EQ(finish.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(Metric(server->service().metrics().Text(), "scenepose_compute_seconds_count"), 0);
  // Health stays open for probes and load balancers.
  EXPECT_EQ(Health(port, ""), HealthCheckResponse::SERVING);
  // The right token works; the Admin service wants its own.
  ClientOptions right;
  right.token = "s3cret-token";
  auto good = ClientFor(port, right);
  ASSERT_TRUE(good->Estimate(Request("t"), &resp).ok());
  EXPECT_GE(resp.detections_size(), 2);
  v1::ReloadBundleResponse reloaded;
  EXPECT_EQ(good->ReloadBundle("", &reloaded).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  ClientOptions admin;
  admin.token = "admin-token";
  EXPECT_TRUE(ClientFor(port, admin)->ReloadBundle("", &reloaded).ok());
  EXPECT_EQ(reloaded.bundle_generation(), 2u);
}

std::string Slurp(const fs::path& p) {
  std::ifstream in(p);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

TEST_F(ServiceFeatureTest, TlsAndMutualTls) {
  const fs::path certs = *root_ / "certs";
  testing::MakeCertificates(certs);
  ServerRunnerOptions o;
  o.tls.cert_chain_pem = Slurp(certs / "server.crt");
  o.tls.private_key_pem = Slurp(certs / "server.key");
  auto tls = StartServer(2, 8, true, o);
  ClientOptions c;
  c.tls_ca_file = (certs / "ca.crt").string();
  c.retries = 0;
  v1::EstimateResponse resp;
  ASSERT_TRUE(ClientFor(tls->port(), c)->Estimate(Request("tls"), &resp).ok());
  EXPECT_GE(resp.detections_size(), 2);
  // A plaintext client, or one trusting another CA, cannot talk to it.
  v1::ListObjectsResponse objects;
  EXPECT_EQ(ClientFor(tls->port(), ClientOptions{})->ListObjects(&objects).error_code(),
            grpc::StatusCode::UNAVAILABLE);
  ClientOptions stranger = c;
  stranger.tls_ca_file = (certs / "other.crt").string();
  EXPECT_EQ(ClientFor(tls->port(), stranger)->ListObjects(&objects).error_code(),
            grpc::StatusCode::UNAVAILABLE);

  // Mutual TLS: no client certificate, or one the CA did not sign, is refused in the handshake.
  o.tls.client_ca_pem = Slurp(certs / "ca.crt");
  auto mtls = StartServer(2, 8, true, o);
  EXPECT_EQ(ClientFor(mtls->port(), c)->ListObjects(&objects).error_code(),
            grpc::StatusCode::UNAVAILABLE);
  ClientOptions self_signed = c;
  self_signed.tls_cert_file = (certs / "other.crt").string();
  self_signed.tls_key_file = (certs / "other.key").string();
  EXPECT_EQ(ClientFor(mtls->port(), self_signed)->ListObjects(&objects).error_code(),
            grpc::StatusCode::UNAVAILABLE);
  ClientOptions robot = c;
  robot.tls_cert_file = (certs / "client.crt").string();
  robot.tls_key_file = (certs / "client.key").string();
  ASSERT_TRUE(ClientFor(mtls->port(), robot)->ListObjects(&objects).ok());
  EXPECT_EQ(objects.objects_size(), 4);
}

TEST_F(ServiceFeatureTest, ErrorsCarryStructuredDetails) {
  auto server = StartServer(1, 1);
  ClientOptions o;
  o.request_id = "robot-7-frame-99";
  auto client = ClientFor(server->port(), o);
  v1::EstimateResponse resp;
  grpc::Status s = client->Estimate(BadRequest("bad"), &resp);
  ASSERT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  ErrorDetails d;
  ASSERT_TRUE(ParseErrorDetails(s, &d));
  EXPECT_EQ(d.reason, "INVALID_FRAME");
  EXPECT_EQ(d.field, "frame");
  EXPECT_EQ(d.metadata["request_id"], "robot-7-frame-99");
  EXPECT_EQ(d.metadata["frame_id"], "bad");
  EXPECT_LT(d.retry_after_ms, 0);  // retrying a bad frame cannot help

  v1::EstimateRequest unknown = Request("unknown");
  unknown.add_object_ids(999);
  s = client->Estimate(unknown, &resp);
  ASSERT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  ASSERT_TRUE(ParseErrorDetails(s, &d));
  EXPECT_EQ(d.reason, "INVALID_REQUEST");
  EXPECT_NE(s.error_message().find("999"), std::string::npos) << s.error_message();

  // A full queue says when to come back.
  constexpr int kCalls = 5;
  const std::vector<grpc::Status> statuses = Burst(server->port(), Request("burst"), kCalls);
  int exhausted = 0;
  for (const auto& st : statuses) {
    if (st.error_code() != grpc::StatusCode::RESOURCE_EXHAUSTED) continue;
    ++exhausted;
    ASSERT_TRUE(ParseErrorDetails(st, &d));
    EXPECT_EQ(d.reason, "QUEUE_FULL");
    EXPECT_GT(d.retry_after_ms, 0);
    EXPECT_EQ(d.metadata["frame_id"], "burst");
  }
  EXPECT_GE(exhausted, 1);
}

TEST_F(ServiceFeatureTest, AdminReloadSwapsBetweenRequestsWithoutDroppingOne) {
  // A second bundle: the same models under another id, so answers say which one served them.
  const fs::path second = *root_ / "bundle2";
  fs::remove_all(second);
  fs::copy(*bundle_dir_, second, fs::copy_options::recursive);
  std::string manifest = Slurp(second / "manifest.json");
  const std::string from = "\"bundle_id\": \"itest\"";
  ASSERT_NE(manifest.find(from), std::string::npos);
  manifest.replace(manifest.find(from), from.size(), "\"bundle_id\": \"itest2\"");
  std::ofstream(second / "manifest.json") << manifest;

  ServerRunnerOptions o;
  o.admin_insecure_loopback = true;  // Admin is off without a token otherwise
  auto server = StartServer(/*workers=*/1, /*queue=*/4, /*load=*/true, o);
  auto stub = v1::Perception::NewStub(Channel(server->port()));
  // Two requests in flight (one running, one queued) when the reload starts.
  std::mutex mu;
  std::condition_variable cv;
  int done = 0;
  std::vector<grpc::Status> statuses(2);
  std::vector<v1::EstimateResponse> resps(2);
  grpc::ClientContext c0, c1;
  Deadline(&c0, 60000);
  Deadline(&c1, 60000);
  const v1::EstimateRequest r0 = Request("before0"), r1 = Request("before1");
  auto cb = [&](int i) {
    return [&, i](grpc::Status st) {
      std::lock_guard<std::mutex> lock(mu);
      statuses[i] = st;
      ++done;
      cv.notify_all();
    };
  };
  stub->async()->Estimate(&c0, &r0, &resps[0], cb(0));
  stub->async()->Estimate(&c1, &r1, &resps[1], cb(1));
  auto client = ClientFor(server->port());
  v1::ReloadBundleResponse reloaded;
  const grpc::Status rs = client->ReloadBundle(second.string(), &reloaded);
  ASSERT_TRUE(rs.ok()) << rs.error_message();
  EXPECT_EQ(reloaded.bundle_id(), "itest2");
  EXPECT_EQ(reloaded.bundle_generation(), 2u);
  EXPECT_GT(reloaded.load_ms(), 0);
  {
    std::unique_lock<std::mutex> lock(mu);
    cv.wait(lock, [&] { return done == 2; });
  }
  for (int i = 0; i < 2; ++i) {
    ASSERT_TRUE(statuses[i].ok()) << statuses[i].error_message();
    EXPECT_GE(resps[i].detections_size(), 2);
  }
  // The request already running finished on the bundle it started with.
  EXPECT_EQ(resps[0].bundle_id(), "itest");
  v1::EstimateResponse after;
  ASSERT_TRUE(client->Estimate(Request("after"), &after).ok());
  EXPECT_EQ(after.bundle_id(), "itest2");

  // A broken folder is refused with the reason; the new bundle keeps serving.
  const grpc::Status broken = client->ReloadBundle((*root_ / "no-such-bundle").string(), &reloaded);
  EXPECT_EQ(broken.error_code(), grpc::StatusCode::NOT_FOUND);
  ErrorDetails d;
  ASSERT_TRUE(ParseErrorDetails(broken, &d));
  EXPECT_EQ(d.reason, "BUNDLE_REFUSED");
  v1::ServerInfo info;
  ASSERT_TRUE(client->GetServerInfo(&info).ok());
  EXPECT_EQ(info.bundle_id(), "itest2");
  EXPECT_EQ(info.bundle_generation(), 2u);
  ASSERT_TRUE(client->Estimate(Request("still"), &after).ok());
  EXPECT_EQ(after.bundle_id(), "itest2");
}

TEST_F(ServiceFeatureTest, PrometheusEndpointCountsRequestsByMethodAndCode) {
  ServerRunnerOptions o;
  o.metrics_listen = "127.0.0.1:0";
  auto server = StartServer(2, 8, true, o);
  ASSERT_GT(server->metrics_port(), 0);
  auto client = ClientFor(server->port());
  v1::EstimateResponse resp;
  ASSERT_TRUE(client->Estimate(Request("m"), &resp).ok());
  v1::EstimateResponse refused;
  EXPECT_EQ(client->Estimate(BadRequest("m"), &refused).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  v1::ListObjectsResponse objects;
  ASSERT_TRUE(client->ListObjects(&objects).ok());
  const std::string page = testing::HttpGet(server->metrics_port(), "/metrics");
  ASSERT_NE(page.find("200 OK"), std::string::npos) << page.substr(0, 200);
  const std::string body = page.substr(page.find("\r\n\r\n") + 4);
  EXPECT_EQ(Metric(body, R"(scenepose_requests_total{code="OK",method="Estimate"})"), 1);
  EXPECT_EQ(Metric(body, R"(scenepose_requests_total{code="INVALID_ARGUMENT",method="Estimate"})"),
            1);
  EXPECT_EQ(Metric(body, R"(scenepose_requests_total{code="OK",method="ListObjects"})"), 1);
  EXPECT_EQ(Metric(body, "scenepose_compute_seconds_count"), 1);
  EXPECT_EQ(Metric(body, "scenepose_queue_seconds_count"), 1);
  // Compute in the histogram is the response's compute_ms.
  EXPECT_NEAR(Metric(body, "scenepose_compute_seconds_sum"), resp.compute_ms() * 1e-3, 1e-6);
  for (const char* stage : {"decode", "preprocess", "register"}) {
    EXPECT_EQ(Metric(body, std::string("scenepose_stage_seconds_count{stage=\"") + stage + "\"}"),
              1)
        << stage;
  }
  EXPECT_TRUE(std::regex_search(
      body, std::regex(R"(scenepose_bundle_info\{bundle_id="itest",version="[^"]*"\} 1)")));
  EXPECT_EQ(Metric(body, "scenepose_bundle_generation"), 1);
  EXPECT_EQ(Metric(body, "scenepose_queue_depth"), 0);
  EXPECT_EQ(Metric(body, "scenepose_in_flight"), 0);
}

TEST_F(ServiceFeatureTest, TheClientRetriesUnavailableWithBackOffAndNothingElse) {
  // Nothing listens on the port of a server that has been stopped.
  int dead_port;
  {
    auto gone = StartServer(1, 1, /*load=*/false);
    dead_port = gone->port();
  }
  ClientOptions o;
  o.retries = 2;
  o.backoff_ms = 100;
  o.deadline_ms = 2000;
  auto client = ClientFor(dead_port, o);
  v1::ListObjectsResponse objects;
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(client->ListObjects(&objects).error_code(), grpc::StatusCode::UNAVAILABLE);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(client->last_attempts(), 3);
  EXPECT_GE(ms, 300.0);  // waited 100 + 200 ms between the attempts
  // INVALID_ARGUMENT is the answer, not a reason to retry.
  auto server = StartServer(1, 2);
  auto live = ClientFor(server->port(), o);
  v1::EstimateResponse resp;
  EXPECT_EQ(live->Estimate(BadRequest("once"), &resp).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(live->last_attempts(), 1);
  // Bad options are refused before any call.
  ClientOptions bad;
  bad.tls_cert_file = "/nonexistent.crt";
  EXPECT_EQ(Client::Connect(bad).status().code(), absl::StatusCode::kInvalidArgument);
  bad = ClientOptions{};
  bad.token_file = "/nonexistent.token";
  EXPECT_EQ(Client::Connect(bad).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace scenepose
