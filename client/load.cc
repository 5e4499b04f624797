#include "load.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <random>
#include <thread>

#include <nlohmann/json.hpp>

namespace scenepose {

namespace {
using Clock = std::chrono::steady_clock;

struct Sample {
  Clock::time_point sent;
  double latency_ms = 0, queue_ms = 0, compute_ms = 0;
  grpc::StatusCode code = grpc::StatusCode::OK;
  std::string bundle_id;
};

const char* CodeName(grpc::StatusCode c) {
  switch (c) {
    case grpc::StatusCode::OK: return "OK";
    case grpc::StatusCode::CANCELLED: return "CANCELLED";
    case grpc::StatusCode::UNKNOWN: return "UNKNOWN";
    case grpc::StatusCode::INVALID_ARGUMENT: return "INVALID_ARGUMENT";
    case grpc::StatusCode::DEADLINE_EXCEEDED: return "DEADLINE_EXCEEDED";
    case grpc::StatusCode::NOT_FOUND: return "NOT_FOUND";
    case grpc::StatusCode::ALREADY_EXISTS: return "ALREADY_EXISTS";
    case grpc::StatusCode::PERMISSION_DENIED: return "PERMISSION_DENIED";
    case grpc::StatusCode::RESOURCE_EXHAUSTED: return "RESOURCE_EXHAUSTED";
    case grpc::StatusCode::FAILED_PRECONDITION: return "FAILED_PRECONDITION";
    case grpc::StatusCode::ABORTED: return "ABORTED";
    case grpc::StatusCode::OUT_OF_RANGE: return "OUT_OF_RANGE";
    case grpc::StatusCode::UNIMPLEMENTED: return "UNIMPLEMENTED";
    case grpc::StatusCode::INTERNAL: return "INTERNAL";
    case grpc::StatusCode::UNAVAILABLE: return "UNAVAILABLE";
    case grpc::StatusCode::DATA_LOSS: return "DATA_LOSS";
    case grpc::StatusCode::UNAUTHENTICATED: return "UNAUTHENTICATED";
    default: return "UNKNOWN";
  }
}

Quantiles Summarise(const std::vector<double>& v) {
  Quantiles q;
  q.p50 = Quantile(v, 0.5);
  q.p90 = Quantile(v, 0.9);
  q.p95 = Quantile(v, 0.95);
  q.p99 = Quantile(v, 0.99);
  q.max = v.empty() ? 0.0 : *std::max_element(v.begin(), v.end());
  return q;
}

// One asynchronous call in flight (open loop).
struct Call {
  grpc::ClientContext ctx;
  v1::EstimateResponse response;
  grpc::Status status;
  std::unique_ptr<grpc::ClientAsyncResponseReader<v1::EstimateResponse>> reader;
  Clock::time_point sent;
};

}  // namespace

double Quantile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t rank = static_cast<size_t>(std::ceil(p * v.size()));
  return v[std::min(v.size() - 1, rank == 0 ? 0 : rank - 1)];
}

std::string LoadOptions::Validate() const {
  if (rate < 0 || !std::isfinite(rate)) return "--rate must be >= 0";
  if (rate == 0 && concurrency < 1) return "--concurrency must be >= 1";
  if (!(duration_s > 0) && requests <= 0) return "--duration must be > 0 (or give --requests)";
  if (requests < 0) return "--requests must be >= 0";
  if (!(warmup_s >= 0)) return "--warmup must be >= 0";
  if (deadline_ms <= 0) return "--deadline-ms must be > 0";
  if (poisson && rate == 0) return "--poisson needs --rate";
  return "";
}

LoadReport RunLoad(v1::Perception::Stub& stub, const std::vector<v1::EstimateRequest>& requests,
                   const LoadOptions& o) {
  LoadReport rep;
  rep.concurrency = o.rate > 0 ? 0 : o.concurrency;
  rep.rate = o.rate;
  if (requests.empty()) return rep;
  const Clock::time_point start = Clock::now();
  const Clock::time_point counted_from = start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.warmup_s));
  const double limit_s = o.duration_s > 0 ? o.duration_s : 1e9;
  const Clock::time_point stop_at = counted_from + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(limit_s));
  std::mutex mu;
  std::vector<Sample> samples;
  std::atomic<int64_t> counted{0}, next{0};
  auto deadline = [&] { return std::chrono::system_clock::now() + std::chrono::milliseconds(o.deadline_ms); };
  // A request may be sent while: before stop_at, and (with a request budget) the budget not
  // yet taken. Warm-up sends do not take budget.
  auto may_send = [&](Clock::time_point now) {
    if (now >= stop_at) return false;
    if (o.requests > 0 && now >= counted_from) return counted.fetch_add(1) < o.requests;
    return true;
  };
  auto record = [&](Clock::time_point sent, const grpc::Status& s, const v1::EstimateResponse& r) {
    Sample x;
    x.sent = sent;
    x.latency_ms = std::chrono::duration<double, std::milli>(Clock::now() - sent).count();
    x.code = s.error_code();
    x.queue_ms = r.queue_ms();
    x.compute_ms = r.compute_ms();
    x.bundle_id = r.bundle_id();
    std::lock_guard<std::mutex> lock(mu);
    samples.push_back(x);
  };
  if (o.rate <= 0) {
    // Closed loop: `concurrency` synchronous callers, each sending as soon as it has an answer.
    std::vector<std::thread> callers;
    for (int c = 0; c < o.concurrency; ++c) {
      callers.emplace_back([&] {
        for (;;) {
          const Clock::time_point now = Clock::now();
          if (!may_send(now)) return;
          const auto& req = requests[static_cast<size_t>(next.fetch_add(1)) % requests.size()];
          grpc::ClientContext ctx;
          ctx.set_deadline(deadline());
          v1::EstimateResponse resp;
          const grpc::Status s = stub.Estimate(&ctx, req, &resp);
          record(now, s, resp);
        }
      });
    }
    for (auto& t : callers) t.join();
  } else {
    // Open loop: a sender keeps to the arrival schedule, a receiver drains completions.
    grpc::CompletionQueue cq;
    std::atomic<int64_t> in_flight{0};
    std::thread receiver([&] {
      void* tag = nullptr;
      bool ok = false;
      while (cq.Next(&tag, &ok)) {
        std::unique_ptr<Call> call(static_cast<Call*>(tag));
        record(call->sent, call->status, call->response);
        in_flight.fetch_sub(1);
      }
    });
    std::mt19937_64 rng(o.seed);
    std::exponential_distribution<double> gap(o.rate);
    Clock::time_point due = start;
    for (;;) {
      std::this_thread::sleep_until(due);
      const Clock::time_point now = Clock::now();
      if (!may_send(now)) break;
      auto* call = new Call;
      call->sent = now;
      call->ctx.set_deadline(deadline());
      const auto& req = requests[static_cast<size_t>(next.fetch_add(1)) % requests.size()];
      in_flight.fetch_add(1);
      call->reader = stub.AsyncEstimate(&call->ctx, req, &cq);
      call->reader->Finish(&call->response, &call->status, call);
      const double dt = o.poisson ? gap(rng) : 1.0 / o.rate;
      due += std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(dt));
    }
    while (in_flight.load() > 0) std::this_thread::sleep_for(std::chrono::milliseconds(2));
    cq.Shutdown();
    receiver.join();
  }
  std::vector<double> lat, queue, compute;
  Clock::time_point last = counted_from;  // the last counted answer
  for (const Sample& s : samples) {
    if (s.sent < counted_from) continue;  // warm-up
    ++rep.requests;
    last = std::max(last, s.sent + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double, std::milli>(s.latency_ms)));
    if (s.code != grpc::StatusCode::OK) {
      ++rep.errors[CodeName(s.code)];
      continue;
    }
    ++rep.ok;
    ++rep.served_by[s.bundle_id];
    lat.push_back(s.latency_ms);
    queue.push_back(s.queue_ms);
    compute.push_back(s.compute_ms);
  }
  rep.duration_s = rep.requests > 0 ? std::chrono::duration<double>(last - counted_from).count() : 0.0;
  rep.throughput_rps = rep.duration_s > 0 ? rep.ok / rep.duration_s : 0.0;
  rep.latency_ms = Summarise(lat);
  rep.server_queue_ms = Summarise(queue);
  rep.server_compute_ms = Summarise(compute);
  return rep;
}

std::string LoadReport::ToJson() const {
  using nlohmann::json;
  auto q = [](const Quantiles& x) { return json{{"p50", x.p50}, {"p90", x.p90}, {"p95", x.p95}, {"p99", x.p99}, {"max", x.max}}; };
  auto q3 = [](const Quantiles& x) { return json{{"p50", x.p50}, {"p90", x.p90}, {"p99", x.p99}}; };
  json j = {{"requests", requests},
            {"ok", ok},
            {"errors", errors},
            {"duration_s", duration_s},
            {"throughput_rps", throughput_rps},
            {"latency_ms", q(latency_ms)},
            {"server_queue_ms", q3(server_queue_ms)},
            {"server_compute_ms", q3(server_compute_ms)},
            {"served_by", served_by}};
  if (concurrency > 0) j["concurrency"] = concurrency;
  if (rate > 0) j["rate"] = rate;
  return j.dump(2);
}

}  // namespace scenepose
