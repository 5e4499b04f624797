#include "server_runner.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/security/server_credentials.h>
#include <grpcpp/server_builder.h>
#include <spdlog/spdlog.h>

#include "core/status_macros.h"

namespace scenepose {

absl::StatusOr<std::unique_ptr<ServerRunner>> ServerRunner::Start(const ServerRunnerOptions& o) {
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  std::unique_ptr<ServerRunner> r(new ServerRunner());
  r->service_ = std::make_unique<PerceptionService>(o.service);
  grpc::ServerBuilder builder;
  builder.AddListeningPort(o.listen, grpc::InsecureServerCredentials(), &r->port_);
  const int max_bytes = static_cast<int>(std::min<uint64_t>(o.service.max_message_bytes, INT32_MAX));
  builder.SetMaxReceiveMessageSize(max_bytes);
  builder.SetMaxSendMessageSize(max_bytes);
  builder.RegisterService(r->service_.get());
  r->server_ = builder.BuildAndStart();
  if (!r->server_ || r->port_ == 0) return absl::InternalError("could not listen on " + o.listen);
  grpc::HealthCheckServiceInterface* health = r->server_->GetHealthCheckService();
  health->SetServingStatus(false);
  health->SetServingStatus(kServiceName, false);
  return r;
}

ServerRunner::~ServerRunner() { Shutdown(std::chrono::system_clock::now()); }

absl::Status ServerRunner::LoadBundle(const std::string& dir, const BundleLoadOptions& options) {
  SP_ASSIGN_OR_RETURN(auto bundle, ModelBundle::Load(dir, options));
  spdlog::info("bundle {} version {}: {} objects, recognizers [{}], loaded in {:.0f} ms", bundle->id(),
               bundle->version(), bundle->objects().size(), fmt::join(bundle->recognizers(), ", "),
               bundle->load_ms());
  SetBundle(std::move(bundle));
  return absl::OkStatus();
}

void ServerRunner::SetBundle(std::shared_ptr<const ModelBundle> bundle) {
  service_->SetBundle(std::move(bundle));
  grpc::HealthCheckServiceInterface* health = server_->GetHealthCheckService();
  health->SetServingStatus(kServiceName, true);
  health->SetServingStatus(true);
}

void ServerRunner::Shutdown(std::chrono::system_clock::time_point deadline) {
  if (stopped_) return;
  stopped_ = true;
  grpc::HealthCheckServiceInterface* health = server_->GetHealthCheckService();
  health->SetServingStatus(false);
  health->SetServingStatus(kServiceName, false);
  // Stops new calls and waits for in-flight ones (the workers finish them), then joins.
  server_->Shutdown(deadline);
  service_->Drain();
}

}  // namespace scenepose
