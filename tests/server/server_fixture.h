// The in-process server fixture of the loopback tests (server_test.cc, stream_security_test.cc):
// one trained procedural bundle and one rendered frame per test suite, servers started per test.
#pragma once

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <condition_variable>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "grpc/health/v1/health.grpc.pb.h"
#include "server_runner.h"
#include "server_test_support.h"
#include "time_scale.h"

namespace scenepose {
namespace fs = std::filesystem;
using grpc::health::v1::HealthCheckResponse;

class ServerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(fs::temp_directory_path() /
                         ("scenepose_server_" + std::to_string(::getpid())));
    fs::remove_all(*root_);
    bundle_dir_ = new std::string(testing::TrainProceduralBundle(*root_));
    objects_ = new std::vector<SynthObject>(testing::ProceduralSynthObjects());
    frame_ = new RenderedFrame(testing::RenderScene(*objects_, 31));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
    delete bundle_dir_;
    delete objects_;
    delete frame_;
  }

  std::unique_ptr<ServerRunner> StartServer(int workers = 2,
                                            int queue = 8,
                                            bool load = true,
                                            ServerRunnerOptions o = {}) {
    o.listen = "127.0.0.1:0";
    o.service.workers = workers;
    o.service.queue_capacity = queue;
    o.service.max_message_bytes = 64ull << 20;
    auto r = ServerRunner::Start(o);
    EXPECT_TRUE(r.ok()) << r.status();
    if (load) {
      EXPECT_TRUE((*r)->LoadBundle(*bundle_dir_, {}).ok());
    }
    return std::move(*r);
  }
  static std::shared_ptr<grpc::Channel> Channel(int port, int max_mb = 64) {
    grpc::ChannelArguments args;
    args.SetMaxSendMessageSize(max_mb << 20);
    args.SetMaxReceiveMessageSize(max_mb << 20);
    return grpc::CreateCustomChannel("127.0.0.1:" + std::to_string(port),
                                     grpc::InsecureChannelCredentials(), args);
  }
  /// `ms` scaled for slow builds (time_scale.h).
  static void Deadline(grpc::ClientContext* ctx, int ms = 30000) {
    ctx->set_deadline(testing::DeadlineIn(std::chrono::milliseconds(ms)));
  }
  static HealthCheckResponse::ServingStatus Health(int port, const std::string& service) {
    auto stub = grpc::health::v1::Health::NewStub(Channel(port));
    grpc::ClientContext ctx;
    Deadline(&ctx, 5000);
    grpc::health::v1::HealthCheckRequest req;
    req.set_service(service);
    HealthCheckResponse resp;
    EXPECT_TRUE(stub->Check(&ctx, req, &resp).ok());
    return resp.status();
  }
  static grpc::Status Estimate(int port,
                               const v1::EstimateRequest& req,
                               v1::EstimateResponse* resp,
                               int max_mb = 64) {
    auto stub = v1::Perception::NewStub(Channel(port, max_mb));
    grpc::ClientContext ctx;
    Deadline(&ctx);
    return stub->Estimate(&ctx, req, resp);
  }
  // kCalls copies of req sent at once on one channel (async), their statuses once all answered.
  static std::vector<grpc::Status> Burst(int port, const v1::EstimateRequest& req, int calls) {
    auto stub = v1::Perception::NewStub(Channel(port));
    std::mutex mu;
    std::condition_variable cv;
    int done = 0;
    std::vector<grpc::Status> statuses(calls);
    std::vector<std::unique_ptr<grpc::ClientContext>> ctxs;
    std::vector<v1::EstimateResponse> resps(calls);
    for (int i = 0; i < calls; ++i) {
      ctxs.push_back(std::make_unique<grpc::ClientContext>());
      Deadline(ctxs.back().get(), 60000);
      stub->async()->Estimate(ctxs.back().get(), &req, &resps[i], [&, i](grpc::Status st) {
        std::lock_guard<std::mutex> lock(mu);
        statuses[i] = st;
        ++done;
        cv.notify_all();
      });
    }
    std::unique_lock<std::mutex> lock(mu);
    cv.wait(lock, [&] { return done == calls; });
    return statuses;
  }

  static fs::path* root_;
  static std::string* bundle_dir_;
  static std::vector<SynthObject>* objects_;
  static RenderedFrame* frame_;
};
inline fs::path* ServerTest::root_ = nullptr;
inline std::string* ServerTest::bundle_dir_ = nullptr;
inline std::vector<SynthObject>* ServerTest::objects_ = nullptr;
inline RenderedFrame* ServerTest::frame_ = nullptr;

}  // namespace scenepose
