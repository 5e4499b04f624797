#include "estimate_flags.h"

#include <CLI/CLI.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "scenepose_client.h"
#include "wire/frame_codec.h"

namespace scenepose {

void AddFrameOptions(CLI::App* app, EstimateFlags* f) {
  app->add_option("--dataset", f->dataset, "BOP root (models/ + splits) or one split folder");
  app->add_option("--split", f->split, "split of a BOP root (default: test, or the only one)");
  app->add_option("--scene", f->scene, "only this scene id");
  app->add_option("--frame", f->frame, "only this image id");
  app->add_option("--pcd", f->pcd, "organised PCD frame (metres)");
  app->add_option(
      "--frames", f->frames,
      "a folder of frames in name order: organised PCDs, or depth/*.png with rgb/ (or color/) "
      "images of the same names");
  app->add_option("--depth", f->depth, "16-bit depth PNG");
  app->add_option("--color", f->color, "colour image registered to the depth");
  app->add_option("--depth-scale", f->depth_scale, "metres per depth unit")->capture_default_str();
  app->add_option("--intrinsics", f->intrinsics, "fx,fy,cx,cy for --pcd / --frames / --depth")
      ->capture_default_str();
}

void AddRequestOptions(CLI::App* app, EstimateFlags* f) {
  app->add_option("--object-ids", f->object_ids, "restrict to these object ids")->delimiter(',');
  app->add_option("--score-threshold", f->score_threshold, "drop detections below, [0, 1]");
  app->add_option("--max-instances", f->max_instances, "at most this many per object (0 = all)");
  app->add_option("--seed", f->seed, "seed of the randomized stages (0 = server default)");
  // The accepted values are the server's pipeline's (GetServerInfo; `scenepose-client info`
  // lists them): the client checks against them before it sends a frame.
  app->add_option("--recognizer", f->recognizer,
                  "one of the pipeline's recognisers (orr, ppf, union, pcl with the server's "
                  "--enable-pcl; default: the pipeline's)");
  app->add_option("--registration", f->registration,
                  "one of the pipeline's registrations (default: the pipeline's)");
  app->add_option("--pipeline", f->pipeline, "one of the server's pipelines (default: its own)");
  app->add_option("--segmentation", f->segmentation,
                  "one of the pipeline's segmentations (default: the pipeline's)");
  app->add_option("--color-encoding", f->color_encoding, "png | jpeg | raw | none")
      ->check(CLI::IsMember({"png", "jpeg", "raw", "none"}))
      ->capture_default_str();
  app->add_option("--environment", f->environment,
                  "hierarchical: the environment the robot is in (as trained); default: chosen "
                  "from the colours");
  app->add_option("--verification", f->verification,
                  "none (raw recogniser output) | local | global | pcl-go | pcl-papazov (default: "
                  "the bundle's, global)")
      ->check(CLI::IsMember({"", "none", "local", "global", "pcl-go", "pcl-papazov"}));
  app->add_option(
         "--workspace", f->workspace,
         "none | support: only what stands on the dominant support plane (default: the server's)")
      ->check(CLI::IsMember({"none", "support"}))
      ->capture_default_str();
  app->add_option("--support-margin", f->support_margin,
                  "support workspace: outline margin, m (0: server default)");
  app->add_option("--support-max-height", f->support_max_height,
                  "support workspace: highest point above it, m (0: default)");
  app->add_option("--targets", f->targets,
                  "which objects are present: ID or ID:COUNT, comma-separated (BOP's targets)")
      ->delimiter(',');
}

absl::StatusOr<FrameSource> OpenSource(const EstimateFlags& f) {
  if (!f.dataset.empty()) return FrameSource::FromDataset(f.dataset, f.split, f.scene, f.frame);
  if (!f.frames.empty()) {
    auto k = ParseIntrinsics(f.intrinsics, 640, 480);
    if (!k.ok()) return k.status();
    return FrameSource::FromFolder(f.frames, *k, f.depth_scale);
  }
  if (!f.pcd.empty()) {
    auto k = ParseIntrinsics(f.intrinsics, 640, 480);
    if (!k.ok()) return k.status();
    return FrameSource::FromPcd(f.pcd, *k);
  }
  if (!f.depth.empty()) {
    auto k = ParseIntrinsics(f.intrinsics, 1, 1);
    if (!k.ok()) return k.status();
    return FrameSource::FromImages(f.depth, f.color, *k, f.depth_scale);
  }
  return absl::InvalidArgumentError("no frames: give --dataset, --pcd, --frames or --depth");
}

absl::StatusOr<v1::EstimateRequest> BuildRequest(const Frame& frame, const EstimateFlags& f) {
  v1::EstimateRequest req;
  FrameEncoding enc;
  enc.color = f.color_encoding;
  if (auto s = FrameToProto(frame, enc, req.mutable_frame()); !s.ok()) return s;
  for (int id : f.object_ids) req.add_object_ids(id);
  req.set_score_threshold(f.score_threshold);
  req.set_max_instances_per_object(f.max_instances);
  req.set_return_label_image(f.labels);
  req.set_seed(f.seed);
  req.set_recognizer(f.recognizer);
  req.set_registration(f.registration);
  req.set_pipeline(f.pipeline);
  req.set_segmentation(f.segmentation);
  req.set_newest_only(f.newest_only);
  req.set_track(f.track);
  req.set_track_full_every(f.track_full_every);
  req.set_fuse(f.fuse);
  req.set_verification(f.verification);
  req.set_environment(f.environment);
  if (f.workspace == "support") {
    req.mutable_support_workspace()->set_enabled(true);
    req.mutable_support_workspace()->set_margin_m(f.support_margin);
    req.mutable_support_workspace()->set_max_height_m(f.support_max_height);
  }
  for (const std::string& t : f.targets) {
    const std::vector<std::string> parts = absl::StrSplit(t, ':');
    int id = 0, n = 0;
    if (parts.size() > 2 || !absl::SimpleAtoi(parts[0], &id) ||
        (parts.size() == 2 && !absl::SimpleAtoi(parts[1], &n)) || id <= 0 || n < 0) {
      return absl::InvalidArgumentError("--targets: expected ID or ID:COUNT, got '" + t + "'");
    }
    auto* target = req.add_targets();
    target->set_object_id(id);
    target->set_instances(static_cast<uint32_t>(n));
  }
  return req;
}

// Frame i of the source and its encoded request.
absl::Status ReadRequest(const FrameSource& source,
                         size_t i,
                         const EstimateFlags& f,
                         SourceFrame* frame,
                         v1::EstimateRequest* request) {
  auto sf = source.Get(i);
  if (!sf.ok()) return sf.status();
  auto req = BuildRequest(sf->frame, f);
  if (!req.ok()) return req.status();
  *frame = std::move(*sf);
  *request = std::move(*req);
  return absl::OkStatus();
}

nlohmann::json FrameJson(const SourceFrame& sf,
                         const v1::EstimateResponse& resp,
                         double ms,
                         const std::optional<FrameMatch>& match) {
  using nlohmann::json;
  json timings = json::object();
  for (const auto& t : resp.timings()) timings[t.stage()] = t.ms();
  json j = {{"scene_id", sf.scene_id},    {"im_id", sf.im_id},     {"frame_id", resp.frame_id()},
            {"latency_ms", ms},           {"timings_ms", timings}, {"tracked", resp.tracked()},
            {"detections", json::array()}};
  for (const auto& d : resp.detections()) {
    j["detections"].push_back(
        {{"object_id", d.object_id()},
         {"name", d.object_name()},
         {"score", d.score()},
         {"raw_score", d.raw_score()},
         {"R", std::vector<double>(d.rotation().begin(), d.rotation().end())},
         {"t_m", {d.translation_m().x(), d.translation_m().y(), d.translation_m().z()}},
         {"fit_error_m", d.fit_error_m()},
         {"inliers", d.inliers()},
         {"track_id", d.track_id()}});
  }
  if (match)
    j["eval"] = {{"tp", match->tp}, {"predictions", match->predictions}, {"gt", match->gt}};
  if (resp.scene_views() > 0) {
    j["scene_views"] = resp.scene_views();
    j["scene"] = json::array();
    for (const auto& s : resp.scene_instances()) {
      j["scene"].push_back(
          {{"id", s.id()},
           {"object_id", s.object_id()},
           {"name", s.object_name()},
           {"probability", s.probability()},
           {"R", std::vector<double>(s.pose_in_world().rotation().begin(),
                                     s.pose_in_world().rotation().end())},
           {"t_m",
            {s.pose_in_world().translation_m().x(), s.pose_in_world().translation_m().y(),
             s.pose_in_world().translation_m().z()}},
           {"views", std::vector<uint32_t>(s.views().begin(), s.views().end())}});
    }
  }
  return j;
}

std::map<int, EvalModel> LoadOverlayModels(const EstimateFlags& f,
                                           const FrameSource& source,
                                           const char* who) {
  const std::string dir = !f.overlay_models.empty() ? f.overlay_models : source.models_dir();
  if (dir.empty()) return {};
  auto m = LoadEvalModels(dir);
  if (!m.ok()) {
    std::fprintf(stderr, "%s: no evaluation, models %s unreadable: %s\n", who, dir.c_str(),
                 m.status().ToString().c_str());
    return {};
  }
  return *std::move(m);
}

std::vector<OverlayItem> OverlayItemsFor(const SourceFrame& sf,
                                         const std::vector<Detection>& dets,
                                         const std::optional<FrameMatch>& match,
                                         double min_score) {
  std::vector<OverlayItem> items;
  for (size_t k = 0; k < dets.size(); ++k) {
    if (dets[k].score < min_score) continue;
    char text[96];
    std::snprintf(text, sizeof text, "%d %s %.2f", dets[k].object_id, dets[k].object_name.c_str(),
                  dets[k].score);
    const OverlayItem::Kind kind = !match                      ? OverlayItem::Kind::kDetection
                                   : match->matched_gt[k] >= 0 ? OverlayItem::Kind::kCorrect
                                                               : OverlayItem::Kind::kWrong;
    items.push_back({dets[k].object_id, dets[k].pose, kind, text});
  }
  if (match) {
    std::vector<char> found(sf.gt.size(), 0);
    for (int g : match->matched_gt)
      if (g >= 0) found[g] = 1;
    for (size_t g = 0; g < sf.gt.size(); ++g)
      if (!found[g])
        items.push_back({sf.gt[g].object_id, sf.gt[g].pose, OverlayItem::Kind::kMissed, "missed"});
  }
  return items;
}

int CheckWithServer(Client* client, const EstimateFlags& f) {
  v1::ServerInfo info;
  if (!client->GetServerInfo(&info).ok()) return 0;
  const std::string bad =
      CheckChoices(info, f.pipeline, f.registration, f.segmentation, f.recognizer);
  if (bad.empty()) return 0;
  std::fprintf(stderr, "%s\n", bad.c_str());
  return 2;
}

}  // namespace scenepose
