#include "wire/error_details.h"

#include <cmath>

#include "google/rpc/error_details.pb.h"
#include "google/rpc/status.pb.h"

namespace scenepose {

const char* CodeName(int code) {
  static const char* const kNames[] = {"OK",
                                       "CANCELLED",
                                       "UNKNOWN",
                                       "INVALID_ARGUMENT",
                                       "DEADLINE_EXCEEDED",
                                       "NOT_FOUND",
                                       "ALREADY_EXISTS",
                                       "PERMISSION_DENIED",
                                       "RESOURCE_EXHAUSTED",
                                       "FAILED_PRECONDITION",
                                       "ABORTED",
                                       "OUT_OF_RANGE",
                                       "UNIMPLEMENTED",
                                       "INTERNAL",
                                       "UNAVAILABLE",
                                       "DATA_LOSS",
                                       "UNAUTHENTICATED"};
  if (code == -1) return "SKIPPED";
  return code >= 0 && code < 17 ? kNames[code] : "UNKNOWN";
}

grpc::StatusCode ToGrpcCode(absl::StatusCode code) {
  return static_cast<grpc::StatusCode>(static_cast<int>(code));
}

grpc::Status ToGrpcStatus(const absl::Status& s) {
  if (s.ok()) return grpc::Status::OK;
  return grpc::Status(ToGrpcCode(s.code()), std::string(s.message()));
}

grpc::Status ToGrpcStatus(const absl::Status& s, const ErrorDetails& details) {
  return RichStatus(ToGrpcCode(s.code()), std::string(s.message()), details);
}

grpc::Status RichStatus(grpc::StatusCode code, const std::string& message, const ErrorDetails& d) {
  google::rpc::Status status;
  status.set_code(static_cast<int>(code));
  status.set_message(message);
  google::rpc::ErrorInfo info;
  info.set_reason(d.reason);
  info.set_domain(kErrorDomain);
  for (const auto& [k, v] : d.metadata) (*info.mutable_metadata())[k] = v;
  status.add_details()->PackFrom(info);
  if (d.retry_after_ms >= 0) {
    google::rpc::RetryInfo retry;
    const auto ns = static_cast<int64_t>(std::llround(d.retry_after_ms * 1e6));
    retry.mutable_retry_delay()->set_seconds(ns / 1000000000);
    retry.mutable_retry_delay()->set_nanos(static_cast<int32_t>(ns % 1000000000));
    status.add_details()->PackFrom(retry);
  }
  if (!d.field.empty()) {
    google::rpc::BadRequest bad;
    auto* v = bad.add_field_violations();
    v->set_field(d.field);
    v->set_description(message);
    status.add_details()->PackFrom(bad);
  }
  return grpc::Status(code, message, status.SerializeAsString());
}

bool ParseErrorDetails(const grpc::Status& s, ErrorDetails* out) {
  google::rpc::Status status;
  if (s.error_details().empty() || !status.ParseFromString(s.error_details())) return false;
  *out = ErrorDetails{};
  bool any = false;
  for (const auto& a : status.details()) {
    google::rpc::ErrorInfo info;
    google::rpc::RetryInfo retry;
    google::rpc::BadRequest bad;
    if (a.UnpackTo(&info)) {
      out->reason = info.reason();
      for (const auto& [k, v] : info.metadata()) out->metadata[k] = v;
      any = true;
    } else if (a.UnpackTo(&retry)) {
      out->retry_after_ms =
          retry.retry_delay().seconds() * 1e3 + retry.retry_delay().nanos() * 1e-6;
      any = true;
    } else if (a.UnpackTo(&bad) && bad.field_violations_size() > 0) {
      out->field = bad.field_violations(0).field();
      any = true;
    }
  }
  return any;
}

}  // namespace scenepose
