// Frames and detections between the wire (scenepose.v1 protos) and lib types, both ways:
// what a client encodes and a server decodes. No pipeline types here, so a client links this
// without the perception library's pipelines (wire/pipeline_codec.h adds the request and result).
#pragma once

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "core/detection.h"
#include "core/frame.h"
#include "scenepose/v1/perception.pb.h"

namespace scenepose {

namespace pb = ::scenepose::v1;

/// Decodes and validates a wire frame: INVALID_ARGUMENT saying what is wrong and what was
/// expected (sizes, encodings, intrinsics, depth scale). Colour from another camera is
/// registered to the depth image here.
/// A frame (depth, or colour through its own intrinsics) above `max_pixels` (0 = no limit) is
/// refused from its intrinsics, before anything is decoded.
absl::StatusOr<Frame> FrameFromProto(const pb::Frame& frame, uint64_t max_pixels = 0);

/// The client side: encodes a lib frame (depth as 16-bit PNG in millimetres or raw uint16,
/// colour as PNG, JPEG or raw RGB8).
struct FrameEncoding {
  bool depth_png = true;
  std::string color = "png";  ///< "png" | "jpeg" | "raw" | "none"
  int jpeg_quality = 90;
};
absl::Status FrameToProto(const Frame& frame, const FrameEncoding& enc, pb::Frame* out);

/// The wire's RigidTransform as a rigid transform: INVALID_ARGUMENT naming `what` unless it
/// has 9 rotation values forming a rotation (orthonormal within 1e-4, det +1) and a
/// translation within `max_translation_m`.
absl::StatusOr<Eigen::Isometry3d> TransformFromProto(const pb::RigidTransform& t,
                                                     const std::string& what,
                                                     double max_translation_m = 1e4);
/// A rigid transform as the wire's RigidTransform (rotation row-major, metres).
void TransformToProto(const Eigen::Isometry3d& T, pb::RigidTransform* out);

/// Reads a wire detection back into lib units.
Detection DetectionFromProto(const pb::Detection& d);

/// Reads a wire label image back (object id per pixel); empty when the message carries none
/// or its bytes do not match its width x height.
LabelImage LabelsFromProto(const pb::LabelImage& labels);

}  // namespace scenepose
