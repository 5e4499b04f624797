// The `textured` pipeline (Wu, Ranasinghe, Dissanayake, ICARCV 2014): support-plane mask ->
// SIFT inside it -> approximate nearest-neighbour matching to each object's 3-D SIFT model ->
// mean-shift clusters of each object's matches by camera-frame position -> SORSAC pose per
// cluster -> pose combination (merge one instance split over clusters, suppress physically
// overlapping hypotheses by inlier count). Models are SIFT keypoints lifted to 3-D in the
// object frame from registered RGB-D views, merged across views. OpenCV stays in the .cc.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/detection.h"
#include "core/frame.h"
#include "geometry/support_plane.h"
#include "geometry/support_workspace.h"
#include "textured/sorsac.h"

namespace scenepose {

/// OpenCV SIFT (Lowe's defaults, as the paper uses SIFT unmodified).
struct SiftOptions {
  int max_features = 0;  ///< 0 = all
  int octave_layers = 3;
  double contrast_threshold = 0.04;
  double edge_threshold = 10.0;
  double sigma = 1.6;
  /// Run SIFT on the mask's bounding box (plus a margin) instead of the whole image; the
  /// keypoints are those the mask admits either way. Faster, not in the paper.
  bool crop_to_mask = true;

  absl::Status Validate() const;
};

/// SIFT keypoints with their 3-D position (camera frame for scenes, object frame for models).
struct Features3d {
  static constexpr int kDim = 128;
  std::vector<Vec3f> points;
  std::vector<Eigen::Vector2f> pixels;  ///< keypoint position in the image (scenes)
  std::vector<float> descriptors;       ///< size() x 128, row-major
  size_t size() const { return points.size(); }
};

/// SIFT on the grey image where `mask` (width x height, may be empty = everywhere) is set;
/// keypoints without a depth measurement at their pixel are dropped. Needs colour.
absl::StatusOr<Features3d> ExtractFeatures3d(const Frame& frame,
                                             const std::vector<uint8_t>& mask,
                                             const SiftOptions& o);

struct MatchOptions {
  /// Lowe's ratio test: keep a match when nearest / second-nearest descriptor distance is
  /// below this; 1 = off (nearest neighbour only). The paper names none.
  double ratio = 0.8;
  /// The ratio test's second neighbour is the nearest one whose model point lies farther
  /// than this from the first's, metres: a model merged from many views holds the same
  /// physical keypoint several times, and those copies must not veto each other (Lowe's
  /// test against a copy of the same point rejects a correct match). 0 = plain second
  /// neighbour. >= 0.
  double ratio_distinct_m = 0.01;
  /// Neighbours fetched to find that second one, >= 2; when all are copies of the first
  /// point the match is kept.
  int ratio_neighbours = 8;
  int kd_trees = 4;  ///< FLANN randomised kd-trees per index, >= 1
  int checks = 32;   ///< FLANN leaves visited per query and per-object index, >= 1
  /// One FLANN index over every object's features instead of one per object (read when the
  /// model is built or loaded). A scene feature then meets only the objects among its
  /// `shared_neighbours` nearest model features overall, and the ratio test runs within each
  /// of those objects as before; a feature whose nearest copy in an object is farther than
  /// that is not a match to it. Not in the paper (which matches each object's model); faster.
  bool one_index = true;
  int shared_neighbours = 16;  ///< one_index: neighbours fetched per scene feature, in [2, 256]
  int shared_checks = 128;     ///< one_index: FLANN leaves visited per query, >= 1

  absl::Status Validate() const;
};

struct CombineOptions {
  /// Same object: hypothesis B joins A when at least this fraction of B's inliers agree with
  /// A's pose within 2 epsilon (one instance split over clusters). In (0, 1].
  double merge_agreement = 0.5;
  /// Two hypotheses overlap when more than this fraction of one's model points, at its pose,
  /// fall inside the other's oriented bounding box (shrunk by `box_shrink`); the one with
  /// fewer inliers is dropped. In (0, 1].
  double overlap_fraction = 0.2;
  double box_shrink = 0.9;  ///< box scale for the overlap test, in (0, 1]

  absl::Status Validate() const;
};

/// How SORSAC's evidence becomes the response's score, documented in the README:
/// score = n / (n + half_score_inliers) * (1 - 0.5 * delta / epsilon), with n the inlier
/// count and delta the Eq. 2 mean residual (< epsilon), so score is in (0, 1).
struct TexturedScoreOptions {
  double half_score_inliers = 10.0;  ///< n at which the count term is 0.5, > 0
};

struct TexturedOptions {
  /// Eq. 1: pixels more than keep_above_m = v_tau = 0.005 m above the RANSAC plane, with depth;
  /// the plane refined on 40,000 points (ours: support plane 14 -> 8 ms per frame on the
  /// textured preset, F unchanged on seeds 5 and 1516).
  SupportPlaneOptions plane = [] {
    SupportPlaneOptions p;
    p.keep_above_m = 0.005;
    p.max_fit_points = 40000;
    return p;
  }();
  SiftOptions sift;
  MatchOptions match;
  MeanShiftOptions mean_shift;
  SorsacOptions sorsac;
  CombineOptions combine;
  TexturedScoreOptions score;

  absl::Status Validate() const;
};

struct TexturedObjectModel {
  int id = 0;
  Box3 extent;          ///< object-frame bounding box of the object, metres
  Features3d features;  ///< points in the object frame
};

/// The trained models of all objects, with their FLANN index (one over all objects, or one per
/// object: MatchOptions::one_index) built at load. Immutable after Build / Load; Match() is
/// thread-safe: OpenCV 4.6's kd-tree search keeps its only mutable state in a per-query
/// bitset and a heap pooled per thread id under a lock (opencv2/flann/heap.h,
/// getPooledInstance), so concurrent searches of one index do not interfere. The randomised
/// kd-trees are built from an RNG seeded per index, so a bundle loads to the same trees, and
/// answers, on any thread and after anything the thread did before.
class TexturedModel {
 public:
  TexturedModel();
  ~TexturedModel();
  TexturedModel(TexturedModel&&) noexcept;
  TexturedModel& operator=(TexturedModel&&) noexcept;

  /// INVALID_ARGUMENT on duplicate ids, empty objects or bad descriptors.
  static absl::StatusOr<TexturedModel> Build(std::vector<TexturedObjectModel> objects,
                                             const MatchOptions& o);
  /// Binary file "SPTX" v1; NOT_FOUND when missing, INVALID_ARGUMENT naming the file when
  /// truncated, oversized, non-finite or inconsistent.
  static absl::StatusOr<TexturedModel> Load(const std::string& path, const MatchOptions& o);
  absl::Status Save(const std::string& path) const;

  const std::vector<TexturedObjectModel>& objects() const { return objects_; }
  const TexturedObjectModel* Find(int id) const;

  using Matches = std::vector<std::pair<int, int>>;  ///< (scene feature, model feature)
  /// For each of `objects` (indices into objects()): per scene feature with an accepted match,
  /// the scene index and the model feature index, in scene order. The scene's features are
  /// searched on up to `threads` threads (>= 1); the answer does not depend on it.
  std::vector<Matches> Match(const std::vector<size_t>& objects,
                             const Features3d& scene,
                             const MatchOptions& o,
                             int threads = 1) const;
  /// One object's matches (Match on {index}).
  Matches Match(size_t index, const Features3d& scene, const MatchOptions& o) const;
  bool one_index() const { return shared_ != nullptr; }

 private:
  struct Index;
  Matches MatchOwn(size_t index, const Features3d& scene, const MatchOptions& o, int threads) const;
  std::vector<TexturedObjectModel> objects_;
  std::vector<std::unique_ptr<Index>> indices_;  ///< per object, when !one_index
  std::unique_ptr<Index> shared_;                ///< over all objects, when one_index
  std::vector<int> owner_;                       ///< shared_ row -> object index
  std::vector<int> first_row_;                   ///< object index -> its first shared_ row
};

struct TexturedRequest {
  std::vector<int> object_ids;  ///< empty = all objects of the model
  PoseSampler sampler = PoseSampler::kSorsac;
  uint64_t seed = 1;              ///< the RANSAC baseline's sampling
  std::optional<Box3> workspace;  ///< camera frame, metres: features outside are ignored
  /// Only features on the support (above it, inside its outline + margin); none without one.
  std::optional<SupportWorkspaceOptions> support_workspace;
  std::function<bool()> cancelled;  ///< checked between stages; may be empty
  int threads = 1;                  ///< data-parallel threads for the matching, >= 1
};

struct TexturedHypothesis {
  int object_id = 0;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  int inliers = 0;
  int matches = 0;                  ///< of the cluster(s) it came from
  double mean_residual_m = 0;       ///< Eq. 2
  std::vector<int> scene_features;  ///< inlier scene feature indices
};

struct TexturedResult {
  std::vector<Detection> detections;  ///< highest score first
  std::vector<uint8_t> mask;          ///< Eq. 1 mask
  bool plane_found = false;
  int scene_features = 0, matches = 0, clusters = 0, hypotheses = 0;
  int64_t iterations = 0;           ///< SORSAC (or RANSAC) 4-point poses over all clusters
  int64_t iterations_accepted = 0;  ///< of those, spent on clusters that gave a pose
  double plane_ms = 0, sift_ms = 0, match_ms = 0, cluster_ms = 0, pose_ms = 0, combine_ms = 0;
};

/// The whole pipeline on one frame (metres). INVALID_ARGUMENT for frames without colour or
/// bad options; CANCELLED when `cancelled` says so between stages.
absl::StatusOr<TexturedResult> RunTextured(const Frame& frame,
                                           const TexturedModel& model,
                                           const TexturedOptions& o,
                                           const TexturedRequest& request);

/// Pose combination alone (Sec. III-B.5), on hypotheses with their correspondences:
/// `pairs[k]` lists hypothesis k's (model point, scene point) matches.
struct HypothesisPoints {
  std::vector<Vec3f> model, scene;
};
std::vector<TexturedHypothesis> CombineHypotheses(std::vector<TexturedHypothesis> hyps,
                                                  std::vector<HypothesisPoints> pairs,
                                                  const TexturedModel& model,
                                                  const TexturedOptions& o);

struct OrganizedCloud;
/// Eq. 1 support-plane mask of a back-projected frame: pixels with depth more than v_tau
/// above the dominant plane (all pixels with depth when no plane is found). With `support`,
/// only those on the support (above it, inside its outline + margin; none without a plane).
absl::StatusOr<std::vector<uint8_t>> SupportPlaneMask(
    const OrganizedCloud& cloud,
    const SupportPlaneOptions& o,
    bool* found,
    const std::optional<SupportWorkspaceOptions>& support = std::nullopt);

}  // namespace scenepose
