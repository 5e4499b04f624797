// Owns a running gRPC server: the Perception service, gRPC's health service (NOT_SERVING
// until a bundle is loaded) and reflection. Used by scenepose-server's main and, in-process,
// by the integration tests.
#pragma once

#include <chrono>
#include <memory>
#include <string>

#include <grpcpp/server.h>

#include "absl/status/statusor.h"
#include "perception_service.h"

namespace scenepose {

struct ServerRunnerOptions {
  std::string listen = "127.0.0.1:50051";  ///< HOST:PORT; port 0 picks a free one
  ServiceOptions service;
};

class ServerRunner {
 public:
  /// Listening and NOT_SERVING. INTERNAL when the address cannot be bound.
  static absl::StatusOr<std::unique_ptr<ServerRunner>> Start(const ServerRunnerOptions& options);
  ~ServerRunner();

  int port() const { return port_; }
  PerceptionService& service() { return *service_; }
  /// Loads and validates the bundle, then reports SERVING. On error stays NOT_SERVING.
  absl::Status LoadBundle(const std::string& dir, const BundleLoadOptions& options);
  void SetBundle(std::shared_ptr<const ModelBundle> bundle);
  /// NOT_SERVING, no new calls, waits up to `deadline` for in-flight ones, joins the workers.
  void Shutdown(std::chrono::system_clock::time_point deadline);

  static constexpr char kServiceName[] = "scenepose.v1.Perception";

 private:
  ServerRunner() = default;
  std::unique_ptr<PerceptionService> service_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
  bool stopped_ = false;
};

}  // namespace scenepose
