// scenepose-server: loads a model bundle once and serves scenepose.v1.Perception, the
// standard grpc.health.v1.Health service and server reflection. Health reports NOT_SERVING
// until the bundle is loaded. SIGINT / SIGTERM drain in-flight work and exit 0; SIGHUP reloads
// the bundle folder without dropping a request.
#include <condition_variable>
#include <csignal>
#include <mutex>
#include <fstream>
#include <thread>

#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "server_runner.h"

#ifndef SCENEPOSE_VERSION
#define SCENEPOSE_VERSION "unknown"
#endif

using namespace scenepose;

int main(int argc, char** argv) {
  // Block the stop signals in every thread; main waits for them with sigwait.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGHUP);  // reload the bundle
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  CLI::App app{"scenepose-server: 6-DoF object poses from RGB-D frames over gRPC"};
  std::string models, log_level = "info", port_file;
  ServerRunnerOptions ro;
  ServiceOptions& so = ro.service;
  int max_message_mb = 64, threads_per_worker = 0;
  double drain_s = 30.0;
  bool enable_pcl = false;
  app.add_option("--models", models, "model bundle folder (holds manifest.json)")->required();
  app.add_option("--listen", ro.listen, "HOST:PORT (plaintext; keep it on loopback); port 0 = any free")
      ->capture_default_str();
  app.add_option("--port-file", port_file, "write the bound port here once listening");
  app.add_option("--workers", so.workers, "worker threads running the pipeline")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  app.add_option("--queue", so.queue_capacity, "requests waiting for a worker before RESOURCE_EXHAUSTED")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  app.add_option("--threads-per-worker", threads_per_worker,
                 "data-parallel threads inside a request; 0 = cores / workers (at least 1)")
      ->check(CLI::Range(0, 256))
      ->capture_default_str();
  app.add_option("--max-message-mb", max_message_mb, "largest request or response, MiB")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  app.add_option("--drain-seconds", drain_s, "on SIGINT/SIGTERM, wait this long for in-flight work")
      ->capture_default_str();
  double summary_s = 60.0;
  app.add_option("--summary-seconds", summary_s, "log one info line about the calls of each period; 0 = off")
      ->check(CLI::Range(0.0, 86400.0))
      ->capture_default_str();
  app.add_flag("--enable-pcl", enable_pcl, "also load PCL's ObjRecRANSAC as recognizer 'pcl'");
  app.add_option("--log-level", log_level, "trace|debug|info|warn|error|off")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}))
      ->capture_default_str();
  app.set_config("--config", "",
                 "TOML / INI file of these flags (workers = 2, queue = 16, ...); the command line wins");
  app.allow_config_extras(false);  // a misspelt key in the file is an error, not ignored
  CLI11_PARSE(app, argc, argv);

  auto logger = spdlog::stderr_color_mt("server");
  logger->set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ %n: %v");
  spdlog::set_default_logger(logger);
  spdlog::set_level(spdlog::level::from_str(log_level));
  {  // the effective configuration, defaults included, one flag per line
    std::string config = app.config_to_str(/*default_also=*/true, /*write_description=*/false);
    while (!config.empty() && config.back() == '\n') config.pop_back();
    for (size_t at = 0; (at = config.find('\n', at)) != std::string::npos;) config.replace(at, 1, "; "), at += 2;
    spdlog::info("configuration: {}", config);
  }

  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  so.threads_per_worker = threads_per_worker > 0 ? threads_per_worker : std::max(1, cores / so.workers);
  so.max_message_bytes = static_cast<uint64_t>(max_message_mb) << 20;
  so.build_version = SCENEPOSE_VERSION;

  auto runner = ServerRunner::Start(ro);
  if (!runner.ok()) {
    spdlog::error("{}", runner.status().ToString());
    return 2;
  }
  spdlog::info("listening on {} (port {}); loading {} (NOT_SERVING until loaded)", ro.listen,
               (*runner)->port(), models);
  if (!port_file.empty()) {
    std::ofstream(port_file) << (*runner)->port() << "\n";
  }
  BundleLoadOptions lo;
  lo.with_pcl_recognizer = enable_pcl;
  if (auto s = (*runner)->LoadBundle(models, lo); !s.ok()) {
    spdlog::error("refusing to serve: {}", s.ToString());
    return 1;
  }
  spdlog::info("SERVING: {} workers x {} threads, queue {}, max message {} MiB", so.workers,
               so.threads_per_worker, so.queue_capacity, max_message_mb);

  std::mutex summary_mu;
  std::condition_variable summary_cv;
  bool stopping = false;
  std::thread summary;
  if (summary_s > 0) {
    summary = std::thread([&] {
      const auto period = std::chrono::milliseconds(static_cast<int64_t>(summary_s * 1000));
      std::unique_lock<std::mutex> lock(summary_mu);
      while (!summary_cv.wait_for(lock, period, [&] { return stopping; })) {
        spdlog::info("last {} s: {}", summary_s, (*runner)->service().TakeSummary());
      }
    });
  }
  int sig = 0;
  for (;;) {
    sigwait(&stop_signals, &sig);
    if (sig != SIGHUP) break;
    // Hot reload: the new bundle is loaded beside the old one and swapped in between
    // requests; calls already running finish on the bundle they started with. A bundle that
    // does not load leaves the old one serving.
    spdlog::info("SIGHUP: reloading {}", models);
    if (auto s = (*runner)->LoadBundle(models, lo); !s.ok()) {
      spdlog::error("reload refused, still serving the previous bundle: {}", s.ToString());
    }
  }
  {
    std::lock_guard<std::mutex> lock(summary_mu);
    stopping = true;
  }
  summary_cv.notify_all();
  if (summary.joinable()) summary.join();
  spdlog::info("signal {}: draining (up to {:.0f} s)", sig, drain_s);
  (*runner)->Shutdown(std::chrono::system_clock::now() +
                      std::chrono::milliseconds(static_cast<int64_t>(drain_s * 1000)));
  spdlog::info("stopped");
  return 0;
}
