// scenepose.v1.Admin: ReloadBundle on a running server. Off unless the server has an admin
// token (or was started with --admin-insecure-loopback on a loopback address): a disabled
// Admin answers PERMISSION_DENIED. The load runs on a thread of its own (seconds for a large
// bundle) so no gRPC thread waits on it; one reload at a time (ABORTED while another runs).
// On shutdown a running reload is abandoned: its call is answered UNAVAILABLE at once and the
// load's result is dropped.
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
  /// Loads `dir` ("" = the server's own folder) and swaps it in, or says why not
  /// (PERMISSION_DENIED for a folder outside the models root).
  using Reload =
      std::function<absl::StatusOr<::scenepose::v1::ReloadBundleResponse>(const std::string& dir)>;
  /// `enabled` false: every call is PERMISSION_DENIED. `token` empty: no token is asked for
  /// (only with enabled on loopback).
  AdminService(const PerceptionService* perception, bool enabled, std::string token, Reload reload);
  ~AdminService() override;  ///< Waits for a reload still running.

  grpc::ServerUnaryReactor* ReloadBundle(grpc::CallbackServerContext* ctx,
                                         const ::scenepose::v1::ReloadBundleRequest* request,
                                         ::scenepose::v1::ReloadBundleResponse* response) override;

  /// Answers a running reload UNAVAILABLE now (its result will be dropped) and refuses new
  /// ones; true when a load was still running.
  bool Abandon();
  bool busy() const;

 private:
  const PerceptionService* perception_;
  const bool enabled_;
  const std::string token_;
  const Reload reload_;
  mutable std::mutex mu_;
  bool busy_ = false, abandoned_ = false;
  grpc::ServerUnaryReactor* running_ = nullptr;  // the reload's call, until it is answered
  std::thread worker_;
};

}  // namespace scenepose
