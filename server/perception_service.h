// scenepose.v1.Perception on gRPC's callback API. Handlers stay short: Estimate hands the
// request to the worker pool at once (RESOURCE_EXHAUSTED when full) and the worker decodes,
// runs the pipeline and finishes the call. StreamEstimate keeps up to `workers` frames of a
// stream on the pool and answers in order (see EstimateStream in the .cc). ListObjects /
// GetServerInfo only read the bundle. With a bearer token set, every call is checked before
// any work; errors carry structured details (error_details.h); metrics.h records everything.
#pragma once

#include <atomic>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "core_share.h"
#include "metrics.h"
#include "pipeline/fusion.h"
#include "pipeline/pipeline.h"
#include "pipeline/tracking.h"
#include "scenepose/v1/perception.grpc.pb.h"
#include "worker_pool.h"

namespace scenepose {

struct ServiceOptions {
  int workers = 2;             ///< worker threads, >= 1
  int queue_capacity = 8;      ///< requests waiting for a worker, >= 1
  int threads_per_worker = 1;  ///< data-parallel threads inside one request, >= 1
  /// > 0: requests share this many cores instead (CoreShare: each takes the idle ones, at
  /// least 1), and threads_per_worker is not used.
  int shared_cores = 0;
  uint64_t max_message_bytes = 64ull << 20;
  std::string build_version;
  /// Non-empty: calls need "authorization: Bearer <token>" metadata (UNAUTHENTICATED else).
  std::string auth_token;
  /// For requests that ask for none: keep only what stands on the support (--workspace).
  std::optional<SupportWorkspaceOptions> support_workspace;
  /// For requests that name none: this verification instead of the bundle's (unset = bundle's).
  std::optional<VerificationMode> verification;
  /// Largest image a request may send, pixels (--max-pixels; 0 = no limit): larger frames are
  /// refused with INVALID_ARGUMENT from their intrinsics, before any decoding.
  uint64_t max_pixels = 1920ull * 1080ull;
  /// Working memory one request may take in the pipeline's stages, bytes
  /// (--request-memory-mb; 0 = no limit); beyond it RESOURCE_EXHAUSTED.
  size_t request_memory_bytes = size_t{1024} << 20;
  /// Answers one StreamEstimate call may hold waiting to be written (--stream-buffer, >= 1):
  /// at the bound the stream stops reading, so gRPC's flow control holds the sender back. (A
  /// stream then holds at most this + workers + 1 answers: the frames on the pool finish, and
  /// a read already under way may skip one more.)
  int stream_max_buffered = 8;
  /// Fusing streams (EstimateRequest.fuse): the scene's options (--fusion-calibration gives
  /// its fused probability; the request's fusion_max_views / fusion_max_instances its caps).
  FusionOptions fusion;
  /// Tests only: called with the frame id at every stage boundary of every request (inside
  /// Pipeline::Run), e.g. to throw there.
  std::function<void(const std::string& frame_id)> test_stage_hook;
};

/// What a stream carries from frame to frame (each runs one frame at a time, in order).
struct StreamState {
  std::unique_ptr<Tracker> tracker;     ///< a tracking stream's (EstimateRequest.track)
  std::unique_ptr<SceneFusion> fusion;  ///< a fusing stream's scene (EstimateRequest.fuse)
};

class PerceptionService final : public ::scenepose::v1::Perception::CallbackService {
 public:
  explicit PerceptionService(ServiceOptions options);
  ~PerceptionService() override;

  /// Makes the service answer with this bundle (before: UNAVAILABLE); returns the bundle's
  /// generation (1 for the first).
  int SetBundle(std::shared_ptr<const ModelBundle> bundle);
  int bundle_generation() const;
  ServiceMetrics& metrics() const { return metrics_; }
  /// OK when no token is configured or the call carries it; else UNAUTHENTICATED with details.
  grpc::Status Authenticate(const grpc::CallbackServerContext* ctx, const std::string& token) const;
  /// Stops admitting work (UNAVAILABLE), finishes what is queued, joins the workers.
  void Drain();
  /// One line about the Estimate calls answered since the last call (counts by status,
  /// compute p50 / p99 of the OK ones, the queue now), and starts a new period.
  std::string TakeSummary();

  grpc::ServerUnaryReactor* Estimate(grpc::CallbackServerContext* ctx,
                                     const ::scenepose::v1::EstimateRequest* request,
                                     ::scenepose::v1::EstimateResponse* response) override;
  grpc::ServerBidiReactor<::scenepose::v1::EstimateRequest, ::scenepose::v1::EstimateResponse>*
  StreamEstimate(grpc::CallbackServerContext* ctx) override;
  grpc::ServerUnaryReactor* ListObjects(grpc::CallbackServerContext* ctx,
                                        const ::scenepose::v1::ListObjectsRequest* request,
                                        ::scenepose::v1::ListObjectsResponse* response) override;
  grpc::ServerUnaryReactor* GetServerInfo(grpc::CallbackServerContext* ctx,
                                          const ::scenepose::v1::GetServerInfoRequest* request,
                                          ::scenepose::v1::ServerInfo* response) override;

 private:
  friend class EstimateStream;
  std::shared_ptr<const Pipeline> pipeline() const;
  /// Decodes, validates and runs one request on a worker; fills `response` when OK. An
  /// exception from any stage is answered INTERNAL (RESOURCE_EXHAUSTED for bad_alloc), logged
  /// once with the request id and counted; the worker goes on.
  grpc::Status Compute(grpc::CallbackServerContext* ctx,
                       const ::scenepose::v1::EstimateRequest& request,
                       ::scenepose::v1::EstimateResponse* response,
                       const Pipeline& pipeline,
                       WorkerPool::Clock::duration queued,
                       const char* method,
                       StreamState* stream = nullptr) const;
  /// `stream` (a tracking or fusing stream's, used by one frame at a time): the frame is
  /// tracked through its tracker instead of a plain pipeline run, and fused into its scene.
  grpc::Status ComputeUnguarded(grpc::CallbackServerContext* ctx,
                                const ::scenepose::v1::EstimateRequest& request,
                                ::scenepose::v1::EstimateResponse* response,
                                const Pipeline& pipeline,
                                WorkerPool::Clock::duration queued,
                                StreamState* stream) const;
  /// The errors of admission (not loaded, queue full), with their details.
  grpc::Status NotLoaded(const std::string& request_id) const;
  grpc::Status QueueFull(const std::string& request_id, const std::string& frame_id) const;

  /// Records one answer (summary and metrics). `response` is the OK answer, for its timings.
  void Record(const char* method,
              const grpc::Status& status,
              const ::scenepose::v1::EstimateResponse* response = nullptr) const;
  /// Records the answer, then finishes the call.
  void Finish(grpc::ServerUnaryReactor* reactor,
              const grpc::Status& status,
              const ::scenepose::v1::EstimateResponse* response = nullptr) const;

  ServiceOptions options_;
  mutable std::mutex stats_mu_;
  mutable std::map<int, int64_t> period_codes_;    // gRPC status code -> answers this period
  mutable std::vector<double> period_compute_ms_;  // OK answers this period
  mutable std::atomic<double> typical_compute_ms_{500.0};  // running mean, for RetryInfo
  mutable ServiceMetrics metrics_;
  mutable std::mutex mu_;
  std::shared_ptr<const Pipeline> pipeline_;
  int generation_ = 0;
  bool draining_ = false;
  mutable CoreShare cores_;
  WorkerPool pool_;
};

}  // namespace scenepose
