// Owns a running gRPC server: the Perception service, gRPC's health service (NOT_SERVING
// until a bundle is loaded), reflection (unless turned off) and Admin (off unless it has a
// token or loopback-only insecure access was asked for). Used by scenepose-server's main and,
// in-process, by the integration tests.
#pragma once

#include <grpcpp/server.h>

#include <chrono>
#include <memory>
#include <mutex>
#include <string>

#include "absl/status/statusor.h"
#include "admin_service.h"
#include "perception_service.h"

namespace scenepose {

/// TLS for the listener; an empty certificate means plaintext.
struct TlsOptions {
  std::string cert_chain_pem;  ///< the server's certificate (chain), PEM
  std::string private_key_pem;
  /// Non-empty: mutual TLS, clients must present a certificate signed by one of these CAs.
  std::string client_ca_pem;
};

/// "127.x.x.x:P", "localhost:P", "[::1]:P" or a unix socket.
bool IsLoopbackAddress(const std::string& listen);

struct ServerRunnerOptions {
  std::string listen = "127.0.0.1:50051";  ///< HOST:PORT; port 0 picks a free one
  ServiceOptions service;
  TlsOptions tls;
  /// Token for the Admin service; empty: the same as service.auth_token. With neither, Admin
  /// is off (PERMISSION_DENIED) unless admin_insecure_loopback.
  std::string admin_token;
  /// Admin without a token; refused at start unless `listen` is a loopback address.
  bool admin_insecure_loopback = false;
  /// Admin.ReloadBundle loads only folders that resolve (symlinks followed) inside this one;
  /// empty: the parent of the folder LoadBundle was given.
  std::string models_root;
  /// gRPC server reflection (grpcurl, grpc_cli); --no-reflection turns it off.
  bool reflection = true;
  /// Non-empty: serve Prometheus metrics on HOST:PORT (/metrics; port 0: any free one).
  std::string metrics_listen;
};

class ServerRunner {
 public:
  /// Listening and NOT_SERVING. INTERNAL when the address cannot be bound.
  static absl::StatusOr<std::unique_ptr<ServerRunner>> Start(const ServerRunnerOptions& options);
  ~ServerRunner();

  int port() const { return port_; }
  int metrics_port() const { return service_->metrics().port(); }
  PerceptionService& service() { return *service_; }
  /// Loads and validates the bundle, then reports SERVING. On error the old bundle (or
  /// NOT_SERVING) stays. `dir` and `options` are kept for reloads (Admin.ReloadBundle with no
  /// folder, SIGHUP: Reload("")).
  absl::Status LoadBundle(const std::string& dir, const BundleLoadOptions& options);
  absl::StatusOr<::scenepose::v1::ReloadBundleResponse> Reload(const std::string& dir);
  int SetBundle(std::shared_ptr<const ModelBundle> bundle);  ///< returns the generation
  /// NOT_SERVING, no new calls, waits up to `deadline` for in-flight ones, joins the workers.
  void Shutdown(std::chrono::system_clock::time_point deadline);

  /// True while an Admin reload is loading (Shutdown answers it and leaves it running).
  bool admin_reload_running() const { return admin_->busy(); }
  /// Reload for Admin: PERMISSION_DENIED unless `dir` resolves inside the models root.
  absl::StatusOr<::scenepose::v1::ReloadBundleResponse> AdminReload(const std::string& dir);

  static constexpr char kServiceName[] = "scenepose.v1.Perception";

 private:
  ServerRunner() = default;
  std::unique_ptr<PerceptionService> service_;
  std::unique_ptr<AdminService> admin_;
  std::mutex load_mu_;  // one load at a time; guards the two below
  std::string models_dir_;
  std::string models_root_;  // configured; empty = the parent of models_dir_
  BundleLoadOptions load_options_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
  bool stopped_ = false;
};

}  // namespace scenepose
