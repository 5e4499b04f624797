#include "pipeline/tracking.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "core/timing.h"
#include "geometry/depth_cloud.h"
#include "geometry/support_plane.h"
#include "model/model_bundle.h"
#include "pipeline/driver.h"
#include "render/rasterizer.h"
#include "verification/verification_object.h"

namespace scenepose {

std::optional<Eigen::Isometry3d> Tracker::Follow(const SceneView& view,
                                                 const ModelBundle& bundle,
                                                 const Track& t,
                                                 Detection* described) const {
  auto it = bundle.verification_objects().find(t.object_id);
  if (it == bundle.verification_objects().end()) return std::nullopt;
  const OrientedPoints model = EvenSubsample(it->second->points, options_.max_model_points);
  const Eigen::Isometry3f T = view.Refine(model, t.pose.cast<float>(), options_.icp_iterations);
  if (!view.Evaluate(model, model.size(), T).Accepted(options_.acceptance)) return std::nullopt;
  if (described != nullptr) *described = view.Describe(t.object_id, it->second->name, model, T);
  return T.cast<double>();
}

// The tracks, each refined on the prepared frame, as the stage driver's recognition of a
// tracked frame; counts the tracks that no longer fit.
class TrackPrior final : public RecognizeStage {
 public:
  TrackPrior(const Tracker& tracker, const ModelBundle& bundle, int* lost)
      : tracker_(tracker), bundle_(bundle), lost_(lost) {}
  std::string name() const override { return ""; }
  std::string timing() const override { return "track"; }
  bool needs_points() const override { return false; }
  absl::StatusOr<Proposals> Recognize(const RecognizeInput& in) const override {
    const Frame& frame = *in.frame;
    // The pixels the pipeline's preprocessing leaves, or every pixel when it has none.
    const std::vector<uint8_t> all(in.scene != nullptr ? 0 : frame.depth.size(), 1);
    const SceneView view(frame.intrinsics, frame.depth,
                         in.scene != nullptr ? in.scene->explainable : all, nullptr,
                         tracker_.options_.acceptance.match_tolerance_m);
    const std::vector<int>& ids = in.request.object_ids;
    Proposals p;
    for (const Tracker::Track& t : tracker_.tracks_) {
      if (!ids.empty() && std::find(ids.begin(), ids.end(), t.object_id) == ids.end()) continue;
      // A track the bundle no longer has a model for (a reload between frames) is lost too.
      Detection d;
      if (!tracker_.Follow(view, bundle_, t, &d)) {
        ++*lost_;
        continue;
      }
      d.track_id = t.id;
      p.detections.push_back(std::move(d));
    }
    return p;
  }

 private:
  const Tracker& tracker_;
  const ModelBundle& bundle_;
  int* lost_;
};

absl::Status TrackingOptions::Validate() const {
  SP_RETURN_IF_ERROR(acceptance.Validate());
  if (full_every < 1) return absl::InvalidArgumentError("tracking: full_every must be >= 1");
  if (icp_iterations < 1)
    return absl::InvalidArgumentError("tracking: icp_iterations must be >= 1");
  if (max_model_points < 50)
    return absl::InvalidArgumentError("tracking: max_model_points must be >= 50");
  if (!(same_track_m > 0.0))
    return absl::InvalidArgumentError("tracking: same_track_m must be > 0");
  if (new_region_pixels < 0)
    return absl::InvalidArgumentError("tracking: new_region_pixels must be >= 0");
  if (region_stride < 1) return absl::InvalidArgumentError("tracking: region_stride must be >= 1");
  if (!(explained_tolerance_m > 0.0))
    return absl::InvalidArgumentError("tracking: explained_tolerance_m must be > 0");
  return absl::OkStatus();
}

Tracker::Tracker(TrackingOptions options) : options_(std::move(options)) {}

absl::StatusOr<int> Tracker::Unexplained(const ModelBundle& bundle,
                                         const RunTail& tail,
                                         const Frame& frame,
                                         const std::vector<Detection>& detections) const {
  if (options_.new_region_pixels == 0) return 0;
  // The strided grid as a small frame: pixel (x, y) is the full frame's (s x, s y).
  const int s = options_.region_stride;
  Intrinsics k;
  const DepthImage depth = SubsampleDepth(frame.depth, frame.intrinsics, s, &k);
  SP_ASSIGN_OR_RETURN(const OrganizedCloud cloud, BackProject(depth, k));
  SP_ASSIGN_OR_RETURN(const SupportPlaneResult plane,
                      FindSupportPlane(cloud.points, tail.support_plane));
  // One rendering of every detection: a pixel is explained when the nearest rendered surface
  // lies within the tolerance of its depth.
  std::vector<RenderObject> objects;
  for (const Detection& d : detections) {
    const BundleObject* o = bundle.Find(d.object_id);
    if (o == nullptr) return absl::NotFoundError(absl::StrCat("unknown object id ", d.object_id));
    objects.push_back(RenderObjectOf(*o, d.pose));
  }
  SP_ASSIGN_OR_RETURN(const RenderResult rendered, Render(objects, k));  // no objects: all empty
  const float tol = static_cast<float>(options_.explained_tolerance_m);
  int n = 0;
  for (int i : plane.kept) {
    if (!cloud.valid(i)) continue;
    const float zr = rendered.depth.data[i];
    n += !(zr > 0 && std::abs(zr - depth.data[i]) <= tol);
  }
  return n * s * s;
}

absl::StatusOr<TrackedResult> Tracker::Full(const Pipeline& pipeline,
                                            const Frame& frame,
                                            const PipelineRequest& request,
                                            int lost,
                                            bool new_region) {
  SP_ASSIGN_OR_RETURN(PipelineResult r, pipeline.Run(frame, request));
  // Where a track still fits this frame, a detection continuing it keeps the track's pose
  // when the two differ only in rotation (a symmetric or nearly symmetric object detected
  // in another of its equivalent poses): the pose a robot sees does not flip.
  const std::vector<uint8_t> all(frame.depth.size(), 1);
  const SceneView view(frame.intrinsics, frame.depth, all, nullptr,
                       options_.acceptance.match_tolerance_m);
  // Detections, best first, continue the nearest unclaimed track of their object.
  std::vector<Track> next;
  std::vector<bool> claimed(tracks_.size(), false);
  for (Detection& d : r.detections) {
    int best = -1;
    double best_m = options_.same_track_m;
    for (size_t k = 0; k < tracks_.size(); ++k) {
      if (claimed[k] || tracks_[k].object_id != d.object_id) continue;
      const double m = (tracks_[k].pose.translation() - d.pose.translation()).norm();
      if (m <= best_m) {
        best = static_cast<int>(k);
        best_m = m;
      }
    }
    if (best >= 0) {
      claimed[best] = true;
      if (auto followed = Follow(view, pipeline.bundle(), tracks_[best], nullptr);
          followed &&
          (followed->translation() - d.pose.translation()).norm() <= options_.same_track_m) {
        d.pose = *followed;
      }
    }
    d.track_id = best >= 0 ? tracks_[best].id : next_id_++;
    next.push_back({d.track_id, d.object_id, d.pose});
  }
  tracks_ = std::move(next);
  since_full_ = 0;
  TrackedResult out;
  const SteadyTime t = Now();
  SP_ASSIGN_OR_RETURN(out.unexplained_pixels,
                      Unexplained(pipeline.bundle(), pipeline.Find(request.pipeline)->stages().tail,
                                  frame, r.detections));
  if (options_.new_region_pixels > 0) r.timings.push_back({"regions", MsSince(t)});
  unexplained_at_full_ = out.unexplained_pixels;
  out.result = std::move(r);
  out.full_detection = true;
  out.lost = lost;
  out.new_region = new_region;
  return out;
}

absl::StatusOr<TrackedResult> Tracker::Step(const Pipeline& pipeline,
                                            const Frame& frame,
                                            const PipelineRequest& request) {
  SP_RETURN_IF_ERROR(options_.Validate());
  SP_RETURN_IF_ERROR(pipeline.Check(request).status());
  if (!started_ || tracks_.empty() || since_full_ + 1 >= options_.full_every) {
    SP_ASSIGN_OR_RETURN(TrackedResult r, Full(pipeline, frame, request, 0, false));
    started_ = true;
    return r;
  }
  SP_RETURN_IF_ERROR(frame.Validate());
  const ModelBundle& bundle = pipeline.bundle();
  // Tracked frames run as the pipeline's own do: its preprocessing, label tolerance and
  // support plane.
  const StageSettings settings = pipeline.Find(request.pipeline)->stages();
  int lost = 0;
  const TrackPrior prior(*this, bundle, &lost);
  StageRun run;
  run.pipeline = request.pipeline.empty() ? bundle.default_pipeline() : request.pipeline;
  run.registration = "track";
  run.stages = settings;
  run.reports_segment_stage = false;
  run.recognizer = &prior;
  StageDriver driver(bundle, run, frame, request);
  SP_RETURN_IF_ERROR(driver.Check());
  SP_RETURN_IF_ERROR(driver.Prepare());
  SP_RETURN_IF_ERROR(driver.Recognize());
  const size_t followed = driver.detections().size();
  SP_RETURN_IF_ERROR(driver.Verify());
  lost += static_cast<int>(followed - driver.detections().size());
  if (lost > 0)
    return Full(pipeline, frame, request, lost, false);  // a lost track: detect afresh now
  const SteadyTime tr = Now();
  SP_ASSIGN_OR_RETURN(const int unexplained,
                      Unexplained(bundle, settings.tail, frame, driver.detections()));
  if (options_.new_region_pixels > 0) {
    driver.result().timings.push_back({"regions", MsSince(tr)});
    // Something the tracks do not cover appeared (an object put down, one coming into view).
    if (unexplained > unexplained_at_full_ + options_.new_region_pixels)
      return Full(pipeline, frame, request, 0, true);
  }

  ++since_full_;
  std::vector<Track> next;
  for (const Detection& d : driver.detections()) next.push_back({d.track_id, d.object_id, d.pose});
  tracks_ = std::move(next);
  SP_RETURN_IF_ERROR(driver.Keep());
  TrackedResult r;
  r.result = std::move(driver.result());
  r.unexplained_pixels = unexplained;
  return r;
}

}  // namespace scenepose
