#include "scenepose_client.h"

#include <algorithm>
#include <chrono>
#include <fstream>
#include <iterator>
#include <thread>

#include "grpc/health/v1/health.grpc.pb.h"

namespace scenepose {

namespace {

absl::StatusOr<std::string> ReadFile(const std::string& path, const char* what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::InvalidArgumentError(std::string(what) + ": cannot read " + path);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

}  // namespace

absl::StatusOr<std::unique_ptr<Client>> Client::Connect(const ClientOptions& o) {
  if (o.server.empty()) return absl::InvalidArgumentError("no server address");
  if (o.deadline_ms <= 0) return absl::InvalidArgumentError("deadline must be > 0 ms");
  if (o.retries < 0 || o.backoff_ms < 0)
    return absl::InvalidArgumentError("retries and back-off must be >= 0");
  if (o.tls_cert_file.empty() != o.tls_key_file.empty())
    return absl::InvalidArgumentError("a client certificate and its key go together");
  if (!o.tls_cert_file.empty() && o.tls_ca_file.empty())
    return absl::InvalidArgumentError(
        "a client certificate (mutual TLS) needs the server's CA (TLS)");
  std::unique_ptr<Client> c(new Client(o));
  if (!o.token_file.empty()) {
    auto t = ReadFile(o.token_file, "token");
    if (!t.ok()) return t.status();
    c->options_.token = *t;
  }
  while (!c->options_.token.empty() &&
         std::isspace(static_cast<unsigned char>(c->options_.token.back())))
    c->options_.token.pop_back();
  if (!o.token_file.empty() && c->options_.token.empty())
    return absl::InvalidArgumentError("token file is empty");

  std::shared_ptr<grpc::ChannelCredentials> creds = grpc::InsecureChannelCredentials();
  grpc::ChannelArguments args;
  if (!o.tls_ca_file.empty()) {
    grpc::SslCredentialsOptions ssl;
    auto ca = ReadFile(o.tls_ca_file, "TLS CA");
    if (!ca.ok()) return ca.status();
    ssl.pem_root_certs = *ca;
    if (!o.tls_cert_file.empty()) {
      auto cert = ReadFile(o.tls_cert_file, "TLS certificate");
      if (!cert.ok()) return cert.status();
      auto key = ReadFile(o.tls_key_file, "TLS key");
      if (!key.ok()) return key.status();
      ssl.pem_cert_chain = *cert;
      ssl.pem_private_key = *key;
    }
    creds = grpc::SslCredentials(ssl);
    if (!o.tls_server_name.empty()) args.SetSslTargetNameOverride(o.tls_server_name);
  }
  args.SetMaxReceiveMessageSize(o.max_message_mb << 20);
  args.SetMaxSendMessageSize(o.max_message_mb << 20);
  std::string target = o.server;
  if (target.find(',') != std::string::npos && target.find(":///") == std::string::npos &&
      target.rfind("ipv4:", 0) != 0 && target.rfind("ipv6:", 0) != 0) {
    target = (target.find('[') != std::string::npos ? "ipv6:" : "ipv4:") + target;
  }
  if (target != o.server || target.find(":///") != std::string::npos) {
    args.SetServiceConfigJSON(R"({"loadBalancingConfig": [{"round_robin": {}}]})");
  }
  c->channel_ = grpc::CreateCustomChannel(target, creds, args);
  c->perception_ = v1::Perception::NewStub(c->channel_);
  c->admin_ = v1::Admin::NewStub(c->channel_);
  return c;
}

void Client::Prepare(grpc::ClientContext* ctx, int deadline_ms) const {
  ctx->set_deadline(
      std::chrono::system_clock::now() +
      std::chrono::milliseconds(deadline_ms >= 0 ? deadline_ms : options_.deadline_ms));
  if (!options_.token.empty()) ctx->AddMetadata("authorization", "Bearer " + options_.token);
  if (!options_.request_id.empty()) ctx->AddMetadata("x-request-id", options_.request_id);
}

template <typename Call>
grpc::Status Client::WithRetries(Call call) {
  int wait_ms = options_.backoff_ms;
  for (int attempt = 1;; ++attempt) {
    grpc::ClientContext ctx;
    Prepare(&ctx);
    const grpc::Status s = call(&ctx);
    last_attempts_ = attempt;
    if (s.error_code() != grpc::StatusCode::UNAVAILABLE || attempt > options_.retries) return s;
    std::this_thread::sleep_for(std::chrono::milliseconds(wait_ms));
    wait_ms = std::min(2 * wait_ms, 2000);
  }
}

grpc::Status Client::Health(const std::string& service, bool* serving) {
  auto stub = grpc::health::v1::Health::NewStub(channel_);
  grpc::health::v1::HealthCheckRequest req;
  req.set_service(service);
  grpc::health::v1::HealthCheckResponse resp;
  const grpc::Status s =
      WithRetries([&](grpc::ClientContext* ctx) { return stub->Check(ctx, req, &resp); });
  *serving = s.ok() && resp.status() == grpc::health::v1::HealthCheckResponse::SERVING;
  return s;
}

grpc::Status Client::Estimate(const v1::EstimateRequest& request, v1::EstimateResponse* response) {
  return WithRetries([&](grpc::ClientContext* ctx) {
    response->Clear();
    return perception_->Estimate(ctx, request, response);
  });
}

grpc::Status Client::ListObjects(v1::ListObjectsResponse* response) {
  return WithRetries([&](grpc::ClientContext* ctx) {
    return perception_->ListObjects(ctx, v1::ListObjectsRequest(), response);
  });
}

std::string CheckChoices(const v1::ServerInfo& info,
                         const std::string& pipeline,
                         const std::string& registration,
                         const std::string& segmentation,
                         const std::string& recognizer) {
  if (info.pipeline_vocabulary().empty()) return "";
  const std::string name = pipeline.empty() ? info.default_pipeline() : pipeline;
  const v1::PipelineVocabulary* v = nullptr;
  std::string names;
  for (const auto& p : info.pipeline_vocabulary()) {
    names += (names.empty() ? "" : ", ") + p.name();
    if (p.name() == name) v = &p;
  }
  if (v == nullptr) return "pipeline '" + name + "' is not one of the server's: " + names;
  auto check = [&](const char* what, const std::string& value,
                   const google::protobuf::RepeatedPtrField<std::string>& accepted) {
    if (value.empty() || std::find(accepted.begin(), accepted.end(), value) != accepted.end())
      return std::string();
    std::string list;
    for (const auto& a : accepted) list += (list.empty() ? "" : ", ") + a;
    return std::string(what) + " '" + value + "' is not one of pipeline " + name + "'s" +
           (list.empty() ? " (it takes none)" : ": " + list);
  };
  for (const std::string& bad : {check("registration", registration, v->registrations()),
                                 check("segmentation", segmentation, v->segmentations()),
                                 check("recognizer", recognizer, v->recognizers())}) {
    if (!bad.empty()) return bad;
  }
  return "";
}

grpc::Status Client::GetServerInfo(v1::ServerInfo* response) {
  return WithRetries([&](grpc::ClientContext* ctx) {
    return perception_->GetServerInfo(ctx, v1::GetServerInfoRequest(), response);
  });
}

grpc::Status Client::ReloadBundle(const std::string& models_dir,
                                  v1::ReloadBundleResponse* response) {
  v1::ReloadBundleRequest req;
  req.set_models_dir(models_dir);
  return WithRetries(
      [&](grpc::ClientContext* ctx) { return admin_->ReloadBundle(ctx, req, response); });
}

std::unique_ptr<Client::Stream> Client::OpenStream(int deadline_ms) {
  auto s = std::unique_ptr<Stream>(new Stream);
  if (deadline_ms > 0) {
    Prepare(&s->ctx_, deadline_ms);
  } else {
    if (!options_.token.empty()) s->ctx_.AddMetadata("authorization", "Bearer " + options_.token);
    if (!options_.request_id.empty()) s->ctx_.AddMetadata("x-request-id", options_.request_id);
  }
  s->rw_ = perception_->StreamEstimate(&s->ctx_);
  return s;
}

}  // namespace scenepose
