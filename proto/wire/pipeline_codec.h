// The server's side of the wire: request options and results (proto/wire/frame_codec.h has
// the frames and detections), and where absl::Status becomes grpc::Status.
#pragma once

#include <grpcpp/support/status.h>

#include <string>

#include "absl/status/statusor.h"
#include "core/frame.h"
#include "pipeline/fusion.h"
#include "pipeline/pipeline.h"
#include "scenepose/v1/perception.pb.h"
#include "wire/error_details.h"
#include "wire/frame_codec.h"

namespace scenepose {

namespace pb = ::scenepose::v1;

/// Request options (not the frame).
absl::StatusOr<PipelineRequest> RequestFromProto(const pb::EstimateRequest& request);

/// Fills detections, labels and timings; frame id, timestamp and bundle id are set by the
/// caller.
void ResultToProto(const PipelineResult& result, bool with_labels, pb::EstimateResponse* out);

/// A fusing stream's scene: scene_instances and scene_views.
void SceneToProto(const SceneFusion& scene, pb::EstimateResponse* out);

/// What a request may name for each of the bundle's pipelines, as its plug-in declares it
/// (ServerInfo.pipeline_vocabulary; the wire carries no ground-truth segmentation).
void VocabularyToProto(const Pipeline& pipeline, pb::ServerInfo* out);

}  // namespace scenepose
