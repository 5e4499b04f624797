#include "metrics.h"

#include <prometheus/counter.h>
#include <prometheus/exposer.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>
#include <prometheus/text_serializer.h>

#include <map>
#include <mutex>

#include "wire/error_details.h"

namespace scenepose {

namespace {

// Seconds, 1 ms to about 16 s in factors of 2: the pipelines' range on 2 to 8 cores.
prometheus::Histogram::BucketBoundaries LatencyBuckets() {
  prometheus::Histogram::BucketBoundaries b;
  for (double s = 0.001; s < 20.0; s *= 2.0) b.push_back(s);
  return b;
}

}  // namespace

struct ServiceMetrics::Impl {
  std::shared_ptr<prometheus::Registry> registry = std::make_shared<prometheus::Registry>();
  prometheus::Family<prometheus::Counter>& requests =
      prometheus::BuildCounter()
          .Name("scenepose_requests_total")
          .Help("Answers by RPC method and gRPC status (stream frames one each)")
          .Register(*registry);
  prometheus::Counter& skipped =
      prometheus::BuildCounter()
          .Name("scenepose_frames_skipped_total")
          .Help("StreamEstimate frames replaced by a newer one (newest_only)")
          .Register(*registry)
          .Add({});
  prometheus::Family<prometheus::Counter>& exceptions =
      prometheus::BuildCounter()
          .Name("scenepose_exceptions_total")
          .Help("Exceptions caught at a request boundary (answered INTERNAL or RESOURCE_EXHAUSTED)")
          .Register(*registry);
  prometheus::Gauge& stream_buffered =
      prometheus::BuildGauge()
          .Name("scenepose_stream_buffered_max")
          .Help("Most answers one StreamEstimate call held waiting to be written")
          .Register(*registry)
          .Add({});
  prometheus::Gauge& queue_depth = prometheus::BuildGauge()
                                       .Name("scenepose_queue_depth")
                                       .Help("Requests waiting for a worker")
                                       .Register(*registry)
                                       .Add({});
  prometheus::Gauge& in_flight = prometheus::BuildGauge()
                                     .Name("scenepose_in_flight")
                                     .Help("Requests being computed by a worker")
                                     .Register(*registry)
                                     .Add({});
  prometheus::Histogram& queue_s = prometheus::BuildHistogram()
                                       .Name("scenepose_queue_seconds")
                                       .Help("Time from admission to a worker taking the request")
                                       .Register(*registry)
                                       .Add({}, LatencyBuckets());
  prometheus::Histogram& compute_s =
      prometheus::BuildHistogram()
          .Name("scenepose_compute_seconds")
          .Help("Time from dequeue to response ready, decoding included")
          .Register(*registry)
          .Add({}, LatencyBuckets());
  prometheus::Family<prometheus::Histogram>& stage_s = prometheus::BuildHistogram()
                                                           .Name("scenepose_stage_seconds")
                                                           .Help("Pipeline stage durations")
                                                           .Register(*registry);
  prometheus::Family<prometheus::Gauge>& bundle_info = prometheus::BuildGauge()
                                                           .Name("scenepose_bundle_info")
                                                           .Help("1 for the bundle being served")
                                                           .Register(*registry);
  prometheus::Gauge& generation = prometheus::BuildGauge()
                                      .Name("scenepose_bundle_generation")
                                      .Help("Bundle loads since start")
                                      .Register(*registry)
                                      .Add({});

  std::mutex mu;  // guards the label caches below and the bundle gauge swap
  std::map<std::pair<std::string, int>, prometheus::Counter*> by_code;
  std::map<std::string, prometheus::Histogram*> by_stage;
  prometheus::Gauge* bundle = nullptr;
  std::unique_ptr<prometheus::Exposer> exposer;
};

ServiceMetrics::ServiceMetrics() : impl_(std::make_unique<Impl>()) {}
ServiceMetrics::~ServiceMetrics() = default;

absl::Status ServiceMetrics::Listen(const std::string& host_port) {
  try {
    impl_->exposer = std::make_unique<prometheus::Exposer>(host_port, 1);
  } catch (const std::exception& e) {
    return absl::InternalError("metrics: could not listen on " + host_port + ": " + e.what());
  }
  impl_->exposer->RegisterCollectable(impl_->registry);
  return absl::OkStatus();
}

int ServiceMetrics::port() const {
  if (!impl_->exposer) return 0;
  const auto ports = impl_->exposer->GetListeningPorts();
  return ports.empty() ? 0 : ports.front();
}

void ServiceMetrics::Answered(std::string_view method, int code) {
  prometheus::Counter* c;
  {
    std::lock_guard<std::mutex> lock(impl_->mu);
    auto key = std::make_pair(std::string(method), code);
    auto it = impl_->by_code.find(key);
    if (it == impl_->by_code.end()) {
      it = impl_->by_code
               .emplace(key, &impl_->requests.Add(
                                 {{"method", std::string(method)}, {"code", CodeName(code)}}))
               .first;
    }
    c = it->second;
  }
  c->Increment();
}

void ServiceMetrics::Skipped() { impl_->skipped.Increment(); }

void ServiceMetrics::Exception(const std::string& where) {
  std::lock_guard<std::mutex> lock(impl_->mu);
  impl_->exceptions.Add({{"where", where}}).Increment();
}

void ServiceMetrics::StreamBuffered(int n) {
  std::lock_guard<std::mutex> lock(impl_->mu);
  if (n > impl_->stream_buffered.Value()) impl_->stream_buffered.Set(n);
}

void ServiceMetrics::Timed(double queue_ms, double compute_ms) {
  impl_->queue_s.Observe(queue_ms * 1e-3);
  impl_->compute_s.Observe(compute_ms * 1e-3);
}

void ServiceMetrics::Stage(const std::string& stage, double ms) {
  prometheus::Histogram* h;
  {
    std::lock_guard<std::mutex> lock(impl_->mu);
    auto it = impl_->by_stage.find(stage);
    if (it == impl_->by_stage.end())
      it = impl_->by_stage.emplace(stage, &impl_->stage_s.Add({{"stage", stage}}, LatencyBuckets()))
               .first;
    h = it->second;
  }
  h->Observe(ms * 1e-3);
}

void ServiceMetrics::SetQueueDepth(int n) { impl_->queue_depth.Set(n); }
void ServiceMetrics::AddInFlight(int delta) {
  if (delta >= 0)
    impl_->in_flight.Increment(delta);
  else
    impl_->in_flight.Decrement(-delta);
}

void ServiceMetrics::SetBundle(const std::string& id, const std::string& version, int generation) {
  std::lock_guard<std::mutex> lock(impl_->mu);
  if (impl_->bundle != nullptr) impl_->bundle_info.Remove(impl_->bundle);
  impl_->bundle = &impl_->bundle_info.Add({{"bundle_id", id}, {"version", version}});
  impl_->bundle->Set(1);
  impl_->generation.Set(generation);
}

std::string ServiceMetrics::Text() const {
  return prometheus::TextSerializer().Serialize(impl_->registry->Collect());
}

}  // namespace scenepose
