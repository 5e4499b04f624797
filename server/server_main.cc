// scenepose-server: loads a model bundle once and serves scenepose.v1.Perception, the
// standard grpc.health.v1.Health service and server reflection. Health reports NOT_SERVING
// until the bundle is loaded. SIGINT / SIGTERM drain in-flight work and exit 0.
#include <csignal>
#include <thread>

#include <CLI/CLI.hpp>
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/security/server_credentials.h>
#include <grpcpp/server.h>
#include <grpcpp/server_builder.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "perception_service.h"

#ifndef SCENEPOSE_VERSION
#define SCENEPOSE_VERSION "unknown"
#endif

using namespace scenepose;

namespace {
constexpr char kServiceName[] = "scenepose.v1.Perception";
}

int main(int argc, char** argv) {
  // Block the stop signals in every thread; one thread waits for them with sigwait.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  CLI::App app{"scenepose-server: 6-DoF object poses from RGB-D frames over gRPC"};
  std::string models, listen = "127.0.0.1:50051", log_level = "info";
  ServiceOptions so;
  int max_message_mb = 64;
  double drain_s = 30.0;
  bool enable_pcl = false;
  app.add_option("--models", models, "model bundle folder (holds manifest.json)")->required();
  app.add_option("--listen", listen, "HOST:PORT to listen on (plaintext; keep it on loopback)")
      ->capture_default_str();
  app.add_option("--workers", so.workers, "worker threads running the pipeline")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  app.add_option("--queue", so.queue_capacity, "requests waiting for a worker before RESOURCE_EXHAUSTED")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  int threads_per_worker = 0;
  app.add_option("--threads-per-worker", threads_per_worker,
                 "data-parallel threads inside a request; 0 = cores / workers (at least 1)")
      ->check(CLI::Range(0, 256))
      ->capture_default_str();
  app.add_option("--max-message-mb", max_message_mb, "largest request or response, MiB")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  app.add_option("--drain-seconds", drain_s, "on SIGINT/SIGTERM, wait this long for in-flight work")
      ->capture_default_str();
  app.add_flag("--enable-pcl", enable_pcl, "also load PCL's ObjRecRANSAC as recognizer 'pcl'");
  app.add_option("--log-level", log_level, "trace|debug|info|warn|error|off")->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  auto logger = spdlog::stderr_color_mt("server");
  logger->set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ %n: %v");
  spdlog::set_default_logger(logger);
  spdlog::set_level(spdlog::level::from_str(log_level));

  const int cores = std::max(1u, std::thread::hardware_concurrency());
  so.threads_per_worker = threads_per_worker > 0 ? threads_per_worker : std::max(1, cores / so.workers);
  so.max_message_bytes = static_cast<uint64_t>(max_message_mb) << 20;
  so.build_version = SCENEPOSE_VERSION;

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  PerceptionService service(so);
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort(listen, grpc::InsecureServerCredentials(), &port);
  builder.SetMaxReceiveMessageSize(max_message_mb << 20);
  builder.SetMaxSendMessageSize(max_message_mb << 20);
  builder.RegisterService(&service);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (!server || port == 0) {
    spdlog::error("could not listen on {}", listen);
    return 2;
  }
  grpc::HealthCheckServiceInterface* health = server->GetHealthCheckService();
  health->SetServingStatus(false);
  health->SetServingStatus(kServiceName, false);
  spdlog::info("listening on {} (port {}); loading {} (NOT_SERVING until loaded)", listen, port, models);

  BundleLoadOptions lo;
  lo.with_pcl_recognizer = enable_pcl;
  auto bundle = ModelBundle::Load(models, lo);
  if (!bundle.ok()) {
    spdlog::error("refusing to serve: {}", bundle.status().ToString());
    server->Shutdown();
    return 1;
  }
  spdlog::info("bundle {} version {}: {} objects, recognizers [{}], loaded in {:.0f} ms",
               (*bundle)->id(), (*bundle)->version(), (*bundle)->objects().size(),
               fmt::join((*bundle)->recognizers(), ", "), (*bundle)->load_ms());
  service.SetBundle(*bundle);
  health->SetServingStatus(kServiceName, true);
  health->SetServingStatus(true);
  spdlog::info("SERVING: {} workers x {} threads, queue {}, max message {} MiB", so.workers,
               so.threads_per_worker, so.queue_capacity, max_message_mb);

  int sig = 0;
  sigwait(&stop_signals, &sig);
  spdlog::info("signal {}: draining (up to {:.0f} s)", sig, drain_s);
  health->SetServingStatus(false);
  health->SetServingStatus(kServiceName, false);
  const auto deadline = std::chrono::system_clock::now() +
                        std::chrono::milliseconds(static_cast<int64_t>(drain_s * 1000));
  // Shutdown stops new calls and waits for in-flight ones, which the workers finish.
  std::thread stopper([&] { server->Shutdown(deadline); });
  stopper.join();
  service.Drain();
  spdlog::info("stopped");
  return 0;
}
