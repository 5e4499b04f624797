#include "server_runner.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/security/server_credentials.h>
#include <grpcpp/server_builder.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>

#include "core/status_macros.h"
#include "pipelines/registry.h"

namespace fs = std::filesystem;

namespace scenepose {

namespace {

// Server reflection for one builder, on or off. Linking grpc++_reflection registers its plugin
// for every server of the process (a static initialiser), so this option first drops that one
// and then adds its own when asked to.
class ReflectionOption final : public grpc::ServerBuilderOption {
 public:
  explicit ReflectionOption(bool enable) : enable_(enable) {}
  void UpdateArguments(grpc::ChannelArguments*) override {}
  void UpdatePlugins(std::vector<std::unique_ptr<grpc::ServerBuilderPlugin>>* plugins) override {
    grpc::reflection::ProtoServerReflectionPlugin reflection;
    plugins->erase(std::remove_if(plugins->begin(), plugins->end(),
                                  [&](const auto& p) { return p->name() == reflection.name(); }),
                   plugins->end());
    if (enable_)
      plugins->push_back(std::make_unique<grpc::reflection::ProtoServerReflectionPlugin>());
  }

 private:
  bool enable_;
};

}  // namespace

bool IsLoopbackAddress(const std::string& listen) {
  return listen.rfind("127.", 0) == 0 || listen.rfind("localhost:", 0) == 0 ||
         listen.rfind("[::1]:", 0) == 0 || listen.rfind("unix:", 0) == 0;
}

absl::StatusOr<std::unique_ptr<ServerRunner>> ServerRunner::Start(const ServerRunnerOptions& o) {
  grpc::EnableDefaultHealthCheckService(true);
  if (o.admin_insecure_loopback && !IsLoopbackAddress(o.listen)) {
    return absl::InvalidArgumentError(
        "--admin-insecure-loopback needs a loopback --listen (127.0.0.1, localhost, "
        "[::1] or unix:), not " +
        o.listen);
  }
  std::unique_ptr<ServerRunner> r(new ServerRunner());
  r->service_ = std::make_unique<PerceptionService>(o.service);
  r->models_root_ = o.models_root;
  ServerRunner* runner = r.get();
  const std::string admin_token = o.admin_token.empty() ? o.service.auth_token : o.admin_token;
  const bool admin_on = !admin_token.empty() || o.admin_insecure_loopback;
  r->admin_ = std::make_unique<AdminService>(
      r->service_.get(), admin_on, admin_token,
      [runner](const std::string& dir) { return runner->AdminReload(dir); });
  if (!o.metrics_listen.empty())
    SP_RETURN_IF_ERROR(r->service_->metrics().Listen(o.metrics_listen));
  std::shared_ptr<grpc::ServerCredentials> credentials = grpc::InsecureServerCredentials();
  if (!o.tls.cert_chain_pem.empty()) {
    grpc::SslServerCredentialsOptions ssl(
        o.tls.client_ca_pem.empty() ? GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE
                                    : GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY);
    ssl.pem_root_certs = o.tls.client_ca_pem;
    ssl.pem_key_cert_pairs.push_back({o.tls.private_key_pem, o.tls.cert_chain_pem});
    credentials = grpc::SslServerCredentials(ssl);
  }
  grpc::ServerBuilder builder;
  builder.SetOption(std::make_unique<ReflectionOption>(o.reflection));
  builder.AddListeningPort(o.listen, credentials, &r->port_);
  const int max_bytes =
      static_cast<int>(std::min<uint64_t>(o.service.max_message_bytes, INT32_MAX));
  builder.SetMaxReceiveMessageSize(max_bytes);
  builder.SetMaxSendMessageSize(max_bytes);
  builder.RegisterService(r->service_.get());
  builder.RegisterService(r->admin_.get());
  r->server_ = builder.BuildAndStart();
  if (!r->server_ || r->port_ == 0) {
    return absl::InternalError(
        "could not listen on " + o.listen +
        (o.tls.cert_chain_pem.empty() ? "" : " (or the TLS certificate / key were refused)"));
  }
  grpc::HealthCheckServiceInterface* health = r->server_->GetHealthCheckService();
  health->SetServingStatus(false);
  health->SetServingStatus(kServiceName, false);
  return r;
}

ServerRunner::~ServerRunner() { Shutdown(std::chrono::system_clock::now()); }

absl::Status ServerRunner::LoadBundle(const std::string& dir, const BundleLoadOptions& options) {
  {
    std::lock_guard<std::mutex> lock(load_mu_);
    models_dir_ = dir;
    load_options_ = options;
  }
  return Reload("").status();
}

absl::StatusOr<::scenepose::v1::ReloadBundleResponse> ServerRunner::Reload(const std::string& dir) {
  std::lock_guard<std::mutex> lock(load_mu_);
  const std::string& from = dir.empty() ? models_dir_ : dir;
  if (from.empty()) return absl::FailedPreconditionError("no bundle folder to reload");
  SP_ASSIGN_OR_RETURN(auto bundle, ::scenepose::LoadBundle(from, load_options_));
  spdlog::info("bundle {} version {}: {} objects, recognizers [{}], loaded in {:.0f} ms from {}",
               bundle->id(), bundle->version(), bundle->objects().size(),
               fmt::join(Pipeline(bundle).RecognizerNames(""), ", "), bundle->load_ms(), from);
  std::vector<std::string> calibrated, raw;
  const Pipeline loaded(bundle);
  for (const auto& p : bundle->pipelines()) {
    const LoadedPipeline* lp = loaded.Find(p);
    std::vector<RecognizerChoice> recs =
        lp != nullptr ? lp->recognizers() : std::vector<RecognizerChoice>{};
    if (recs.empty()) recs.push_back(RecognizerChoice::kDefault);
    for (RecognizerChoice r : recs) {
      if (r == RecognizerChoice::kPcl) continue;  // scored with orr's calibration
      (bundle->calibration(p, RecognizerName(r)) != nullptr ? calibrated : raw)
          .push_back(ModelBundle::CalibrationKey(p, RecognizerName(r)));
    }
  }
  spdlog::info("verification {} by default; scores calibrated for [{}]",
               VerificationModeName(bundle->verification().default_mode),
               fmt::join(calibrated, ", "));
  if (!raw.empty()) {
    spdlog::warn(
        "bundle {} has no score calibration for [{}]: their scores are raw, not probabilities "
        "(retrain with scenepose-train to calibrate them)",
        bundle->id(), fmt::join(raw, ", "));
  }
  ::scenepose::v1::ReloadBundleResponse out;
  out.set_bundle_id(bundle->id());
  out.set_bundle_version(bundle->version());
  out.set_load_ms(bundle->load_ms());
  out.set_bundle_generation(SetBundle(std::move(bundle)));
  return out;
}

absl::StatusOr<::scenepose::v1::ReloadBundleResponse> ServerRunner::AdminReload(
    const std::string& dir) {
  if (!dir.empty()) {
    std::string root;
    {
      std::lock_guard<std::mutex> lock(load_mu_);
      root = !models_root_.empty() ? models_root_
             : models_dir_.empty()
                 ? std::string()
                 : fs::weakly_canonical(fs::path(models_dir_)).parent_path().string();
    }
    std::error_code ec;
    const fs::path want = fs::weakly_canonical(fs::absolute(dir, ec), ec);
    const fs::path base = fs::weakly_canonical(fs::path(root), ec);
    // Inside: every component of the root is a leading component of the folder.
    const auto [end_root, end_want] =
        std::mismatch(base.begin(), base.end(), want.begin(), want.end());
    if (root.empty() || ec || end_root != base.end()) {
      return absl::PermissionDeniedError(
          "models_dir " + dir + " resolves to " + want.string() + ", outside the models root " +
          (root.empty() ? "(none)" : base.string()) + " (--models-root)");
    }
  }
  return Reload(dir);
}

int ServerRunner::SetBundle(std::shared_ptr<const ModelBundle> bundle) {
  const int generation = service_->SetBundle(std::move(bundle));
  grpc::HealthCheckServiceInterface* health = server_->GetHealthCheckService();
  health->SetServingStatus(kServiceName, true);
  health->SetServingStatus(true);
  return generation;
}

void ServerRunner::Shutdown(std::chrono::system_clock::time_point deadline) {
  if (stopped_) return;
  stopped_ = true;
  // A reload still loading is answered now and left to finish on its own: shutdown does not
  // wait for it.
  if (admin_->Abandon()) spdlog::warn("shutdown: abandoning the bundle reload still running");
  grpc::HealthCheckServiceInterface* health = server_->GetHealthCheckService();
  health->SetServingStatus(false);
  health->SetServingStatus(kServiceName, false);
  // Stops new calls and waits for in-flight ones (the workers finish them), then joins.
  server_->Shutdown(deadline);
  service_->Drain();
}

}  // namespace scenepose
