#include "admin_service.h"

#include <spdlog/spdlog.h>

#include "convert.h"
#include "error_details.h"

namespace scenepose {

namespace v1 = ::scenepose::v1;

AdminService::AdminService(const PerceptionService* perception, std::string token, Reload reload)
    : perception_(perception), token_(std::move(token)), reload_(std::move(reload)) {}

AdminService::~AdminService() {
  std::thread last;
  {
    std::lock_guard<std::mutex> lock(mu_);
    last = std::move(worker_);
  }
  if (last.joinable()) last.join();  // outside the lock: the reload takes it when it ends
}

grpc::ServerUnaryReactor* AdminService::ReloadBundle(grpc::CallbackServerContext* ctx,
                                                     const v1::ReloadBundleRequest* request,
                                                     v1::ReloadBundleResponse* response) {
  grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
  if (grpc::Status auth = perception_->Authenticate(ctx, token_); !auth.ok()) {
    perception_->metrics().Answered("ReloadBundle", auth.error_code());
    reactor->Finish(auth);
    return reactor;
  }
  std::lock_guard<std::mutex> lock(mu_);
  if (busy_) {
    perception_->metrics().Answered("ReloadBundle", grpc::StatusCode::ABORTED);
    reactor->Finish(RichStatus(grpc::StatusCode::ABORTED, "a bundle reload is already running; retry when it is done",
                               {"RELOAD_RUNNING", {}, 1000.0, ""}));
    return reactor;
  }
  busy_ = true;
  if (worker_.joinable()) worker_.join();  // the previous reload, already finished
  worker_ = std::thread([this, dir = request->models_dir(), reactor, response] {
    spdlog::info("Admin.ReloadBundle: loading {}", dir.empty() ? "the server's bundle folder" : dir);
    auto result = reload_(dir);
    grpc::Status status = grpc::Status::OK;
    if (result.ok()) {
      *response = *result;
    } else {
      spdlog::error("Admin.ReloadBundle refused, still serving the previous bundle: {}", result.status().ToString());
      const auto code = static_cast<grpc::StatusCode>(static_cast<int>(result.status().code()));
      status = RichStatus(code, std::string(result.status().message()), {"BUNDLE_REFUSED", {{"models_dir", dir}}, -1, ""});
    }
    {
      std::lock_guard<std::mutex> done(mu_);
      busy_ = false;
    }
    perception_->metrics().Answered("ReloadBundle", status.error_code());
    reactor->Finish(status);
  });
  return reactor;
}

}  // namespace scenepose
