// scenepose_client: the C++ client library of the Perception service, which scenepose-client
// is built on. Connect once, then call; every call carries a deadline and, when configured,
// the bearer token; unary calls are retried on UNAVAILABLE (server starting, restarting or a
// replica gone) with exponential back-off. Nothing else is retried: RESOURCE_EXHAUSTED and
// DEADLINE_EXCEEDED are the server's answer under load and go back to the caller.
#pragma once

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "scenepose/v1/perception.grpc.pb.h"

namespace scenepose {

struct ClientOptions {
  /// HOST:PORT; several as HOST:PORT,HOST:PORT, or a gRPC target such as dns:///NAME:PORT
  /// (both balance round-robin over every address).
  std::string server = "127.0.0.1:50051";
  int deadline_ms = 30000;  ///< per attempt, > 0
  int max_message_mb = 64;
  int retries = 2;       ///< further attempts after UNAVAILABLE, >= 0
  int backoff_ms = 100;  ///< wait before the first retry; doubles, at most 2 s
  /// TLS: the CA that signed the server's certificate (PEM file). Empty: plaintext.
  std::string tls_ca_file;
  /// Mutual TLS: this client's certificate and key (PEM files).
  std::string tls_cert_file, tls_key_file;
  /// Name the server's certificate must carry, when not the host of `server`.
  std::string tls_server_name;
  std::string token;       ///< bearer token ("authorization: Bearer ...")
  std::string token_file;  ///< or read it from here (trailing newline dropped)
  std::string request_id;  ///< sent as x-request-id when set
};

/// The request's choices against what the server's pipeline `pipeline` ("" = the server's
/// default) takes (ServerInfo.pipeline_vocabulary, as each pipeline's plug-in declares it): ""
/// when they fit, else a message naming the accepted values. "" = the pipeline's default is
/// always accepted. A server that lists no vocabulary is not checked (it refuses bad names
/// itself).
std::string CheckChoices(const v1::ServerInfo& info,
                         const std::string& pipeline,
                         const std::string& registration,
                         const std::string& segmentation,
                         const std::string& recognizer);

class Client {
 public:
  /// Reads the certificate and token files and makes the channel (no call yet).
  /// INVALID_ARGUMENT for bad options or unreadable files.
  static absl::StatusOr<std::unique_ptr<Client>> Connect(const ClientOptions& options);

  /// grpc.health.v1 Check of `service` ("" = the whole server).
  grpc::Status Health(const std::string& service, bool* serving);
  grpc::Status Estimate(const v1::EstimateRequest& request, v1::EstimateResponse* response);
  grpc::Status ListObjects(v1::ListObjectsResponse* response);
  grpc::Status GetServerInfo(v1::ServerInfo* response);
  grpc::Status ReloadBundle(const std::string& models_dir, v1::ReloadBundleResponse* response);
  /// Attempts the last unary call made (1 = no retry).
  int last_attempts() const { return last_attempts_; }

  /// One StreamEstimate call. Write and Read may run on two threads at once; answers come in
  /// the order of the writes. Not retried.
  class Stream {
   public:
    bool Write(const v1::EstimateRequest& request) { return rw_->Write(request); }
    bool Read(v1::EstimateResponse* response) { return rw_->Read(response); }
    bool WritesDone() { return rw_->WritesDone(); }
    grpc::Status Finish() { return rw_->Finish(); }
    void Cancel() { ctx_.TryCancel(); }

   private:
    friend class Client;
    grpc::ClientContext ctx_;
    std::unique_ptr<grpc::ClientReaderWriter<v1::EstimateRequest, v1::EstimateResponse>> rw_;
  };
  /// deadline_ms 0: the stream has no deadline (a camera stream runs until closed).
  std::unique_ptr<Stream> OpenStream(int deadline_ms = 0);

  /// Deadline (options' unless given), token and request id on a context, for callers that
  /// use the stub directly (the load generator's asynchronous calls).
  void Prepare(grpc::ClientContext* ctx, int deadline_ms = -1) const;
  v1::Perception::Stub& stub() { return *perception_; }
  const ClientOptions& options() const { return options_; }

 private:
  explicit Client(ClientOptions options) : options_(std::move(options)) {}
  template <typename Call>
  grpc::Status WithRetries(Call call);

  ClientOptions options_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Perception::Stub> perception_;
  std::unique_ptr<v1::Admin::Stub> admin_;
  int last_attempts_ = 0;
};

}  // namespace scenepose
