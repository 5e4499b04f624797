// Structured error details (the gRPC rich error model): every error the server sends carries
// a google.rpc.Status in the "grpc-status-details-bin" trailer with an ErrorInfo (a stable
// reason in domain "scenepose.v1" plus the request id, frame id and stage), a RetryInfo when
// waiting and retrying can succeed (queue full, not loaded yet), and a BadRequest naming the
// part of the request that was wrong for INVALID_ARGUMENT. The message stays the plain text.
#pragma once

#include <grpcpp/support/status.h>

#include <map>
#include <string>

#include "absl/status/status.h"

namespace scenepose {

inline constexpr char kErrorDomain[] = "scenepose.v1";

struct ErrorDetails {
  std::string reason;                           ///< UPPER_SNAKE, e.g. QUEUE_FULL, INVALID_FRAME
  std::map<std::string, std::string> metadata;  ///< request_id, frame_id, stage, ...
  double retry_after_ms = -1;                   ///< >= 0: a RetryInfo with this delay
  std::string field;                            ///< non-empty: a BadRequest field violation
};

/// "OK", "INVALID_ARGUMENT", ... for a gRPC status code; "SKIPPED" for -1 (a stream frame
/// replaced by a newer one); "UNKNOWN" otherwise.
const char* CodeName(int code);

/// A status whose error_details() holds the serialised google.rpc.Status.
grpc::Status RichStatus(grpc::StatusCode code,
                        const std::string& message,
                        const ErrorDetails& details);

/// The single absl -> gRPC mapping: every status the server answers with crosses here (the
/// codes are numerically identical).
grpc::StatusCode ToGrpcCode(absl::StatusCode code);
grpc::Status ToGrpcStatus(const absl::Status& status);
/// `status` (not OK) with its message and `details`.
grpc::Status ToGrpcStatus(const absl::Status& status, const ErrorDetails& details);

/// Reads the details back (the client side and the tests); false when the status has none or
/// they do not parse.
bool ParseErrorDetails(const grpc::Status& status, ErrorDetails* out);

}  // namespace scenepose
