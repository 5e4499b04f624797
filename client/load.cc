#include "load.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <deque>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <thread>

#include "wire/error_details.h"

namespace scenepose {

namespace {
using Clock = std::chrono::steady_clock;

struct Sample {
  Clock::time_point sent;
  double latency_ms = 0, queue_ms = 0, compute_ms = 0;
  int code = 0;  // gRPC status code; -1 a skipped stream frame
  std::string bundle_id;
};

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
  if (newest_only && !stream) return "--newest-only needs --stream";
  if (track && !stream) return "--track needs --stream";
  return "";
}

namespace {

// What the callers of one load phase share: its client and options, the schedule's bounds, the
// counters and the samples recorded so far.
struct LoadPhase {
  LoadPhase(Client& c, const LoadOptions& options) : client(c), o(options) {}

  // A request may be sent while: before stop_at, and (with a request budget) the budget not
  // yet taken. Warm-up sends do not take budget.
  bool MaySend(Clock::time_point now) {
    if (now >= stop_at) return false;
    if (o.requests > 0 && now >= counted_from) return counted.fetch_add(1) < o.requests;
    return true;
  }

  // Records the answer to a request sent at `sent`.
  void Record(Clock::time_point sent, const grpc::Status& s, const v1::EstimateResponse& r) {
    Sample x;
    x.sent = sent;
    x.latency_ms = std::chrono::duration<double, std::milli>(Clock::now() - sent).count();
    x.code = s.error_code();
    // A stream answers each frame inside an OK call: its own status is in the response.
    if (s.ok() && r.frame_status() == v1::EstimateResponse::FRAME_STATUS_SKIPPED) x.code = -1;
    if (s.ok() && r.frame_status() == v1::EstimateResponse::FRAME_STATUS_ERROR)
      x.code = r.error_code();
    x.queue_ms = r.queue_ms();
    x.compute_ms = r.compute_ms();
    x.bundle_id = r.bundle_id();
    std::lock_guard<std::mutex> lock(mu);
    samples.push_back(x);
  }

  // Records the frame sent at `sent` on a stream that broke, with the stream's status.
  void StreamFailed(Client::Stream& st, Clock::time_point sent) {
    const grpc::Status s = st.Finish();
    Record(sent, s.ok() ? grpc::Status(grpc::StatusCode::UNKNOWN, "stream ended early") : s,
           v1::EstimateResponse());
  }

  // The next frame of the round-robin over `frames`.
  const v1::EstimateRequest& Next(const std::vector<v1::EstimateRequest>& frames) {
    return frames[static_cast<size_t>(next.fetch_add(1)) % frames.size()];
  }

  Client& client;
  const LoadOptions& o;
  Clock::time_point start, counted_from, stop_at;
  std::mutex mu;
  std::vector<Sample> samples;
  std::atomic<int64_t> counted{0}, next{0};
};

// Closed loop on streams: each caller keeps one frame in flight on its own stream.
void RunStreamClosedLoop(LoadPhase& phase, const std::vector<v1::EstimateRequest>& frames) {
  std::vector<std::thread> callers;
  for (int c = 0; c < phase.o.concurrency; ++c) {
    callers.emplace_back([&] {
      auto st = phase.client.OpenStream(0);
      for (;;) {
        const Clock::time_point now = Clock::now();
        if (!phase.MaySend(now)) break;
        v1::EstimateResponse resp;
        if (!st->Write(phase.Next(frames)) || !st->Read(&resp)) {
          phase.StreamFailed(*st, now);
          return;
        }
        phase.Record(now, grpc::Status::OK, resp);
      }
      st->WritesDone();
      if (const grpc::Status s = st->Finish(); !s.ok())
        phase.Record(Clock::now(), s, v1::EstimateResponse());
    });
  }
  for (auto& t : callers) t.join();
}

// Open loop on one stream, like a camera: frames go out on the schedule whatever the answers
// do, and latency counts from the scheduled time (flow control stalling a write shows up as
// latency, not as a quieter schedule).
void RunStreamOpenLoop(LoadPhase& phase, const std::vector<v1::EstimateRequest>& frames) {
  const LoadOptions& o = phase.o;
  auto st = phase.client.OpenStream(0);
  std::mutex sent_mu;
  std::deque<Clock::time_point> sent_at;
  std::atomic<bool> broken{false};
  std::thread reader([&] {
    v1::EstimateResponse resp;
    while (st->Read(&resp)) {
      Clock::time_point sent;
      {
        std::lock_guard<std::mutex> lock(sent_mu);
        if (sent_at.empty()) break;  // more answers than frames: not this server's contract
        sent = sent_at.front();
        sent_at.pop_front();
      }
      phase.Record(sent, grpc::Status::OK, resp);
    }
    broken = true;
  });
  std::mt19937_64 rng(o.seed);
  std::exponential_distribution<double> gap(o.rate);
  Clock::time_point due = phase.start;
  for (;;) {
    std::this_thread::sleep_until(due);
    if (broken || !phase.MaySend(Clock::now())) break;
    {
      std::lock_guard<std::mutex> lock(sent_mu);
      sent_at.push_back(due);
    }
    if (!st->Write(phase.Next(frames))) break;
    const double dt = o.poisson ? gap(rng) : 1.0 / o.rate;
    due += std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(dt));
  }
  st->WritesDone();
  reader.join();
  const grpc::Status s = st->Finish();
  std::lock_guard<std::mutex> lock(sent_mu);
  for (const auto& t : sent_at) {  // frames never answered
    phase.Record(t, s.ok() ? grpc::Status(grpc::StatusCode::UNKNOWN, "stream ended early") : s,
                 v1::EstimateResponse());
  }
}

// Closed loop: `concurrency` synchronous callers, each sending as soon as it has an answer.
void RunClosedLoop(LoadPhase& phase, const std::vector<v1::EstimateRequest>& requests) {
  v1::Perception::Stub& stub = phase.client.stub();
  std::vector<std::thread> callers;
  for (int c = 0; c < phase.o.concurrency; ++c) {
    callers.emplace_back([&] {
      for (;;) {
        const Clock::time_point now = Clock::now();
        if (!phase.MaySend(now)) return;
        const auto& req = phase.Next(requests);
        grpc::ClientContext ctx;
        phase.client.Prepare(&ctx, phase.o.deadline_ms);
        v1::EstimateResponse resp;
        const grpc::Status s = stub.Estimate(&ctx, req, &resp);
        phase.Record(now, s, resp);
      }
    });
  }
  for (auto& t : callers) t.join();
}

// Open loop: a sender keeps to the arrival schedule, a receiver drains completions.
void RunOpenLoop(LoadPhase& phase, const std::vector<v1::EstimateRequest>& requests) {
  const LoadOptions& o = phase.o;
  v1::Perception::Stub& stub = phase.client.stub();
  grpc::CompletionQueue cq;
  std::atomic<int64_t> in_flight{0};
  std::thread receiver([&] {
    void* tag = nullptr;
    bool ok = false;
    while (cq.Next(&tag, &ok)) {
      std::unique_ptr<Call> call(static_cast<Call*>(tag));
      phase.Record(call->sent, call->status, call->response);
      in_flight.fetch_sub(1);
    }
  });
  std::mt19937_64 rng(o.seed);
  std::exponential_distribution<double> gap(o.rate);
  Clock::time_point due = phase.start;
  for (;;) {
    std::this_thread::sleep_until(due);
    const Clock::time_point now = Clock::now();
    if (!phase.MaySend(now)) break;
    auto* call = new Call;
    call->sent = now;
    phase.client.Prepare(&call->ctx, o.deadline_ms);
    const auto& req = phase.Next(requests);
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

// Counts the samples sent from `counted_from` on into the report: requests, errors by status,
// OK answers by bundle, the timed phase's length and throughput, and the quantiles.
void SummariseSamples(const std::vector<Sample>& samples,
                      Clock::time_point counted_from,
                      LoadReport* rep) {
  std::vector<double> lat, queue, compute;
  Clock::time_point last = counted_from;  // the last counted answer
  for (const Sample& s : samples) {
    if (s.sent < counted_from) continue;  // warm-up
    ++rep->requests;
    last = std::max(last, s.sent + std::chrono::duration_cast<Clock::duration>(
                                       std::chrono::duration<double, std::milli>(s.latency_ms)));
    if (s.code != 0) {
      ++rep->errors[CodeName(s.code)];
      continue;
    }
    ++rep->ok;
    ++rep->served_by[s.bundle_id];
    lat.push_back(s.latency_ms);
    queue.push_back(s.queue_ms);
    compute.push_back(s.compute_ms);
  }
  rep->duration_s =
      rep->requests > 0 ? std::chrono::duration<double>(last - counted_from).count() : 0.0;
  rep->throughput_rps = rep->duration_s > 0 ? rep->ok / rep->duration_s : 0.0;
  rep->latency_ms = Summarise(lat);
  rep->server_queue_ms = Summarise(queue);
  rep->server_compute_ms = Summarise(compute);
}

}  // namespace

LoadReport RunLoad(Client& client,
                   const std::vector<v1::EstimateRequest>& requests,
                   const LoadOptions& o) {
  LoadReport rep;
  rep.concurrency = o.rate > 0 ? 0 : o.concurrency;
  rep.rate = o.rate;
  if (requests.empty()) return rep;
  LoadPhase phase(client, o);
  phase.start = Clock::now();
  phase.counted_from = phase.start + std::chrono::duration_cast<Clock::duration>(
                                         std::chrono::duration<double>(o.warmup_s));
  const double limit_s = o.duration_s > 0 ? o.duration_s : 1e9;
  phase.stop_at = phase.counted_from + std::chrono::duration_cast<Clock::duration>(
                                           std::chrono::duration<double>(limit_s));
  // Frame i of the schedule, newest_only set as asked.
  std::vector<v1::EstimateRequest> marked;
  if (o.stream && (o.newest_only || o.track)) {
    marked = requests;
    for (auto& r : marked) {
      r.set_newest_only(o.newest_only);
      r.set_track(o.track);
      r.set_track_full_every(o.track_full_every);
    }
  }
  const std::vector<v1::EstimateRequest>& frames = marked.empty() ? requests : marked;
  if (o.stream && o.rate <= 0) {
    RunStreamClosedLoop(phase, frames);
  } else if (o.stream) {
    RunStreamOpenLoop(phase, frames);
  } else if (o.rate <= 0) {
    RunClosedLoop(phase, requests);
  } else {
    RunOpenLoop(phase, requests);
  }
  SummariseSamples(phase.samples, phase.counted_from, &rep);
  return rep;
}

std::string LoadReport::ToJson() const {
  using nlohmann::json;
  auto q = [](const Quantiles& x) {
    return json{{"p50", x.p50}, {"p90", x.p90}, {"p95", x.p95}, {"p99", x.p99}, {"max", x.max}};
  };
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
