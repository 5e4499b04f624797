// scenepose-client load: a load generator for the Perception service in the manner of ghz /
// perf_analyzer. Requests are encoded once before the timed loop; closed loop (a fixed number
// of requests in flight) or open loop (a fixed or Poisson arrival rate, each request sent on
// schedule whatever the server does, so slow answers cannot hide queueing). Warm-up requests
// are sent but not counted.
#pragma once

#include <grpcpp/grpcpp.h>

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "scenepose_client.h"

namespace scenepose {

struct LoadOptions {
  int concurrency = 1;       ///< closed loop: requests in flight, >= 1 (unused with a rate)
  double rate = 0.0;         ///< open loop: requests per second, > 0; 0 = closed loop
  bool poisson = false;      ///< open loop: exponential inter-arrival times (else uniform)
  double duration_s = 10.0;  ///< timed phase, seconds; with `requests`, an upper bound when > 0
  int64_t requests = 0;      ///< stop after this many counted requests; 0 = by duration
  double warmup_s = 1.0;     ///< sent, not counted, seconds, >= 0
  int deadline_ms = 30000;   ///< per request, > 0
  uint64_t seed = 1;         ///< Poisson arrivals
  /// StreamEstimate instead of Estimate: closed loop, `concurrency` streams with one frame in
  /// flight each; open loop, one stream written on the arrival schedule (a camera).
  bool stream = false;
  bool newest_only = false;       ///< stream: mark frames newest_only (skipped ones count SKIPPED)
  bool track = false;             ///< stream: tracking streams (EstimateRequest.track)
  unsigned track_full_every = 0;  ///< with track: full detection every N frames, 0 = server default

  /// "" when valid, else what is wrong.
  std::string Validate() const;
};

struct Quantiles {
  double p50 = 0, p90 = 0, p95 = 0, p99 = 0, max = 0;
};

struct LoadReport {
  int concurrency = 0;  ///< closed loop; 0 in open loop
  double rate = 0.0;    ///< open loop; 0 in closed loop
  int64_t requests = 0, ok = 0;
  std::map<std::string, int64_t>
      errors;                   ///< counted requests by gRPC status name (SKIPPED: stream)
  double duration_s = 0.0;      ///< of the timed phase
  double throughput_rps = 0.0;  ///< OK answers per second of the timed phase
  Quantiles latency_ms;         ///< client-observed, OK answers
  Quantiles server_queue_ms, server_compute_ms;  ///< from the OK responses
  /// OK answers per bundle id (replicas behind a balancer or --server A,B serve their own).
  std::map<std::string, int64_t> served_by;

  std::string ToJson() const;  ///< keys as the README's "Load testing" lists
};

/// Runs one load phase over `requests` (sent round-robin) through `client` (its deadline is
/// replaced by options.deadline_ms; it must not retry).
LoadReport RunLoad(Client& client,
                   const std::vector<v1::EstimateRequest>& requests,
                   const LoadOptions& options);

/// p-quantile (0..1) of unsorted values, nearest rank; 0 for none.
double Quantile(std::vector<double> values, double p);

}  // namespace scenepose
