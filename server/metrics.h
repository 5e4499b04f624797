// The server's Prometheus metrics (prometheus-cpp from Debian). Always recorded; exposed over
// HTTP on /metrics only when Listen is called (scenepose-server --metrics-listen HOST:PORT).
//
//   scenepose_requests_total{method, code}      answers by RPC and gRPC status name (streams
//                                               count each frame, skipped ones as SKIPPED)
//   scenepose_queue_depth                       requests waiting for a worker
//   scenepose_in_flight                         requests being computed
//   scenepose_queue_seconds / _compute_seconds  histograms of the answered requests
//   scenepose_stage_seconds{stage}              the pipeline's stages (decode, preprocess, ...)
//   scenepose_frames_skipped_total              stream frames replaced by a newer one
//   scenepose_exceptions_total{where}           exceptions caught at a request boundary
//                                               (answered INTERNAL / RESOURCE_EXHAUSTED)
//   scenepose_stream_buffered_max               most answers one stream held unwritten
//   scenepose_bundle_info{bundle_id, version}   1 for the serving bundle
//   scenepose_bundle_generation                 loads since start
#pragma once

#include <memory>
#include <string>
#include <string_view>

#include "absl/status/status.h"

namespace scenepose {

class ServiceMetrics {
 public:
  ServiceMetrics();
  ~ServiceMetrics();
  ServiceMetrics(const ServiceMetrics&) = delete;
  ServiceMetrics& operator=(const ServiceMetrics&) = delete;

  /// Serves /metrics on HOST:PORT (port 0: any free one; see port()).
  absl::Status Listen(const std::string& host_port);
  int port() const;

  /// One answer; grpc_code -1 counts a skipped stream frame (code="SKIPPED").
  void Answered(std::string_view method, int grpc_code);
  void Skipped();
  /// An exception caught at a request boundary ("worker", "Estimate", "StreamEstimate",
  /// "ReloadBundle").
  void Exception(const std::string& where);
  /// A stream holds `n` answers not yet written (the gauge keeps the largest seen).
  void StreamBuffered(int n);
  /// One computed request: its queue and compute time and its stages, milliseconds.
  void Timed(double queue_ms, double compute_ms);
  void Stage(const std::string& stage, double ms);
  void SetQueueDepth(int n);
  void AddInFlight(int delta);
  void SetBundle(const std::string& id, const std::string& version, int generation);

  /// The text exposition format of everything above (what /metrics serves).
  std::string Text() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace scenepose
