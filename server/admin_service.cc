#include "admin_service.h"

#include <spdlog/spdlog.h>

#include "core/guard.h"
#include "wire/error_details.h"
#include "wire/pipeline_codec.h"

namespace scenepose {

AdminService::AdminService(const PerceptionService* perception,
                           bool enabled,
                           std::string token,
                           Reload reload)
    : perception_(perception),
      enabled_(enabled),
      token_(std::move(token)),
      reload_(std::move(reload)) {}

AdminService::~AdminService() {
  Abandon();
  std::thread last;
  {
    std::lock_guard<std::mutex> lock(mu_);
    last = std::move(worker_);
  }
  if (last.joinable()) last.join();  // outside the lock: the reload takes it when it ends
}

bool AdminService::busy() const {
  std::lock_guard<std::mutex> lock(mu_);
  return busy_;
}

bool AdminService::Abandon() {
  grpc::ServerUnaryReactor* call = nullptr;
  bool was_busy;
  {
    std::lock_guard<std::mutex> lock(mu_);
    abandoned_ = true;
    was_busy = busy_;
    std::swap(call, running_);
  }
  if (call != nullptr) {
    perception_->metrics().Answered("ReloadBundle", grpc::StatusCode::UNAVAILABLE);
    call->Finish(RichStatus(grpc::StatusCode::UNAVAILABLE,
                            "the server is shutting down; the bundle reload was abandoned",
                            {"SHUTTING_DOWN", {}, -1, ""}));
  }
  return was_busy;
}

grpc::ServerUnaryReactor* AdminService::ReloadBundle(grpc::CallbackServerContext* ctx,
                                                     const v1::ReloadBundleRequest* request,
                                                     v1::ReloadBundleResponse* response) {
  grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
  if (!enabled_) {
    perception_->metrics().Answered("ReloadBundle", grpc::StatusCode::PERMISSION_DENIED);
    reactor->Finish(RichStatus(
        grpc::StatusCode::PERMISSION_DENIED,
        "Admin is off on this server: start it with --admin-token-file (or --auth-token-file), "
        "or with --admin-insecure-loopback when it listens on loopback only",
        {"ADMIN_DISABLED", {}, -1, ""}));
    return reactor;
  }
  if (grpc::Status auth = perception_->Authenticate(ctx, token_); !auth.ok()) {
    perception_->metrics().Answered("ReloadBundle", auth.error_code());
    reactor->Finish(auth);
    return reactor;
  }
  std::lock_guard<std::mutex> lock(mu_);
  if (busy_ || abandoned_) {
    const bool down = abandoned_;
    perception_->metrics().Answered(
        "ReloadBundle", down ? grpc::StatusCode::UNAVAILABLE : grpc::StatusCode::ABORTED);
    reactor->Finish(down ? RichStatus(grpc::StatusCode::UNAVAILABLE, "the server is shutting down",
                                      {"SHUTTING_DOWN", {}, -1, ""})
                         : RichStatus(grpc::StatusCode::ABORTED,
                                      "a bundle reload is already running; retry when it is done",
                                      {"RELOAD_RUNNING", {}, 1000.0, ""}));
    return reactor;
  }
  busy_ = true;
  running_ = reactor;
  if (worker_.joinable()) worker_.join();  // the previous reload, already finished
  worker_ = std::thread([this, dir = request->models_dir(), response] {
    spdlog::info("Admin.ReloadBundle: loading {}",
                 dir.empty() ? "the server's bundle folder" : dir);
    auto result = Guarded("Admin.ReloadBundle", [&] { return reload_(dir); });
    grpc::Status status = grpc::Status::OK;
    if (!result.ok()) {
      spdlog::error("Admin.ReloadBundle refused, still serving the previous bundle: {}",
                    result.status().ToString());
      if (result.status().code() == absl::StatusCode::kInternal)
        perception_->metrics().Exception("ReloadBundle");
      const char* reason = result.status().code() == absl::StatusCode::kPermissionDenied
                               ? "OUTSIDE_MODELS_ROOT"
                               : "BUNDLE_REFUSED";
      status = ToGrpcStatus(result.status(), {reason, {{"models_dir", dir}}, -1, ""});
    }
    grpc::ServerUnaryReactor* call = nullptr;
    {
      std::lock_guard<std::mutex> done(mu_);
      busy_ = false;
      std::swap(call, running_);  // null when shutdown answered it already
      if (call != nullptr && result.ok()) *response = *result;
    }
    if (call == nullptr) {
      spdlog::info(
          "Admin.ReloadBundle: finished after the server began shutting down; result dropped");
      return;
    }
    perception_->metrics().Answered("ReloadBundle", status.error_code());
    call->Finish(status);
  });
  return reactor;
}

}  // namespace scenepose
