// The geometric half of the `textured` pipeline (ICARCV'14 Sec. III-B.3 to III-C): closed-form
// rigid pose from 3-D-3D correspondences (Kabsch / Umeyama by SVD), flat-kernel mean shift of
// the scene-side match positions, and SORSAC (Algorithm 1) with a plain-RANSAC baseline that
// shares its inlier test and iteration budget. Metres throughout.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <vector>

#include "absl/status/status.h"
#include "core/geometry_types.h"

namespace scenepose {

/// Least-squares rigid transform T (no scale) with T * model[i] ~ scene[i] over `indices`
/// (all pairs when empty). nullopt when fewer than 3 pairs or the model points are
/// (nearly) collinear, so the rotation is not determined.
std::optional<Eigen::Isometry3d> EstimateRigid(const std::vector<Vec3f>& model,
                                               const std::vector<Vec3f>& scene,
                                               const std::vector<int>& indices = {});

struct MeanShiftOptions {
  /// Flat-kernel radius, metres (the paper gives none; about half an object's size). > 0.
  double bandwidth_m = 0.08;
  int max_iterations = 30;      ///< per seed, >= 1
  double convergence_m = 1e-4;  ///< a seed stops moving when its step is below this
  /// Clusters with fewer members are dropped (too few for a pose and its verification). >= 1.
  int min_cluster_size = 5;

  absl::Status Validate() const;
};

/// Mean-shift clustering of `points`: every point seeds a mode that climbs to the densest
/// position within the bandwidth; modes closer than half a bandwidth merge; each point joins
/// the nearest mode. Returns the members (indices into `points`) per cluster, largest first.
std::vector<std::vector<int>> MeanShiftClusters(const std::vector<Vec3f>& points,
                                                const MeanShiftOptions& o);

struct SorsacOptions {
  /// A match is consistent with a pose when |R p_m + t - p_c| < epsilon, metres (Alg. 1
  /// lines 10 and 19; the paper does not give the value). > 0.
  double epsilon_m = 0.01;
  double tau = 0.8;            ///< accept when consistent / remaining > tau (Alg. 1 line 12)
  int drop_per_iteration = 2;  ///< farthest matches moved to the outlier set per failure
  /// Give up on a cluster when the remaining matches fit in a ball of this diameter around
  /// the median (twice the farthest one's distance), metres: a pose from points so close is
  /// unreliable (the paper's d_tau, "set empirically"). RANSAC skips samples spanning less.
  /// >= 0.
  double d_tau_m = 0.02;
  /// An accepted pose needs at least this many consistent matches after re-admission (not in
  /// the paper: with 4 remaining matches Alg. 1 would accept any 4 points). >= 4.
  int min_inliers = 6;
  /// Plain RANSAC only: hypotheses per cluster; 0 = SORSAC's worst case on that cluster
  /// (floor((n - 4) / drop) + 1), the same budget.
  int ransac_iterations = 0;
  /// Plain RANSAC only: stop at the first hypothesis passing tau (SORSAC's acceptance test);
  /// false = always spend the whole budget and keep the hypothesis with most agreement.
  bool ransac_stop_at_tau = true;

  absl::Status Validate() const;
};

enum class PoseSampler { kSorsac, kRansac };

struct PoseFit {
  bool found = false;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  ///< model-to-camera
  std::vector<int> inliers;      ///< indices into the cluster's matches, after re-admission
  double mean_residual_m = 0.0;  ///< Eq. 2 over the inliers: mean |R p_m + t - p_c|
  int iterations = 0;            ///< 4-point SVD poses drawn (Alg. 1 line 7 / RANSAC samples)
};

/// Algorithm 1 over one cluster of matches (model[i] <-> scene[i]). SORSAC: order by distance
/// of scene[i] from the cluster's 3-D median, farthest first; fit the 4 farthest remaining;
/// accept when more than tau of the remaining matches agree, else move the 2 farthest to the
/// outlier set and repeat; then re-admit every match consistent with the pose and re-estimate
/// on all of them. RANSAC: 4 matches drawn uniformly (seeded) instead, the same test, the best
/// hypothesis by consistent count when none passes tau. Not found when the cluster has fewer
/// than 4 matches, SORSAC reaches d_tau, or fewer than min_inliers agree. A degenerate sample
/// (repeated or collinear points: SIFT gives one keypoint several orientations) counts as a
/// failed iteration.
PoseFit FitPose(const std::vector<Vec3f>& model,
                const std::vector<Vec3f>& scene,
                const SorsacOptions& o,
                PoseSampler sampler,
                uint64_t seed);

/// Alg. 1 lines 18-21 from a pose: every match consistent with `pose` (within epsilon),
/// the pose re-estimated on them and the matches consistent with that (line 21), the Eq. 2
/// residual over them. Not found when fewer than min_inliers agree. iterations = 0.
PoseFit RefinePose(const std::vector<Vec3f>& model,
                   const std::vector<Vec3f>& scene,
                   const Eigen::Isometry3d& pose,
                   const SorsacOptions& o);

}  // namespace scenepose
