// Multi-view fusion for streams (issue 28): frames that carry their camera's pose in the
// world (Frame::camera_to_world, from the robot's kinematics) build one scene of object
// instances in the world frame.
//
// Each frame's candidates (PipelineResult::candidates, after verification, with their
// calibrated probabilities; the kept ones and the ones verification kept back) are moved into
// the world and associated with the scene's instances by object and position. An instance
// combines the probabilities of the views that proposed it (independent evidence on a common
// prior, in log-odds), and its pose is refined by point-to-plane ICP on every view it is
// seen in at once. A view removes an instance when it shows free space where the instance's
// surface would be (depth measured beyond it where nothing occludes it). The views are kept,
// their depth subsampled, so that a new instance is checked against every earlier view too.
// One SceneFusion per stream; Step is not thread-safe (a stream runs its frames in order).
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/frame.h"
#include "pipeline/pipeline.h"
#include "verification/calibration.h"

namespace scenepose {

class ModelBundle;

/// The fused probability's default model: fitted (scenepose-eval --fuse --fuse-fit) on 20
/// rendered clutter-preset sequences of 8 views (seed 2803, arcs, the desk objects' bundle with
/// ppf and global verification; 3,093 fused instances, 341 correct). Its inputs are the views'
/// calibrated probabilities and geometric shares, not the bundle's own features.
LogisticModel DefaultFusionCalibration();

struct FusionOptions {
  /// A candidate continues an instance of its object whose position is within this, metres
  /// (by position only: a symmetric object's candidates may differ by its symmetry), > 0.
  double associate_m = 0.03;
  /// Candidates below this probability neither start instances nor support them, [0, 1).
  double min_candidate_probability = 0.05;
  /// Without a calibration: the probability an instance has before any view; the views'
  /// probabilities combine as independent evidence on this prior, logit P = sum_v logit p_v
  /// - (n - 1) logit prior, with each p_v clamped to [0.01, 0.99]. (0, 1).
  double prior = 0.5;
  /// The fused probability from FusionFeatureNames() (logistic regression fitted on
  /// multi-view sequences, scenepose-eval --fuse --fuse-fit); unset: the rule above. The
  /// default: DefaultFusionCalibration().
  std::optional<LogisticModel> calibration = DefaultFusionCalibration();
  /// Interpenetration: an instance's points inside a more probable instance's box (its
  /// model's extent shrunk by this on every side), metres, >= 0.
  double inside_margin_m = 0.005;
  /// Views kept (depth subsampled by view_stride), >= 1; a frame beyond this is answered
  /// RESOURCE_EXHAUSTED until the scene is reset.
  int max_views = 64;
  /// Instances kept, >= 1; a frame that would start more is answered RESOURCE_EXHAUSTED.
  int max_instances = 256;
  /// Every view_stride-th pixel of every view_stride-th row of a view is kept, >= 1.
  int view_stride = 4;
  /// Points of each object's verification model used for evidence and refinement (an even
  /// subsample), >= 50.
  int model_points = 600;
  /// A model point is seen in a view when it projects into the image, faces the camera and
  /// has depth there. It agrees within agree_m of the measured depth, is occluded when the
  /// measurement lies more than agree_m in front, and sees free space when the measurement
  /// lies more than free_space_m behind it. Metres, > 0.
  double agree_m = 0.01;
  double free_space_m = 0.02;
  /// A view removes an instance when at least min_seen_points of its points are seen there
  /// and at least free_space_fraction of those see free space, (0, 1].
  double free_space_fraction = 0.3;
  int min_seen_points = 40;
  /// Joint point-to-plane ICP over the views an instance is seen in, steps per frame, >= 0
  /// (0: an instance keeps the pose of its most probable candidate). A refinement that moves
  /// an instance more than associate_m / 2 from that candidate's pose is not taken (it slid
  /// onto something else).
  int refine_iterations = 5;
  /// Kinematic chains are not exact: each new view's reported camera pose is first corrected
  /// by point-to-plane ICP of its depth against the scene's instances of probability >= 0.5
  /// (correspondences within camera_match_m, camera_iterations steps; taken when at least
  /// camera_min_points correspond on two instances or more and the correction stays within
  /// camera_max_m and camera_max_deg). The scene is then re-centred so that the mean
  /// correction over its views is the identity: the world stays the one the robot reports.
  /// camera_iterations 0: the reported poses are used as they are.
  /// A correction smaller than camera_min_m and camera_min_deg is not taken (the reported
  /// pose is as good as the alignment; taking it would only add the alignment's noise).
  int camera_iterations = 8;
  double camera_match_m = 0.03;
  double camera_min_m = 0.002, camera_min_deg = 0.2;
  /// ... nor one whose RMS point-to-plane residual is above this share of the reported
  /// pose's, (0, 1].
  double camera_min_gain = 0.7;
  int camera_min_points = 200;
  double camera_max_m = 0.05, camera_max_deg = 5.0;

  absl::Status Validate() const;
};

struct SceneInstance {
  uint64_t id = 0;  ///< stable while the stream's scene lives, > 0
  int object_id = 0;
  std::string object_name;
  Eigen::Isometry3d pose_in_world = Eigen::Isometry3d::Identity();  ///< object-to-world
  double probability = 0.0;  ///< combined over the views that proposed it
  /// The views (0-based frame indices of the scene) whose candidates support it.
  std::vector<int> views;
  /// Of the kept views: the ones it is seen in (enough points), and its worst free-space share.
  int seen_views = 0;
  double free_space_share = 0.0;
  /// The calibration's inputs, in FusionFeatureNames() order.
  std::vector<double> features;
};

/// The fused probability's features: sum_logit and max_logit (of the supporting views'
/// candidate probabilities), support_views, kept_views (supporting views whose verification
/// kept it), unsupported_views (seen, enough points, but proposing nothing there),
/// agree_share (mean over the views it is seen in of its points' share within agree_m),
/// free_share (largest free-space share), inside_share (of its points inside a more probable
/// instance of the scene).
const std::vector<std::string>& FusionFeatureNames();

/// Fits FusionOptions::calibration on fused instances of multi-view sequences (each sign
/// constrained to the evidence's direction). INVALID_ARGUMENT without samples.
absl::StatusOr<LogisticModel> FitFusionCalibration(const std::vector<CalibrationSample>& samples);
/// Reads a model FitFusionCalibration wrote (LogisticModel JSON); NOT_FOUND / INVALID_ARGUMENT.
absl::StatusOr<LogisticModel> ReadFusionCalibration(const std::string& path);

struct FusionStats {
  int views = 0;                       ///< kept, this one included
  int associated = 0;                  ///< this frame's candidates that continued an instance
  int started = 0;                     ///< instances this frame started
  int removed_free_space = 0;          ///< instances this frame removed on free-space evidence
  std::vector<SceneInstance> removed;  ///< those instances, as they were
  int merged = 0;                      ///< instances merged into another after refinement
  /// The correction of this view's reported camera pose (identity when none was taken), and
  /// whether one was.
  Eigen::Isometry3d camera_correction = Eigen::Isometry3d::Identity();
  bool camera_corrected = false;
  double ms = 0.0;  ///< the fusion's own time, this frame
};

class SceneFusion {
 public:
  explicit SceneFusion(FusionOptions options = {});

  /// Fuses one frame's result (its candidates; run the pipeline with keep_candidates).
  /// INVALID_ARGUMENT without frame.camera_to_world or for bad options, RESOURCE_EXHAUSTED
  /// when a cap is reached (the scene is then unchanged).
  absl::StatusOr<FusionStats> Step(const ModelBundle& bundle,
                                   const Frame& frame,
                                   const PipelineResult& result);
  /// Starts over (ResetScene): no views, no instances; ids keep increasing.
  void Reset();

  const std::vector<SceneInstance>& instances() const { return instances_; }
  int views() const { return static_cast<int>(views_.size()); }
  /// Kept view `v`'s camera pose as the scene now has it (corrected and re-centred).
  const Eigen::Isometry3d& camera_to_world(int v) const {
    return views_.at(static_cast<size_t>(v)).camera_to_world;
  }
  const FusionOptions& options() const { return options_; }

  /// A kept view: its depth at every view_stride-th pixel and the camera's pose.
  struct View {
    Intrinsics intrinsics;  ///< of the subsampled depth
    DepthImage depth;
    Eigen::Isometry3d camera_to_world = Eigen::Isometry3d::Identity();
  };
  /// How a view sees an object's points at a world pose (counts of model points).
  struct Evidence {
    int seen = 0, agree = 0, occluded = 0, free = 0;
  };
  static Evidence Observe(const View& view,
                          const OrientedPoints& model,
                          const Eigen::Isometry3d& object_to_world,
                          const FusionOptions& options);

 private:
  struct Entry {
    SceneInstance instance;
    std::vector<double> logits;  ///< per supporting view (parallel to instance.views)
    std::vector<uint8_t> kept;   ///< per supporting view: verification kept it
    double best_probability = 0.0;
    Eigen::Isometry3d seed = Eigen::Isometry3d::Identity();  ///< the most probable candidate's pose
    double agree_share = 0.0;
    int inside_points = 0;
  };
  /// The features and probability of every entry (inside_share against the more probable).
  void Score(const ModelBundle& bundle);
  struct ObjectModel {
    OrientedPoints points;  ///< thinned verification points
    Box3 extent;
    double diameter_m = 0.0;
  };
  const ObjectModel* Model(const ModelBundle& bundle, int object_id);
  /// Refines `e`'s pose on every kept view and recomputes its evidence; false when a view
  /// shows free space where it would be.
  bool RefineAndCheck(Entry* e, const OrientedPoints& model);
  /// `view`'s camera pose aligned to the established instances (FusionOptions::camera_*).
  bool AlignCamera(const ModelBundle& bundle, View* view);
  /// Moves every view and instance by the inverse of the views' mean correction.
  void Recentre();
  /// Associates the frame's candidates with `entries` (Step's copy of the scene), starting
  /// instances for the ones that continue none; RESOURCE_EXHAUSTED at max_instances.
  absl::Status Associate(const PipelineResult& result,
                         const Eigen::Isometry3d& camera_to_world,
                         int view_index,
                         std::vector<Entry>* entries,
                         std::vector<uint8_t>* touched,
                         FusionStats* stats) const;
  /// Refines the scene's instances, drops the ones the newest view shows free space at, and
  /// merges the ones refinement brought together.
  void RefineAndMerge(const ModelBundle& bundle,
                      const std::vector<uint8_t>& touched,
                      FusionStats* stats);
  std::vector<Eigen::Isometry3d> reported_;  ///< per kept view: the pose its frame reported
  FusionOptions options_;
  std::vector<View> views_;
  std::vector<Entry> entries_;
  std::vector<SceneInstance> instances_;
  std::map<int, ObjectModel> models_;
  const ModelBundle* models_of_ = nullptr;
  uint64_t next_id_ = 1;
};

}  // namespace scenepose
