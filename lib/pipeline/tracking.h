// Tracking for streams (issue 15): a detection verified in one frame seeds the next. A
// tracked frame refines every track's last pose by projective point-to-plane ICP on the new
// depth image, keeps it when the acceptance test (Papazov's, as ObjRecRANSAC uses) still
// holds, and verifies the refined poses (issue 7's verifier, calibrated scores). A full
// detection (Pipeline::Run) runs on the first frame, every `full_every` frames, and whenever
// a track is lost (fails acceptance or verification) or a new region appears (more of the
// frame above the support is explained by no track than at the last full detection); its
// detections take over the ids of the tracks they continue (same object, position within
// `same_track_m`).
// A tracked frame runs the pipeline's own stage driver (pipeline/driver.h) with the tracks as
// its recognition: preprocessed as the pipeline prepares its frames (workspace, support
// plane), verified and labelled as the pipeline ends its runs.
// One Tracker per stream; Step is not thread-safe (a stream runs its frames in order).
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "absl/status/statusor.h"
#include "pipeline/pipeline.h"
#include "registration/acceptance.h"

namespace scenepose {

struct TrackingOptions {
  /// A full detection every this many frames (1 = every frame, no tracked frames), >= 1.
  int full_every = 10;
  int icp_iterations = 15;  ///< ICP steps per track and frame, >= 1
  /// Points of each object's verification model used by ICP and acceptance (an even
  /// subsample), >= 50.
  int max_model_points = 1500;
  AcceptanceOptions acceptance;  ///< a track is kept while its refined pose passes
  /// A full detection continues the nearest track of its object within this, metres, > 0
  /// (by position only: a symmetric object's detections may differ by its symmetry).
  double same_track_m = 0.03;
  /// A new region: a full detection as soon as the pixels with depth above the support plane
  /// (all pixels with depth when there is none) that no track explains outnumber those of
  /// the last full detection by this many (full-resolution pixels; counted on every
  /// `region_stride`-th pixel of every `region_stride`-th row); 0 = no such trigger, >= 0.
  int new_region_pixels = 1500;
  int region_stride = 4;                ///< >= 1
  double explained_tolerance_m = 0.02;  ///< a track explains a pixel within this depth, > 0

  absl::Status Validate() const;
};

struct TrackedResult {
  PipelineResult result;        ///< detections carry track_id
  bool full_detection = false;  ///< this frame ran the pipeline (else it was tracked)
  /// Tracks this frame lost (dropped before the full detection that replaced them).
  int lost = 0;
  /// The full detection ran because a new region appeared (its tracks all still fit).
  bool new_region = false;
  /// Full-resolution pixels above the support that no detection of this frame explains.
  int unexplained_pixels = 0;
};

class Tracker {
 public:
  explicit Tracker(TrackingOptions options = {});

  /// The next frame of the stream. Errors are the pipeline's (INVALID_ARGUMENT for bad
  /// frames or options, ...); after an error the tracks are kept for the next frame.
  absl::StatusOr<TrackedResult> Step(const Pipeline& pipeline,
                                     const Frame& frame,
                                     const PipelineRequest& request);

  struct Track {
    uint64_t id = 0;
    int object_id = 0;
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  };
  const std::vector<Track>& tracks() const { return tracks_; }

 private:
  friend class TrackPrior;
  /// The track's pose refined on `view`'s frame when it still passes the acceptance test
  /// (and then, with `described`, its detection there).
  std::optional<Eigen::Isometry3d> Follow(const SceneView& view,
                                          const ModelBundle& bundle,
                                          const Track& t,
                                          Detection* described) const;
  absl::StatusOr<TrackedResult> Full(const Pipeline& pipeline,
                                     const Frame& frame,
                                     const PipelineRequest& request,
                                     int lost,
                                     bool new_region);
  /// Full-resolution pixels (estimated from the strided grid) with depth above the support
  /// plane that none of `detections` explains.
  absl::StatusOr<int> Unexplained(const ModelBundle& bundle,
                                  const RunTail& tail,
                                  const Frame& frame,
                                  const std::vector<Detection>& detections) const;
  TrackingOptions options_;
  std::vector<Track> tracks_;
  uint64_t next_id_ = 1;
  int since_full_ = 0;
  int unexplained_at_full_ = 0;
  bool started_ = false;
};

}  // namespace scenepose
