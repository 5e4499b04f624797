#include "perception_service.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>

#include <spdlog/spdlog.h>

#include "absl/strings/str_cat.h"
#include "convert.h"
#include "core/timing.h"

namespace scenepose {

namespace v1 = ::scenepose::v1;

PerceptionService::PerceptionService(ServiceOptions options)
    : options_(std::move(options)), pool_(options_.workers, options_.queue_capacity) {}

PerceptionService::~PerceptionService() { Drain(); }

void PerceptionService::SetBundle(std::shared_ptr<const ModelBundle> bundle) {
  auto p = std::make_shared<const Pipeline>(std::move(bundle));
  std::lock_guard<std::mutex> lock(mu_);
  pipeline_ = std::move(p);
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

const char* StatusCodeName(int code) {
  static const char* const kNames[] = {"OK", "CANCELLED", "UNKNOWN", "INVALID_ARGUMENT", "DEADLINE_EXCEEDED",
                                       "NOT_FOUND", "ALREADY_EXISTS", "PERMISSION_DENIED", "RESOURCE_EXHAUSTED",
                                       "FAILED_PRECONDITION", "ABORTED", "OUT_OF_RANGE", "UNIMPLEMENTED",
                                       "INTERNAL", "UNAVAILABLE", "DATA_LOSS", "UNAUTHENTICATED"};
  return code >= 0 && code < 17 ? kNames[code] : "UNKNOWN";
}

// The caller's x-request-id when it is usable, else "sp-" and a process-unique number.
std::string RequestId(const grpc::CallbackServerContext* ctx) {
  const auto& md = ctx->client_metadata();
  const auto it = md.find("x-request-id");
  if (it != md.end() && !it->second.empty() && it->second.size() <= 128) {
    const std::string id(it->second.data(), it->second.size());
    if (std::all_of(id.begin(), id.end(), [](char c) { return c > 32 && c < 127; })) return id;
  }
  static std::atomic<uint64_t> next{1};
  static const uint64_t boot = static_cast<uint64_t>(std::chrono::system_clock::now().time_since_epoch().count());
  char buf[48];
  std::snprintf(buf, sizeof buf, "sp-%08llx-%llu", static_cast<unsigned long long>(boot & 0xffffffffull),
                static_cast<unsigned long long>(next.fetch_add(1)));
  return buf;
}

}  // namespace

void PerceptionService::Finish(grpc::ServerUnaryReactor* reactor, const grpc::Status& status, double compute_ms) const {
  {
    std::lock_guard<std::mutex> lock(stats_mu_);
    ++period_codes_[status.error_code()];
    if (status.ok() && compute_ms >= 0) period_compute_ms_.push_back(compute_ms);
  }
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
    absl::StrAppend(&by_code, by_code.empty() ? "" : ", ", StatusCodeName(code), " ", n);
  }
  std::sort(compute.begin(), compute.end());
  auto q = [&](double p) { return compute.empty() ? 0.0 : compute[std::min(compute.size() - 1, size_t(p * compute.size()))]; };
  return absl::StrCat(total, " Estimate calls", by_code.empty() ? "" : " (" + by_code + ")", "; compute p50 ",
                      absl::SixDigits(q(0.5)), " ms, p99 ", absl::SixDigits(q(0.99)), " ms; queue ", pool_.queued(),
                      " / ", options_.queue_capacity);
}

grpc::ServerUnaryReactor* PerceptionService::Estimate(grpc::CallbackServerContext* ctx,
                                                      const v1::EstimateRequest* request,
                                                      v1::EstimateResponse* response) {
  grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
  const std::string id = RequestId(ctx);
  ctx->AddTrailingMetadata("x-request-id", id);
  response->set_request_id(id);
  std::shared_ptr<const Pipeline> p = pipeline();
  if (p == nullptr) {
    Finish(reactor, grpc::Status(grpc::StatusCode::UNAVAILABLE,
                                 "the model bundle is not loaded yet, or the server is draining"));
    return reactor;
  }
  const bool admitted = pool_.TrySubmit([this, ctx, request, response, reactor, p](auto queued) {
    RunEstimate(ctx, request, response, reactor, p, queued);
  });
  if (!admitted) {
    spdlog::debug("Estimate {} [{}]: refused, queue full", request->frame().frame_id(), id);
    Finish(reactor, grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                                 absl::StrCat("request queue full (", options_.queue_capacity,
                                              " waiting for ", options_.workers, " workers); retry later")));
  }
  return reactor;
}

void PerceptionService::RunEstimate(grpc::CallbackServerContext* ctx, const v1::EstimateRequest* request,
                                    v1::EstimateResponse* response, grpc::ServerUnaryReactor* reactor,
                                    const std::shared_ptr<const Pipeline>& pipeline,
                                    WorkerPool::Clock::duration queued) const {
  const SteadyTime start = Now();
  const double queue_ms = std::chrono::duration<double, std::milli>(queued).count();
  if (ctx->IsCancelled()) {
    Finish(reactor, grpc::Status(grpc::StatusCode::CANCELLED, "cancelled while queued"));
    return;
  }
  if (ctx->deadline() < std::chrono::system_clock::now()) {
    Finish(reactor, grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                                 absl::StrCat("deadline passed after ", queue_ms, " ms in the queue; not run")));
    return;
  }
  auto frame = FrameFromProto(request->frame());
  if (!frame.ok()) {
    spdlog::debug("Estimate {} [{}]: {}", request->frame().frame_id(), response->request_id(), frame.status().ToString());
    Finish(reactor, ToGrpcStatus(frame.status()));
    return;
  }
  auto options = RequestFromProto(*request);
  if (!options.ok()) {
    spdlog::debug("Estimate {} [{}]: {}", request->frame().frame_id(), response->request_id(), options.status().ToString());
    Finish(reactor, ToGrpcStatus(options.status()));
    return;
  }
  options->threads = options_.threads_per_worker;
  // A cancelled or expired call stops at the next stage boundary and frees this worker.
  options->cancelled = [ctx] { return ctx->IsCancelled() || ctx->deadline() < std::chrono::system_clock::now(); };
  const double decode_ms = MsSince(start);
  auto result = pipeline->Run(*frame, *options);
  if (!result.ok() && result.status().code() == absl::StatusCode::kCancelled && !ctx->IsCancelled()) {
    spdlog::debug("Estimate {} [{}]: deadline passed, {}", request->frame().frame_id(), response->request_id(),
                  std::string(result.status().message()));
    Finish(reactor, grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                                 absl::StrCat("deadline passed; ", result.status().message(), " after ", MsSince(start), " ms")));
    return;
  }
  if (!result.ok()) {
    spdlog::debug("Estimate {} [{}]: {}", request->frame().frame_id(), response->request_id(), result.status().ToString());
    Finish(reactor, ToGrpcStatus(result.status()));
    return;
  }
  response->set_frame_id(request->frame().frame_id());
  *response->mutable_timestamp() = request->frame().timestamp();
  response->set_bundle_id(pipeline->bundle().id());
  auto* decode = response->add_timings();
  decode->set_stage("decode");
  decode->set_ms(decode_ms);
  ResultToProto(*result, options->want_labels, response);
  response->set_queue_ms(queue_ms);
  response->set_compute_ms(MsSince(start));
  spdlog::debug("Estimate {} [{}]: {} detections, queue {:.1f} ms, compute {:.1f} ms",
                request->frame().frame_id(), response->request_id(), response->detections_size(), queue_ms,
                response->compute_ms());
  Finish(reactor, grpc::Status::OK, response->compute_ms());
}

grpc::ServerUnaryReactor* PerceptionService::ListObjects(grpc::CallbackServerContext* ctx,
                                                         const v1::ListObjectsRequest*,
                                                         v1::ListObjectsResponse* response) {
  grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
  std::shared_ptr<const Pipeline> p = pipeline();
  if (p == nullptr) {
    reactor->Finish(grpc::Status(grpc::StatusCode::UNAVAILABLE, "the model bundle is not loaded yet"));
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
  reactor->Finish(grpc::Status::OK);
  return reactor;
}

grpc::ServerUnaryReactor* PerceptionService::GetServerInfo(grpc::CallbackServerContext* ctx,
                                                           const v1::GetServerInfoRequest*,
                                                           v1::ServerInfo* response) {
  grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
  response->set_workers(options_.workers);
  response->set_queue_capacity(options_.queue_capacity);
  response->set_threads_per_worker(options_.threads_per_worker);
  response->set_build_version(options_.build_version);
  response->set_max_message_bytes(options_.max_message_bytes);
  if (std::shared_ptr<const Pipeline> p = pipeline()) {
    const ModelBundle& b = p->bundle();
    response->set_bundle_id(b.id());
    response->set_bundle_version(b.version());
    for (const auto& name : b.pipelines()) response->add_pipelines(name);
    response->set_default_pipeline(b.default_pipeline());
    for (const auto& r : b.recognizers()) response->add_recognizers(r);
  }
  reactor->Finish(grpc::Status::OK);
  return reactor;
}

}  // namespace scenepose
