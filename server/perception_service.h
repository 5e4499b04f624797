// scenepose.v1.Perception on gRPC's callback API. Handlers stay short: Estimate hands the
// request to the worker pool at once (RESOURCE_EXHAUSTED when full) and the worker decodes,
// runs the pipeline and finishes the call. ListObjects / GetServerInfo only read the bundle.
#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "pipeline/pipeline.h"
#include "scenepose/v1/perception.grpc.pb.h"
#include "worker_pool.h"

namespace scenepose {

struct ServiceOptions {
  int workers = 2;             ///< worker threads, >= 1
  int queue_capacity = 8;      ///< requests waiting for a worker, >= 1
  int threads_per_worker = 1;  ///< data-parallel threads inside one request, >= 1
  uint64_t max_message_bytes = 64ull << 20;
  std::string build_version;
};

class PerceptionService final : public ::scenepose::v1::Perception::CallbackService {
 public:
  explicit PerceptionService(ServiceOptions options);
  ~PerceptionService() override;

  /// Makes the service answer with this bundle (before: UNAVAILABLE).
  void SetBundle(std::shared_ptr<const ModelBundle> bundle);
  /// Stops admitting work (UNAVAILABLE), finishes what is queued, joins the workers.
  void Drain();
  /// One line about the Estimate calls answered since the last call (counts by status,
  /// compute p50 / p99 of the OK ones, the queue now), and starts a new period.
  std::string TakeSummary();

  grpc::ServerUnaryReactor* Estimate(grpc::CallbackServerContext* ctx,
                                     const ::scenepose::v1::EstimateRequest* request,
                                     ::scenepose::v1::EstimateResponse* response) override;
  grpc::ServerUnaryReactor* ListObjects(grpc::CallbackServerContext* ctx,
                                        const ::scenepose::v1::ListObjectsRequest* request,
                                        ::scenepose::v1::ListObjectsResponse* response) override;
  grpc::ServerUnaryReactor* GetServerInfo(grpc::CallbackServerContext* ctx,
                                          const ::scenepose::v1::GetServerInfoRequest* request,
                                          ::scenepose::v1::ServerInfo* response) override;

 private:
  std::shared_ptr<const Pipeline> pipeline() const;
  void RunEstimate(grpc::CallbackServerContext* ctx, const ::scenepose::v1::EstimateRequest* request,
                   ::scenepose::v1::EstimateResponse* response, grpc::ServerUnaryReactor* reactor,
                   const std::shared_ptr<const Pipeline>& pipeline,
                   WorkerPool::Clock::duration queued) const;

  /// Records the answer for the summary, then finishes the call.
  void Finish(grpc::ServerUnaryReactor* reactor, const grpc::Status& status, double compute_ms = -1.0) const;

  ServiceOptions options_;
  mutable std::mutex stats_mu_;
  mutable std::map<int, int64_t> period_codes_;    // gRPC status code -> answers this period
  mutable std::vector<double> period_compute_ms_;  // OK answers this period
  mutable std::mutex mu_;
  std::shared_ptr<const Pipeline> pipeline_;
  bool draining_ = false;
  WorkerPool pool_;
};

}  // namespace scenepose
