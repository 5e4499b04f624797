// scenepose.v1.Admin: ReloadBundle on a running server. The load runs on a thread of its own
// (seconds for a large bundle) so no gRPC thread waits on it; one reload at a time (ABORTED
// while another runs). Authenticated like Perception, with its own token when one is given.
#pragma once

#include <functional>
#include <mutex>
#include <string>
#include <thread>

#include "absl/status/statusor.h"
#include "perception_service.h"
#include "scenepose/v1/perception.grpc.pb.h"

namespace scenepose {

class AdminService final : public ::scenepose::v1::Admin::CallbackService {
 public:
  /// Loads `dir` ("" = the server's own folder) and swaps it in, or says why not.
  using Reload = std::function<absl::StatusOr<::scenepose::v1::ReloadBundleResponse>(const std::string& dir)>;
  AdminService(const PerceptionService* perception, std::string token, Reload reload);
  ~AdminService() override;  ///< Waits for a reload still running.

  grpc::ServerUnaryReactor* ReloadBundle(grpc::CallbackServerContext* ctx,
                                         const ::scenepose::v1::ReloadBundleRequest* request,
                                         ::scenepose::v1::ReloadBundleResponse* response) override;

 private:
  const PerceptionService* perception_;
  const std::string token_;
  const Reload reload_;
  std::mutex mu_;
  bool busy_ = false;
  std::thread worker_;
};

}  // namespace scenepose
