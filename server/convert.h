// The one place where the wire format (scenepose.v1 protos) meets lib types, in both
// directions, and where absl::Status becomes grpc::Status.
#pragma once

#include <string>

#include <grpcpp/support/status.h>

#include "absl/status/statusor.h"
#include "core/frame.h"
#include "pipeline/pipeline.h"
#include "scenepose/v1/perception.pb.h"

namespace scenepose {

namespace pb = ::scenepose::v1;

/// Decodes and validates a wire frame: INVALID_ARGUMENT saying what is wrong and what was
/// expected (sizes, encodings, intrinsics, depth scale). Colour from another camera is
/// registered to the depth image here.
/// A frame (depth, or colour through its own intrinsics) above `max_pixels` (0 = no limit) is
/// refused from its intrinsics, before anything is decoded.
absl::StatusOr<Frame> FrameFromProto(const pb::Frame& frame, uint64_t max_pixels = 0);

/// Request options (not the frame).
absl::StatusOr<PipelineRequest> RequestFromProto(const pb::EstimateRequest& request);

/// Fills detections, labels and timings; frame id, timestamp and bundle id are set by the
/// caller.
void ResultToProto(const PipelineResult& result, bool with_labels, pb::EstimateResponse* out);

/// The client side: encodes a lib frame (depth as 16-bit PNG in millimetres or raw uint16,
/// colour as PNG, JPEG or raw RGB8).
struct FrameEncoding {
  bool depth_png = true;
  std::string color = "png";  ///< "png" | "jpeg" | "raw" | "none"
  int jpeg_quality = 90;
};
absl::Status FrameToProto(const Frame& frame, const FrameEncoding& enc, pb::Frame* out);

/// Reads a wire detection back into lib units.
Detection DetectionFromProto(const pb::Detection& d);

/// The single absl -> gRPC status mapping (codes are numerically identical).
grpc::Status ToGrpcStatus(const absl::Status& status);

}  // namespace scenepose
