// What the client's frame-sending commands (estimate, view) share: where the frames come
// from, how each becomes an EstimateRequest, the JSON of an answer, and what an overlay of it
// shows.
#pragma once

#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/detection.h"
#include "eval/model_points.h"
#include "eval/overlay.h"
#include "eval/pose_metric.h"
#include "frame_source.h"
#include "scenepose/v1/perception.pb.h"

namespace CLI {
class App;
}

namespace scenepose {

struct EstimateFlags {
  std::string dataset, split, pcd, frames, depth, color, intrinsics = "525,525,319.5,239.5";
  double depth_scale = 0.001;
  int scene = -1, frame = -1;
  std::string csv, recognizer, registration, pipeline, segmentation,
      label = "estimate", color_encoding = "png", overlay, overlay_models;
  std::string verification, workspace = "none", environment;
  double support_margin = 0.0, support_max_height = 0.0;
  std::vector<std::string> targets;  ///< ID[:COUNT]
  bool json = false, labels = false, stream = false, newest_only = false, track = false,
       fuse = false;
  unsigned track_full_every = 0;
  std::vector<int> object_ids;
  float score_threshold = 0;
  unsigned max_instances = 0;
  uint64_t seed = 0;
};

/// --dataset / --split / --scene / --frame / --pcd / --frames / --depth / --color /
/// --depth-scale / --intrinsics.
void AddFrameOptions(CLI::App* app, EstimateFlags* f);
/// What the request asks for: objects, thresholds, seed, pipeline, registration,
/// segmentation, verification, workspace, targets, colour encoding.
void AddRequestOptions(CLI::App* app, EstimateFlags* f);

/// The frames the flags name; INVALID_ARGUMENT when they name none.
absl::StatusOr<FrameSource> OpenSource(const EstimateFlags& f);
absl::StatusOr<v1::EstimateRequest> BuildRequest(const Frame& frame, const EstimateFlags& f);
/// Frame i of the source and its encoded request.
absl::Status ReadRequest(const FrameSource& source,
                         size_t i,
                         const EstimateFlags& f,
                         SourceFrame* frame,
                         v1::EstimateRequest* request);

/// The models overlays are drawn and answers are matched with: --overlay-models, else the
/// dataset's models/ folder. Empty when there is neither, or (said on stderr, after `who`) when
/// they cannot be read: the frames are then shown and sent without evaluation.
std::map<int, EvalModel> LoadOverlayModels(const EstimateFlags& f,
                                           const FrameSource& source,
                                           const char* who);

/// One answer as JSON: frame ids, latency, the server's stage timings, each detection.
nlohmann::json FrameJson(const SourceFrame& sf,
                         const v1::EstimateResponse& resp,
                         double ms,
                         const std::optional<FrameMatch>& match);

/// The overlay of one answer: each detection with its id, name and score (correct / wrong
/// with ground truth, else plain) if its score is at least `min_score`, and the ground truth
/// nobody found.
std::vector<OverlayItem> OverlayItemsFor(const SourceFrame& sf,
                                         const std::vector<Detection>& dets,
                                         const std::optional<FrameMatch>& match,
                                         double min_score = 0.0);

class Client;  // scenepose_client.h

/// The flags' choices against what the server's pipeline takes (GetServerInfo, CheckChoices):
/// 0, or 2 after printing why they do not fit. A server that does not answer is not checked
/// here (the call that follows reports it).
int CheckWithServer(Client* client, const EstimateFlags& f);

}  // namespace scenepose
