// scenepose-server: loads a model bundle once and serves scenepose.v1.Perception, the
// standard grpc.health.v1.Health service and server reflection. Health reports NOT_SERVING
// until the bundle is loaded. SIGINT / SIGTERM drain in-flight work and exit 0; SIGHUP reloads
// the bundle folder without dropping a request.
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <condition_variable>
#include <csignal>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <mutex>
#include <thread>

#include "absl/strings/str_cat.h"
#include "core/guard.h"
#include "io/model_io.h"
#include "server_runner.h"
#include "tool_common.h"

#ifndef SCENEPOSE_VERSION
#define SCENEPOSE_VERSION "unknown"
#endif

using namespace scenepose;

namespace {

// Every flag of the server, before it is checked and turned into the runner's options.
struct ServerFlags {
  std::string models, log_level = "info", port_file;
  ServerRunnerOptions ro;
  int max_message_mb = 64, threads_per_worker = 0;
  double drain_s = 30.0;
  bool enable_pcl = false;
  int request_memory_mb = 0;
  int max_model_mb = static_cast<int>(kDefaultMaxModelFileBytes >> 20);
  std::string fusion_calibration;
  double summary_s = 60.0;
  std::string tls_cert, tls_key, tls_client_ca, token_file, admin_token_file;
  bool no_reflection = false;
  std::string metrics_port_file;
  std::string verification;
  tools::WorkspaceFlags workspace;
};

// Declares the flags of where the server listens and how it admits and runs requests.
void AddServingFlags(CLI::App& app, ServerFlags* f) {
  ServerRunnerOptions& ro = f->ro;
  ServiceOptions& so = ro.service;
  app.add_option("--models", f->models, "model bundle folder (holds manifest.json)")->required();
  app.add_option("--listen", ro.listen,
                 "HOST:PORT; port 0 = any free (plaintext unless --tls-cert: keep it on loopback)")
      ->capture_default_str();
  app.add_option("--port-file", f->port_file, "write the bound port here once listening");
  app.add_option("--workers", so.workers, "worker threads running the pipeline")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  app.add_option("--queue", so.queue_capacity,
                 "requests waiting for a worker before RESOURCE_EXHAUSTED")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  app.add_option("--threads-per-worker", f->threads_per_worker,
                 "data-parallel threads inside a request; 0 = share the cores: each request takes "
                 "those idle when it starts (at least 1), so a lone request uses them all")
      ->check(CLI::Range(0, 256))
      ->capture_default_str();
  app.add_option("--max-message-mb", f->max_message_mb, "largest request or response, MiB")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  app.add_option("--max-pixels", so.max_pixels,
                 "largest image a request may send, pixels (refused from the intrinsics, before "
                 "decoding); 0 = no limit")
      ->capture_default_str();
  f->request_memory_mb = static_cast<int>(so.request_memory_bytes >> 20);
  app.add_option("--request-memory-mb", f->request_memory_mb,
                 "working memory one request may take in the pipeline's stages, MiB "
                 "(RESOURCE_EXHAUSTED beyond); "
                 "size the process for --workers times this plus the bundle")
      ->check(CLI::Range(0, 1 << 20))
      ->capture_default_str();
  app.add_option("--max-model-mb", f->max_model_mb,
                 "largest object model file a bundle may hold (at start and on Admin loads), "
                 "MiB; a larger one is refused before it is read")
      ->check(CLI::Range(1, 1 << 20))
      ->capture_default_str();
  app.add_option("--stream-buffer", so.stream_max_buffered,
                 "answers a StreamEstimate call may hold unwritten before it stops reading the "
                 "client's frames")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  app.add_option("--fusion-calibration", f->fusion_calibration,
                 "fusing streams: the fused probability's model (scenepose-eval --fuse "
                 "--fuse-fit); default: the "
                 "built-in one, fitted on rendered clutter-preset sequences");
  app.add_option("--drain-seconds", f->drain_s,
                 "on SIGINT/SIGTERM, wait this long for in-flight work")
      ->capture_default_str();
  app.add_option("--summary-seconds", f->summary_s,
                 "log one info line about the calls of each period; 0 = off")
      ->check(CLI::Range(0.0, 86400.0))
      ->capture_default_str();
}

// Declares the flags of TLS, tokens, the Admin service, reflection and metrics.
void AddSecurityFlags(CLI::App& app, ServerFlags* f) {
  ServerRunnerOptions& ro = f->ro;
  app.add_option("--tls-cert", f->tls_cert,
                 "server certificate chain (PEM); with --tls-key turns TLS on")
      ->check(CLI::ExistingFile);
  app.add_option("--tls-key", f->tls_key, "server private key (PEM)")->check(CLI::ExistingFile);
  app.add_option(
         "--tls-client-ca", f->tls_client_ca,
         "CA certificates (PEM) for mutual TLS: clients must present a certificate they signed")
      ->check(CLI::ExistingFile);
  app.add_option(
         "--auth-token-file", f->token_file,
         "file holding a bearer token; every call then needs \"authorization: Bearer <token>\"")
      ->check(CLI::ExistingFile);
  app.add_option("--admin-token-file", f->admin_token_file,
                 "token for the Admin service (default: --auth-token-file's)")
      ->check(CLI::ExistingFile);
  app.add_flag("--admin-insecure-loopback", ro.admin_insecure_loopback,
               "turn Admin on without a token (only with a loopback --listen); without it and "
               "without a token "
               "Admin answers PERMISSION_DENIED");
  app.add_option("--models-root", ro.models_root,
                 "Admin.ReloadBundle loads only folders inside this one, symlinks resolved "
                 "(default: the parent of --models)");
  app.add_flag("--no-reflection", f->no_reflection, "do not serve gRPC server reflection");
  app.add_option("--metrics-listen", ro.metrics_listen,
                 "serve Prometheus metrics on HOST:PORT /metrics (off when empty)");
  app.add_option("--metrics-port-file", f->metrics_port_file,
                 "write the metrics port here once listening");
}

// Declares the flags of what requests get by default (PCL, workspace, verification), the log
// level and the config file.
void AddPipelineFlags(CLI::App& app, ServerFlags* f) {
  app.add_flag("--enable-pcl", f->enable_pcl, "also load PCL's ObjRecRANSAC as recognizer 'pcl'");
  tools::AddWorkspaceFlags(app, &f->workspace, "for requests that ask for none: ");
  app.add_option("--verification", f->verification,
                 "for requests that name none: none | local | global | pcl-go | pcl-papazov "
                 "(default: the bundle's)")
      ->check(CLI::IsMember({"", "none", "local", "global", "pcl-go", "pcl-papazov"}));
  app.add_option("--log-level", f->log_level, "trace|debug|info|warn|error|off")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}))
      ->capture_default_str();
  app.set_config(
      "--config", "",
      "TOML / INI file of these flags (workers = 2, queue = 16, ...); the command line wins");
  app.allow_config_extras(false);  // a misspelt key in the file is an error, not ignored
}

// Puts the verification, fusion calibration and workspace flags into the service options;
// 2 and a message when the calibration cannot be read or the workspace is invalid.
int ApplyRequestDefaults(ServerFlags& f) {
  ServiceOptions& so = f.ro.service;
  if (!f.verification.empty())
    so.verification = *ParseVerificationMode(f.verification);  // CLI11 checked the name
  if (!f.fusion_calibration.empty()) {
    auto m = ReadFusionCalibration(f.fusion_calibration);
    if (!m.ok()) {
      std::fprintf(stderr, "scenepose-server: %s\n", std::string(m.status().message()).c_str());
      return 2;
    }
    so.fusion.calibration = *std::move(m);
  }
  auto workspace = f.workspace.Resolve();
  if (!workspace.ok()) {
    std::fprintf(stderr, "scenepose-server: %s\n",
                 std::string(workspace.status().message()).c_str());
    return 2;
  }
  if (*workspace) so.support_workspace = **workspace;
  return 0;
}

// Makes the "server" logger the default at `log_level` and logs the effective configuration.
void StartLogging(const CLI::App& app, const std::string& log_level) {
  auto logger = spdlog::stderr_color_mt("server");
  logger->set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ %n: %v");
  spdlog::set_default_logger(logger);
  spdlog::set_level(spdlog::level::from_str(log_level));
  {  // the effective configuration, defaults included, one flag per line
    std::string config = app.config_to_str(/*default_also=*/true, /*write_description=*/false);
    while (!config.empty() && config.back() == '\n') config.pop_back();
    for (size_t at = 0; (at = config.find('\n', at)) != std::string::npos;)
      config.replace(at, 1, "; "), at += 2;
    spdlog::info("configuration: {}", config);
  }
}

// Reads the whole of `path` into `out`; false when it cannot be read.
bool ReadWholeFile(const std::string& path, std::string* out) {
  std::ifstream in(path, std::ios::binary);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (!in.good() && !in.eof()) return false;
  *out = std::move(text);
  return true;
}

// `s` without its trailing newlines, carriage returns and spaces.
std::string TrimTrailing(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.pop_back();
  return s;
}

// Checks the TLS flags, reads the certificates and tokens into the options (their contents are
// never logged) and warns about plaintext off loopback; 2 when something does not fit.
int ReadSecrets(ServerFlags& f) {
  ServerRunnerOptions& ro = f.ro;
  ServiceOptions& so = ro.service;
  if (f.tls_cert.empty() != f.tls_key.empty()) {
    spdlog::error("--tls-cert and --tls-key go together");
    return 2;
  }
  if (!f.tls_client_ca.empty() && f.tls_cert.empty()) {
    spdlog::error("--tls-client-ca (mutual TLS) needs --tls-cert and --tls-key");
    return 2;
  }
  for (auto [path, out] : {std::pair{&f.tls_cert, &ro.tls.cert_chain_pem},
                           std::pair{&f.tls_key, &ro.tls.private_key_pem},
                           std::pair{&f.tls_client_ca, &ro.tls.client_ca_pem},
                           std::pair{&f.token_file, &so.auth_token},
                           std::pair{&f.admin_token_file, &ro.admin_token}}) {
    if (!path->empty() && !ReadWholeFile(*path, out)) {
      spdlog::error("cannot read {}", *path);
      return 2;
    }
  }
  so.auth_token = TrimTrailing(so.auth_token);
  ro.admin_token = TrimTrailing(ro.admin_token);
  if ((!f.token_file.empty() && so.auth_token.empty()) ||
      (!f.admin_token_file.empty() && ro.admin_token.empty())) {
    spdlog::error("a token file is empty");
    return 2;
  }
  if (ro.tls.cert_chain_pem.empty() && !IsLoopbackAddress(ro.listen)) {
    spdlog::warn(
        "plaintext on {}: frames and tokens cross the network unencrypted; use --tls-cert / "
        "--tls-key "
        "unless a TLS-terminating proxy or a private network is in front",
        ro.listen);
  }
  return 0;
}

// Puts the threads, message and memory limits, reflection and version into the options.
void ApplyLimits(ServerFlags& f) {
  ServiceOptions& so = f.ro.service;
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  so.threads_per_worker =
      f.threads_per_worker > 0 ? f.threads_per_worker : std::max(1, cores / so.workers);
  so.shared_cores = f.threads_per_worker > 0 ? 0 : cores;
  so.max_message_bytes = static_cast<uint64_t>(f.max_message_mb) << 20;
  so.request_memory_bytes = static_cast<size_t>(f.request_memory_mb) << 20;
  f.ro.reflection = !f.no_reflection;
  so.build_version = SCENEPOSE_VERSION;
}

// Serves until SIGINT / SIGTERM: logs a summary every --summary-seconds, reloads the bundle on
// SIGHUP, then drains and returns the exit code (or leaves at once while a reload still loads).
int ServeUntilStopped(ServerRunner& server, const ServerFlags& f, const sigset_t& stop_signals) {
  const double summary_s = f.summary_s;
  std::mutex summary_mu;
  std::condition_variable summary_cv;
  bool stopping = false;
  std::thread summary;
  if (summary_s > 0) {
    summary = std::thread([&] {
      const auto period = std::chrono::milliseconds(static_cast<int64_t>(summary_s * 1000));
      std::unique_lock<std::mutex> lock(summary_mu);
      while (!summary_cv.wait_for(lock, period, [&] { return stopping; })) {
        spdlog::info("last {} s: {}", summary_s, server.service().TakeSummary());
      }
    });
  }
  int sig = 0;
  std::atomic<bool> sighup_loading{false};
  std::thread sighup_reload;
  for (;;) {
    sigwait(&stop_signals, &sig);
    if (sig != SIGHUP) break;
    // Hot reload: the new bundle is loaded beside the old one and swapped in between
    // requests; calls already running finish on the bundle they started with. A bundle that
    // does not load leaves the old one serving. It loads on a thread of its own, so that a
    // SIGTERM during a long load is still answered at once.
    if (sighup_loading.exchange(true)) {
      spdlog::warn("SIGHUP: a reload is already running; ignored");
      continue;
    }
    if (sighup_reload.joinable()) sighup_reload.join();
    spdlog::info("SIGHUP: reloading {}", f.models);
    sighup_reload = std::thread([&server, &sighup_loading] {
      auto s = Guarded("SIGHUP reload", [&] { return server.Reload(""); });
      if (!s.ok())
        spdlog::error("reload refused, still serving the previous bundle: {}",
                      s.status().ToString());
      sighup_loading = false;
    });
  }
  {
    std::lock_guard<std::mutex> lock(summary_mu);
    stopping = true;
  }
  summary_cv.notify_all();
  if (summary.joinable()) summary.join();
  spdlog::info("signal {}: draining (up to {:.0f} s)", sig, f.drain_s);
  server.Shutdown(std::chrono::system_clock::now() +
                  std::chrono::milliseconds(static_cast<int64_t>(f.drain_s * 1000)));
  if (sighup_loading || server.admin_reload_running()) {
    // A bundle still loading is abandoned, not awaited: nothing else runs, so leave without
    // unwinding the objects the loader is still using.
    spdlog::info("stopped (a bundle reload was still loading and is abandoned)");
    spdlog::shutdown();
    std::_Exit(0);
  }
  if (sighup_reload.joinable()) sighup_reload.join();
  spdlog::info("stopped");
  return 0;
}

// Starts the runner, writes the port files, loads the bundle and serves until stopped; 2 when
// the runner does not start, 1 when the bundle does not load.
int Serve(const ServerFlags& f, const sigset_t& stop_signals) {
  const ServerRunnerOptions& ro = f.ro;
  const ServiceOptions& so = ro.service;
  auto runner = ServerRunner::Start(ro);
  if (!runner.ok()) {
    spdlog::error("{}", runner.status().ToString());
    return 2;
  }
  spdlog::info("listening on {} (port {}, {}{}); loading {} (NOT_SERVING until loaded)", ro.listen,
               (*runner)->port(),
               ro.tls.cert_chain_pem.empty()  ? "plaintext"
               : ro.tls.client_ca_pem.empty() ? "TLS"
                                              : "mutual TLS",
               so.auth_token.empty() ? "" : ", bearer token", f.models);
  if (!ro.metrics_listen.empty())
    spdlog::info("metrics on {} (port {}) /metrics", ro.metrics_listen, (*runner)->metrics_port());
  if (!f.metrics_port_file.empty())
    std::ofstream(f.metrics_port_file) << (*runner)->metrics_port() << "\n";
  if (!f.port_file.empty()) {
    std::ofstream(f.port_file) << (*runner)->port() << "\n";
  }
  BundleLoadOptions lo;
  lo.with_pcl_recognizer = f.enable_pcl;
  lo.max_model_file_bytes = static_cast<uint64_t>(f.max_model_mb) << 20;
  if (auto s = (*runner)->LoadBundle(f.models, lo); !s.ok()) {
    spdlog::error("refusing to serve: {}", s.ToString());
    return 1;
  }
  spdlog::info("SERVING: {} workers, {}, queue {}, max message {} MiB", so.workers,
               so.shared_cores > 0 ? absl::StrCat("sharing ", so.shared_cores, " cores")
                                   : absl::StrCat(so.threads_per_worker, " threads each"),
               so.queue_capacity, f.max_message_mb);
  return ServeUntilStopped(**runner, f, stop_signals);
}

}  // namespace

int main(int argc, char** argv) {
  // Block the stop signals in every thread; main waits for them with sigwait.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGHUP);  // reload the bundle
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  CLI::App app{"scenepose-server: 6-DoF object poses from RGB-D frames over gRPC"};
  ServerFlags f;
  AddServingFlags(app, &f);
  AddSecurityFlags(app, &f);
  AddPipelineFlags(app, &f);
  CLI11_PARSE(app, argc, argv);
  if (int rc = ApplyRequestDefaults(f); rc != 0) return rc;
  StartLogging(app, f.log_level);
  if (int rc = ReadSecrets(f); rc != 0) return rc;
  ApplyLimits(f);
  return Serve(f, stop_signals);
}
