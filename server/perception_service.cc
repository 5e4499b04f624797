#include "perception_service.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>

#include "absl/strings/str_cat.h"
#include "core/guard.h"
#include "core/timing.h"
#include "wire/error_details.h"
#include "wire/pipeline_codec.h"

namespace scenepose {

PerceptionService::PerceptionService(ServiceOptions options)
    : options_(std::move(options)),
      cores_(options_.shared_cores),
      pool_(options_.workers, options_.queue_capacity) {}

PerceptionService::~PerceptionService() { Drain(); }

int PerceptionService::SetBundle(std::shared_ptr<const ModelBundle> bundle) {
  auto p = std::make_shared<const Pipeline>(std::move(bundle));
  const ModelBundle& b = p->bundle();
  int generation;
  {
    std::lock_guard<std::mutex> lock(mu_);
    pipeline_ = p;
    generation = ++generation_;
  }
  metrics_.SetBundle(b.id(), b.version(), generation);
  return generation;
}

int PerceptionService::bundle_generation() const {
  std::lock_guard<std::mutex> lock(mu_);
  return generation_;
}

void PerceptionService::Drain() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    draining_ = true;
  }
  pool_.Drain();
}

std::shared_ptr<const Pipeline> PerceptionService::pipeline() const {
  std::lock_guard<std::mutex> lock(mu_);
  return draining_ ? nullptr : pipeline_;
}

namespace {

// The caller's x-request-id when it is usable, else "sp-" and a process-unique number.
std::string RequestId(const grpc::CallbackServerContext* ctx) {
  const auto& md = ctx->client_metadata();
  const auto it = md.find("x-request-id");
  if (it != md.end() && !it->second.empty() && it->second.size() <= 128) {
    const std::string id(it->second.data(), it->second.size());
    if (std::all_of(id.begin(), id.end(), [](char c) { return c > 32 && c < 127; })) return id;
  }
  static std::atomic<uint64_t> next{1};
  static const uint64_t boot =
      static_cast<uint64_t>(std::chrono::system_clock::now().time_since_epoch().count());
  char buf[48];
  std::snprintf(buf, sizeof buf, "sp-%08llx-%llu",
                static_cast<unsigned long long>(boot & 0xffffffffull),
                static_cast<unsigned long long>(next.fetch_add(1)));
  return buf;
}

}  // namespace

grpc::Status PerceptionService::Authenticate(const grpc::CallbackServerContext* ctx,
                                             const std::string& token) const {
  if (options_.auth_token.empty()) return grpc::Status::OK;
  const auto& md = ctx->client_metadata();
  const auto it = md.find("authorization");
  if (it == md.end()) {
    return RichStatus(grpc::StatusCode::UNAUTHENTICATED,
                      "this server needs \"authorization: Bearer <token>\" metadata",
                      {"MISSING_TOKEN", {}, -1, ""});
  }
  // Constant time in the length of the expected value, so the comparison leaks nothing.
  const std::string expected = "Bearer " + token;
  const std::string_view got(it->second.data(), it->second.size());
  unsigned char diff = got.size() == expected.size() ? 0 : 1;
  for (size_t i = 0; i < expected.size(); ++i) diff |= expected[i] ^ (i < got.size() ? got[i] : 0);
  if (diff != 0)
    return RichStatus(grpc::StatusCode::UNAUTHENTICATED, "bearer token not accepted",
                      {"BAD_TOKEN", {}, -1, ""});
  return grpc::Status::OK;
}

void PerceptionService::Record(const char* method,
                               const grpc::Status& status,
                               const v1::EstimateResponse* response) const {
  metrics_.Answered(method, status.error_code());
  const bool computed = status.ok() && response != nullptr;
  {
    std::lock_guard<std::mutex> lock(stats_mu_);
    ++period_codes_[status.error_code()];
    if (computed) period_compute_ms_.push_back(response->compute_ms());
  }
  if (computed) {
    metrics_.Timed(response->queue_ms(), response->compute_ms());
    for (const auto& t : response->timings()) metrics_.Stage(t.stage(), t.ms());
    const double mean = typical_compute_ms_.load();
    typical_compute_ms_.store(0.9 * mean + 0.1 * response->compute_ms());
  }
  metrics_.SetQueueDepth(pool_.queued());
}

void PerceptionService::Finish(grpc::ServerUnaryReactor* reactor,
                               const grpc::Status& status,
                               const v1::EstimateResponse* response) const {
  Record("Estimate", status, response);
  reactor->Finish(status);
}

std::string PerceptionService::TakeSummary() {
  std::map<int, int64_t> codes;
  std::vector<double> compute;
  {
    std::lock_guard<std::mutex> lock(stats_mu_);
    codes.swap(period_codes_);
    compute.swap(period_compute_ms_);
  }
  int64_t total = 0;
  std::string by_code;
  for (const auto& [code, n] : codes) {
    total += n;
    absl::StrAppend(&by_code, by_code.empty() ? "" : ", ", CodeName(code), " ", n);
  }
  std::sort(compute.begin(), compute.end());
  auto q = [&](double p) {
    return compute.empty() ? 0.0
                           : compute[std::min(compute.size() - 1, size_t(p * compute.size()))];
  };
  return absl::StrCat(total, " Estimate calls / stream frames",
                      by_code.empty() ? "" : " (" + by_code + ")", "; compute p50 ",
                      absl::SixDigits(q(0.5)), " ms, p99 ", absl::SixDigits(q(0.99)), " ms; queue ",
                      pool_.queued(), " / ", options_.queue_capacity);
}

grpc::Status PerceptionService::NotLoaded(const std::string& request_id) const {
  return RichStatus(grpc::StatusCode::UNAVAILABLE,
                    "the model bundle is not loaded yet, or the server is draining",
                    {"BUNDLE_NOT_LOADED", {{"request_id", request_id}}, 1000.0, ""});
}

grpc::Status PerceptionService::QueueFull(const std::string& request_id,
                                          const std::string& frame_id) const {
  // A retry can succeed once a worker has finished one request: suggest a typical compute time.
  return RichStatus(grpc::StatusCode::RESOURCE_EXHAUSTED,
                    absl::StrCat("request queue full (", options_.queue_capacity, " waiting for ",
                                 options_.workers, " workers); retry later"),
                    {"QUEUE_FULL",
                     {{"request_id", request_id}, {"frame_id", frame_id}},
                     typical_compute_ms_.load(),
                     ""});
}

grpc::ServerUnaryReactor* PerceptionService::Estimate(grpc::CallbackServerContext* ctx,
                                                      const v1::EstimateRequest* request,
                                                      v1::EstimateResponse* response) {
  grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
  const std::string id = RequestId(ctx);
  ctx->AddTrailingMetadata("x-request-id", id);
  response->set_request_id(id);
  if (grpc::Status auth = Authenticate(ctx, options_.auth_token); !auth.ok()) {
    spdlog::debug("Estimate [{}]: {}", id, auth.error_message());
    Finish(reactor, auth);
    return reactor;
  }
  std::shared_ptr<const Pipeline> p = pipeline();
  if (p == nullptr) {
    Finish(reactor, NotLoaded(id));
    return reactor;
  }
  const bool admitted = pool_.TrySubmit([this, ctx, request, response, reactor, p](auto queued) {
    metrics_.AddInFlight(1);
    const grpc::Status status = Compute(ctx, *request, response, *p, queued, "Estimate");
    metrics_.AddInFlight(-1);
    Finish(reactor, status, response);
  });
  if (!admitted) {
    spdlog::debug("Estimate {} [{}]: refused, queue full", request->frame().frame_id(), id);
    Finish(reactor, QueueFull(id, request->frame().frame_id()));
  }
  metrics_.SetQueueDepth(pool_.queued());
  return reactor;
}

grpc::Status PerceptionService::Compute(grpc::CallbackServerContext* ctx,
                                        const v1::EstimateRequest& request,
                                        v1::EstimateResponse* response,
                                        const Pipeline& pipeline,
                                        WorkerPool::Clock::duration queued,
                                        const char* method,
                                        StreamState* stream) const {
  try {
    return ComputeUnguarded(ctx, request, response, pipeline, queued, stream);
  } catch (...) {
    const std::string id = response->request_id();
    const std::string& frame_id = request.frame().frame_id();
    const absl::Status s = StatusOfCurrentException(absl::StrCat(method, " ", frame_id));
    response->Clear();  // nothing half-computed goes out
    response->set_request_id(id);
    spdlog::error(
        "{} [{}]: {}; answered {}, still serving", method, id, std::string(s.message()),
        s.code() == absl::StatusCode::kResourceExhausted ? "RESOURCE_EXHAUSTED" : "INTERNAL");
    metrics_.Exception(method);
    return ToGrpcStatus(
        s, {s.code() == absl::StatusCode::kResourceExhausted ? "OUT_OF_MEMORY" : "EXCEPTION",
            {{"request_id", id}, {"frame_id", frame_id}},
            -1,
            ""});
  }
}

namespace {

// The details of one request's error: the reason, the request and frame ids, the field at fault.
ErrorDetails RequestDetails(const std::string& id,
                            const std::string& frame_id,
                            const char* reason,
                            std::string field = "") {
  return ErrorDetails{reason, {{"request_id", id}, {"frame_id", frame_id}}, -1, std::move(field)};
}

// Refuses a request that was cancelled or expired in the queue, or that asks for tracking or
// fusion outside a stream that does them; OK when it may be decoded and run.
grpc::Status CheckRunnable(grpc::CallbackServerContext* ctx,
                           const v1::EstimateRequest& request,
                           const Tracker* tracker,
                           const SceneFusion* fusion,
                           double queue_ms,
                           const std::string& id,
                           const std::string& frame_id) {
  if (ctx->IsCancelled())
    return RichStatus(grpc::StatusCode::CANCELLED, "cancelled while queued",
                      RequestDetails(id, frame_id, "CANCELLED"));
  if (ctx->deadline() < std::chrono::system_clock::now()) {
    return RichStatus(grpc::StatusCode::DEADLINE_EXCEEDED,
                      absl::StrCat("deadline passed after ", queue_ms, " ms in the queue; not run"),
                      RequestDetails(id, frame_id, "DEADLINE_IN_QUEUE"));
  }
  if (request.track() && tracker == nullptr) {
    return RichStatus(grpc::StatusCode::INVALID_ARGUMENT,
                      "track is a StreamEstimate option, set on the stream's first frame",
                      RequestDetails(id, frame_id, "TRACK_NEEDS_STREAM", "track"));
  }
  if ((request.fuse() || request.reset_scene()) && fusion == nullptr) {
    return RichStatus(
        grpc::StatusCode::INVALID_ARGUMENT,
        "fuse and reset_scene are StreamEstimate options; fuse is set on the stream's first frame",
        RequestDetails(id, frame_id, "FUSE_NEEDS_STREAM", request.fuse() ? "fuse" : "reset_scene"));
  }
  return grpc::Status::OK;
}

// Runs the pipeline on one frame (through the stream's tracker when there is one) on the
// threads the service gives a request, set in `options`; `tracked` says a tracker skipped the
// full detection.
absl::StatusOr<PipelineResult> RunFrame(const Pipeline& pipeline,
                                        const Frame& frame,
                                        PipelineRequest& options,
                                        Tracker* tracker,
                                        CoreShare& cores,
                                        const ServiceOptions& so,
                                        bool* tracked) {
  std::optional<CoreShare::Lease> lease;
  if (so.shared_cores > 0) lease.emplace(cores.Acquire());
  options.threads = lease ? lease->threads() : so.threads_per_worker;
  absl::StatusOr<PipelineResult> result;
  if (tracker != nullptr) {
    auto step = tracker->Step(pipeline, frame, options);
    if (step.ok()) {
      *tracked = !step->full_detection;
      result = std::move(step->result);
    } else {
      result = step.status();
    }
  } else {
    result = pipeline.Run(frame, options);
  }
  lease.reset();
  return result;
}

// The answer to a pipeline run that failed: cancelled or past its deadline (with the stage
// it stopped at), else the pipeline's own error.
grpc::Status PipelineFailure(grpc::CallbackServerContext* ctx,
                             const absl::Status& status,
                             SteadyTime start,
                             const std::string& id,
                             const std::string& frame_id) {
  if (status.code() == absl::StatusCode::kCancelled) {
    const bool expired = !ctx->IsCancelled();
    spdlog::debug("Estimate {} [{}]: {}, {}", frame_id, id,
                  expired ? "deadline passed" : "cancelled", std::string(status.message()));
    auto d = RequestDetails(id, frame_id, expired ? "DEADLINE_IN_PIPELINE" : "CANCELLED");
    d.metadata["stage"] = std::string(status.message());
    return RichStatus(expired ? grpc::StatusCode::DEADLINE_EXCEEDED : grpc::StatusCode::CANCELLED,
                      absl::StrCat(expired ? "deadline passed; " : "cancelled; ", status.message(),
                                   " after ", MsSince(start), " ms"),
                      d);
  }
  spdlog::debug("Estimate {} [{}]: {}", frame_id, id, status.ToString());
  const grpc::StatusCode code = ToGrpcCode(status.code());
  const bool bad_request = code == grpc::StatusCode::INVALID_ARGUMENT;
  return ToGrpcStatus(
      status, RequestDetails(id, frame_id,
                             bad_request                                    ? "INVALID_REQUEST"
                             : code == grpc::StatusCode::RESOURCE_EXHAUSTED ? "REQUEST_MEMORY"
                                                                            : CodeName(code),
                             bad_request ? "request" : ""));
}

// Fills an OK answer: frame id, timestamp, bundle, the decode timing, the result, the fuse
// timing and the fused scene, queue and compute times, threads and whether it was tracked.
void FillResponse(const v1::EstimateRequest& request,
                  const Pipeline& pipeline,
                  const PipelineResult& result,
                  const PipelineRequest& options,
                  const SceneFusion* fusion,
                  const std::optional<FusionStats>& fused,
                  double decode_ms,
                  double queue_ms,
                  SteadyTime start,
                  bool tracked,
                  v1::EstimateResponse* response) {
  response->set_frame_id(request.frame().frame_id());
  *response->mutable_timestamp() = request.frame().timestamp();
  response->set_bundle_id(pipeline.bundle().id());
  auto* decode = response->add_timings();
  decode->set_stage("decode");
  decode->set_ms(decode_ms);
  ResultToProto(result, options.want_labels, response);
  if (fused.has_value()) {
    auto* t = response->add_timings();
    t->set_stage("fuse");
    t->set_ms(fused->ms);
    SceneToProto(*fusion, response);
  }
  response->set_queue_ms(queue_ms);
  response->set_compute_ms(MsSince(start));
  response->set_threads(static_cast<uint32_t>(options.threads));
  response->set_tracked(tracked);
}

}  // namespace

grpc::Status PerceptionService::ComputeUnguarded(grpc::CallbackServerContext* ctx,
                                                 const v1::EstimateRequest& request,
                                                 v1::EstimateResponse* response,
                                                 const Pipeline& pipeline,
                                                 WorkerPool::Clock::duration queued,
                                                 StreamState* stream) const {
  Tracker* tracker = stream != nullptr ? stream->tracker.get() : nullptr;
  SceneFusion* fusion = stream != nullptr ? stream->fusion.get() : nullptr;
  const SteadyTime start = Now();
  const double queue_ms = std::chrono::duration<double, std::milli>(queued).count();
  const std::string& frame_id = request.frame().frame_id();
  const std::string& id = response->request_id();
  auto details = [&](const char* reason, std::string field = "") {
    return RequestDetails(id, frame_id, reason, std::move(field));
  };
  if (grpc::Status s = CheckRunnable(ctx, request, tracker, fusion, queue_ms, id, frame_id);
      !s.ok())
    return s;
  auto frame = FrameFromProto(request.frame(), options_.max_pixels);
  if (!frame.ok()) {
    spdlog::debug("Estimate {} [{}]: {}", frame_id, id, frame.status().ToString());
    return RichStatus(grpc::StatusCode::INVALID_ARGUMENT, std::string(frame.status().message()),
                      details("INVALID_FRAME", "frame"));
  }
  auto options = RequestFromProto(request);
  if (!options.ok()) {
    spdlog::debug("Estimate {} [{}]: {}", frame_id, id, options.status().ToString());
    return RichStatus(grpc::StatusCode::INVALID_ARGUMENT, std::string(options.status().message()),
                      details("INVALID_OPTIONS", "options"));
  }
  if (fusion != nullptr && !frame->camera_to_world.has_value()) {
    return RichStatus(
        grpc::StatusCode::INVALID_ARGUMENT,
        "a fusing stream's frames need frame.camera_to_world (the camera's pose in the world)",
        details("FUSE_NEEDS_CAMERA_POSE", "frame.camera_to_world"));
  }
  options->keep_candidates = options->keep_candidates || fusion != nullptr;
  options->scratch_budget_bytes = options_.request_memory_bytes;
  if (!options->support_workspace) options->support_workspace = options_.support_workspace;
  if (!options->verification) options->verification = options_.verification;
  // A cancelled or expired call stops at the next stage boundary and frees this worker.
  options->cancelled = [ctx, hook = options_.test_stage_hook, frame_id] {
    if (hook) hook(frame_id);
    return ctx->IsCancelled() || ctx->deadline() < std::chrono::system_clock::now();
  };
  const double decode_ms = MsSince(start);
  bool tracked = false;
  absl::StatusOr<PipelineResult> result =
      RunFrame(pipeline, *frame, *options, tracker, cores_, options_, &tracked);
  if (!result.ok()) return PipelineFailure(ctx, result.status(), start, id, frame_id);
  std::optional<FusionStats> fused;
  if (fusion != nullptr) {
    if (request.reset_scene()) fusion->Reset();
    auto st = fusion->Step(pipeline.bundle(), *frame, *result);
    if (!st.ok()) {
      spdlog::debug("Estimate {} [{}]: {}", frame_id, id, st.status().ToString());
      return ToGrpcStatus(
          st.status(),
          details(st.status().code() == absl::StatusCode::kResourceExhausted ? "FUSION_LIMIT"
                                                                             : "INVALID_REQUEST"));
    }
    fused = *st;
  }
  FillResponse(request, pipeline, *result, *options, fusion, fused, decode_ms, queue_ms, start,
               tracked, response);
  spdlog::debug("Estimate {} [{}]: {} detections, queue {:.1f} ms, compute {:.1f} ms", frame_id, id,
                response->detections_size(), queue_ms, response->compute_ms());
  return grpc::Status::OK;
}

// One StreamEstimate call. Frames are numbered as they arrive; at most `limit` of them are on
// the worker pool at once. A frame that arrives while the stream is at its limit waits in
// `pending_`: reading stops until it is submitted (gRPC's flow control then holds the sender
// back), unless it asked for newest_only, in which case reading goes on and a newer frame
// replaces it (the older one is answered SKIPPED). Answers are kept by number and written one
// at a time in arrival order; once `stream_max_buffered` of them wait for the client to take
// them, reading stops too (so a client that sends and never reads holds a bounded stream:
// at most stream_max_buffered + limit + 1 answers and one pending frame). The call finishes once
// the client has closed its side (or gone) and every frame is answered and written; finishing waits
// for the frames on the pool, so no worker ever touches a reactor that gRPC has released.
class EstimateStream final
    : public grpc::ServerBidiReactor<v1::EstimateRequest, v1::EstimateResponse> {
 public:
  EstimateStream(PerceptionService* service, grpc::CallbackServerContext* ctx)
      : service_(service),
        ctx_(ctx),
        id_(RequestId(ctx)),
        limit_(std::max(1, service->options_.workers)) {
    ctx->AddTrailingMetadata("x-request-id", id_);
    if (grpc::Status auth = service_->Authenticate(ctx, service_->options_.auth_token);
        !auth.ok()) {
      service_->Record("StreamEstimate", auth);
      Finish(auth);
      return;
    }
    if (service_->pipeline() == nullptr) {
      const grpc::Status s = service_->NotLoaded(id_);
      service_->Record("StreamEstimate", s);
      Finish(s);
      return;
    }
    spdlog::debug("StreamEstimate [{}]: opened", id_);
    reading_ = true;
    StartRead(&incoming_);
  }

  void OnReadDone(bool ok) override {
    Actions act;
    {
      std::lock_guard<std::mutex> lock(mu_);
      reading_ = false;
      if (!ok) {
        reads_done_ = true;
      } else {
        auto frame = std::make_unique<Item>();
        frame->seq = next_seq_++;
        frame->request.Swap(&incoming_);
        frame->request_id = absl::StrCat(id_, "/", frame->seq);
        if (frame->seq == 0 && frame->request.track()) {
          // A tracking stream: each frame starts from the previous one's tracks, so they run
          // one at a time, in order.
          TrackingOptions to;
          if (frame->request.track_full_every() > 0) {
            to.full_every =
                static_cast<int>(std::min<uint32_t>(frame->request.track_full_every(), 1u << 20));
          }
          state_.tracker = std::make_unique<Tracker>(to);
          limit_ = 1;
        }
        if (frame->seq == 0 && frame->request.fuse()) {
          // A fusing stream: each frame is fused into the scene of the ones before it.
          FusionOptions fo = service_->options_.fusion;
          if (frame->request.fusion_max_views() > 0)
            fo.max_views =
                static_cast<int>(std::min<uint32_t>(frame->request.fusion_max_views(), 1024));
          if (frame->request.fusion_max_instances() > 0)
            fo.max_instances =
                static_cast<int>(std::min<uint32_t>(frame->request.fusion_max_instances(), 4096));
          state_.fusion = std::make_unique<SceneFusion>(fo);
          limit_ = 1;
        }
        if (pending_ != nullptr) {  // only a newest_only frame can be pending while we read
          Skip(*pending_);
          pending_.reset();
        }
        if (in_flight_ < limit_) {
          SubmitLocked(std::move(frame));
        } else {
          pending_ = std::move(frame);
        }
      }
      act = NextLocked();
    }
    Run(act);
  }

  void OnWriteDone(bool ok) override {
    Actions act;
    {
      std::lock_guard<std::mutex> lock(mu_);
      writing_ = false;
      if (!ok) broken_ = true;  // the client is gone: drop the answers, finish when idle
      act = NextLocked();
    }
    Run(act);
  }

  void OnDone() override {
    spdlog::debug("StreamEstimate [{}]: closed after {} frames", id_, next_seq_);
    delete this;
  }

 private:
  struct Item {
    uint64_t seq = 0;
    v1::EstimateRequest request;
    std::string request_id;
  };
  // What to do with gRPC once the lock is released (its calls may run reactions inline).
  struct Actions {
    bool read = false;
    const v1::EstimateResponse* write = nullptr;
    bool finish = false;
  };

  v1::EstimateResponse& Answer(const Item& item) {
    v1::EstimateResponse& r = ready_[item.seq];
    service_->metrics_.StreamBuffered(static_cast<int>(ready_.size()));
    r.set_frame_id(item.request.frame().frame_id());
    *r.mutable_timestamp() = item.request.frame().timestamp();
    r.set_request_id(item.request_id);
    return r;
  }

  void Skip(const Item& item) {
    Answer(item).set_frame_status(v1::EstimateResponse::FRAME_STATUS_SKIPPED);
    service_->metrics_.Skipped();
    service_->metrics_.Answered("StreamEstimate", -1);
    spdlog::debug("StreamEstimate {} [{}]: skipped for a newer frame",
                  item.request.frame().frame_id(), item.request_id);
  }

  void Fail(const Item& item, const grpc::Status& status) {
    v1::EstimateResponse& r = Answer(item);
    r.set_frame_status(v1::EstimateResponse::FRAME_STATUS_ERROR);
    r.set_error_code(status.error_code());
    r.set_error_message(status.error_message());
    service_->Record("StreamEstimate", status);
  }

  void SubmitLocked(std::unique_ptr<Item> frame) {
    std::shared_ptr<const Pipeline> p = service_->pipeline();
    if (p == nullptr) {
      Fail(*frame, service_->NotLoaded(frame->request_id));
      return;
    }
    Item* raw = frame.release();
    ++in_flight_;
    const bool admitted = service_->pool_.TrySubmit([this, raw, p](auto queued) {
      std::unique_ptr<Item> item(raw);
      v1::EstimateResponse response;
      response.set_request_id(item->request_id);
      service_->metrics_.AddInFlight(1);
      const grpc::Status status =
          service_->Compute(ctx_, item->request, &response, *p, queued, "StreamEstimate",
                            state_.tracker || state_.fusion ? &state_ : nullptr);
      service_->metrics_.AddInFlight(-1);
      Actions act;
      {
        std::lock_guard<std::mutex> lock(mu_);
        --in_flight_;
        if (status.ok()) {
          service_->Record("StreamEstimate", status, &response);
          ready_[item->seq] = std::move(response);
          service_->metrics_.StreamBuffered(static_cast<int>(ready_.size()));
        } else {
          Fail(*item, status);
        }
        if (pending_ != nullptr && in_flight_ < limit_) SubmitLocked(std::move(pending_));
        act = NextLocked();
      }
      Run(act);
    });
    if (!admitted) {
      --in_flight_;
      std::unique_ptr<Item> item(raw);
      Fail(*item, service_->QueueFull(item->request_id, item->request.frame().frame_id()));
    }
    service_->metrics_.SetQueueDepth(service_->pool_.queued());
  }

  Actions NextLocked() {
    Actions act;
    if (broken_) ready_.clear();
    // Keep reading unless the client is done, a frame that must not be skipped waits, or the
    // answers the client has not taken yet fill the stream's buffer (a sender that never
    // reads is then held back by flow control instead of growing ready_).
    const bool blocked = (pending_ != nullptr && !pending_->request.newest_only()) ||
                         static_cast<int>(ready_.size()) >= service_->options_.stream_max_buffered;
    if (!reading_ && !reads_done_ && !blocked && !finished_) {
      reading_ = act.read = true;
    }
    if (!writing_ && !broken_) {
      auto it = ready_.find(next_write_);
      if (it != ready_.end()) {
        outgoing_ = std::move(it->second);
        ready_.erase(it);
        ++next_write_;
        writing_ = true;
        act.write = &outgoing_;
      }
    }
    // A stream with no pending read, nothing on the pool and nothing left to write is done.
    if (reads_done_ && in_flight_ == 0 && pending_ == nullptr && !writing_ &&
        (ready_.empty() || broken_) && !finished_ && !act.write) {
      finished_ = act.finish = true;
    }
    return act;
  }

  void Run(const Actions& act) {
    if (act.read) StartRead(&incoming_);
    if (act.write) StartWrite(act.write);
    if (act.finish) {
      const grpc::Status s = ctx_->IsCancelled()
                                 ? grpc::Status(grpc::StatusCode::CANCELLED, "stream cancelled")
                                 : grpc::Status::OK;
      Finish(s);
    }
  }

  PerceptionService* service_;
  grpc::CallbackServerContext* ctx_;
  const std::string id_;
  int limit_;          // frames on the pool at once; 1 on a tracking or fusing stream
  StreamState state_;  // set by the first frame of a tracking or fusing stream
  std::mutex mu_;
  v1::EstimateRequest incoming_;   // the read buffer
  v1::EstimateResponse outgoing_;  // the write buffer
  std::map<uint64_t, v1::EstimateResponse> ready_;
  std::unique_ptr<Item> pending_;
  uint64_t next_seq_ = 0, next_write_ = 0;
  int in_flight_ = 0;
  bool reading_ = false, reads_done_ = false, writing_ = false, broken_ = false, finished_ = false;
};

grpc::ServerBidiReactor<v1::EstimateRequest, v1::EstimateResponse>*
PerceptionService::StreamEstimate(grpc::CallbackServerContext* ctx) {
  return new EstimateStream(this, ctx);
}

grpc::ServerUnaryReactor* PerceptionService::ListObjects(grpc::CallbackServerContext* ctx,
                                                         const v1::ListObjectsRequest*,
                                                         v1::ListObjectsResponse* response) {
  grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
  const std::string id = RequestId(ctx);
  ctx->AddTrailingMetadata("x-request-id", id);
  if (grpc::Status auth = Authenticate(ctx, options_.auth_token); !auth.ok()) {
    metrics_.Answered("ListObjects", auth.error_code());
    reactor->Finish(auth);
    return reactor;
  }
  std::shared_ptr<const Pipeline> p = pipeline();
  if (p == nullptr) {
    metrics_.Answered("ListObjects", grpc::StatusCode::UNAVAILABLE);
    reactor->Finish(NotLoaded(id));
    return reactor;
  }
  response->set_bundle_id(p->bundle().id());
  for (const auto& o : p->bundle().objects()) {
    v1::ObjectInfo* info = response->add_objects();
    info->set_id(o.id);
    info->set_name(o.name);
    info->set_diameter_m(o.diameter_m);
    const Eigen::Vector3f e = o.extent.Extent();
    info->mutable_extent_m()->set_x(e.x());
    info->mutable_extent_m()->set_y(e.y());
    info->mutable_extent_m()->set_z(e.z());
    info->set_model_points(static_cast<uint32_t>(o.surface.size()));
  }
  metrics_.Answered("ListObjects", grpc::StatusCode::OK);
  reactor->Finish(grpc::Status::OK);
  return reactor;
}

grpc::ServerUnaryReactor* PerceptionService::GetServerInfo(grpc::CallbackServerContext* ctx,
                                                           const v1::GetServerInfoRequest*,
                                                           v1::ServerInfo* response) {
  grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
  if (grpc::Status auth = Authenticate(ctx, options_.auth_token); !auth.ok()) {
    metrics_.Answered("GetServerInfo", auth.error_code());
    reactor->Finish(auth);
    return reactor;
  }
  response->set_workers(options_.workers);
  response->set_queue_capacity(options_.queue_capacity);
  response->set_threads_per_worker(options_.shared_cores > 0 ? 0 : options_.threads_per_worker);
  response->set_shared_cores(options_.shared_cores);
  response->set_build_version(options_.build_version);
  response->set_max_message_bytes(options_.max_message_bytes);
  if (std::shared_ptr<const Pipeline> p = pipeline()) {
    const ModelBundle& b = p->bundle();
    response->set_bundle_id(b.id());
    response->set_bundle_version(b.version());
    for (const auto& name : b.pipelines()) response->add_pipelines(name);
    response->set_default_pipeline(b.default_pipeline());
    for (const auto& r : p->RecognizerNames("")) response->add_recognizers(r);
    VocabularyToProto(*p, response);
  }
  response->set_bundle_generation(bundle_generation());
  metrics_.Answered("GetServerInfo", grpc::StatusCode::OK);
  reactor->Finish(grpc::Status::OK);
  return reactor;
}

}  // namespace scenepose
