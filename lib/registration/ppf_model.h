// The point-pair-feature model of one object (Drost, Ulrich, Navab and Ilic, "Model Globally,
// Match Locally", CVPR 2010, Sec. 3; with the sampling of Vidal, Lin, Llado and Marti, Sensors
// 2018, Sec. 3.1): the surface sampled at a step relative to the diameter, keeping in each
// voxel the points whose normals differ, and every ordered pair of sampled points hashed by
// its quantised feature F = (|d|, angle(n1, d), angle(n2, d), angle(n1, n2)) (Drost Eq. 1),
// each entry holding the reference point and the pair's angle alpha_m about the reference's
// normal. Built at training time, stored in the bundle, immutable and shared once loaded.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry_types.h"

namespace scenepose {

struct PpfModelOptions {
  /// Sampling step of model and scene as a fraction of the diameter: tau_d of Drost Sec. 3.4
  /// (0.05), Vidal's model and scene sampling, in (0, 0.5].
  double sampling_step_fraction = 0.05;
  /// Distance quantisation step as a fraction of the diameter (Drost d_dist = tau_d x
  /// diam(M)), in (0, 0.5].
  double distance_step_fraction = 0.05;
  /// Angle bins over a full turn: Drost's n_angle = 30 (12 degrees). The three feature
  /// angles lie in [0, pi] and take n_angle / 2 bins; alpha takes n_angle. In [4, 64], even.
  int angle_bins = 30;
  /// Points of one voxel whose normals differ by more than this are kept apart (Vidal Sec.
  /// 2.2.1: a voxel across an edge keeps both sides), degrees, in (0, 180].
  double normal_cluster_deg = 30.0;
  /// Vidal's second downsampling step, which lowers the weight of flat surfaces: the sampled
  /// points again in voxels this many times the step, merged when their normals lie within
  /// `flat_cluster_deg`, so flat parts keep one point per coarse voxel and curved parts
  /// theirs. The factor and the angle are ours (the paper's text was not at hand); 0 = off,
  /// else in [1, 8].
  double flat_step_factor = 2.0;
  double flat_cluster_deg = 15.0;  ///< degrees, in (0, 180]
  /// Spacing of the denser points the refinement and the scoring project (not the paper's:
  /// the sampled points at tau_d are too sparse for projective ICP), metres, > 0.
  double refine_voxel_m = 0.004;

  absl::Status Validate() const;
};

/// One entry of the hash table: the model reference point of the pair and its alpha_m,
/// quantised to 2^16 steps per turn (so that alpha_m - alpha_s wraps in uint16 arithmetic).
struct PpfEntry {
  uint16_t reference = 0;
  uint16_t alpha = 0;
};

/// Quantised feature of a pair: the four bin indices, and what is left of each value in its
/// bin (in [0, 1)), which tells the neighbouring bin nearest the value (Vidal Sec. 3.3).
struct PpfKey {
  int bin[4] = {0, 0, 0, 0};
  float frac[4] = {0, 0, 0, 0};
};

/// The features of point pairs, quantised as one model is.
class PpfQuantizer {
 public:
  PpfQuantizer() = default;
  PpfQuantizer(double distance_step_m, double diameter_m, int angle_bins);
  /// False when the points coincide or lie farther apart than the diameter.
  bool Quantize(
      const Vec3f& p1, const Vec3f& n1, const Vec3f& p2, const Vec3f& n2, PpfKey* key) const;
  /// Linear cell index of bins (b0, b1, b2, b3); -1 when one lies outside the table.
  int Cell(int b0, int b1, int b2, int b3) const {
    if (b0 < 0 || b0 >= distance_bins_ || b1 < 0 || b1 >= feature_angle_bins_ || b2 < 0 ||
        b2 >= feature_angle_bins_ || b3 < 0 || b3 >= feature_angle_bins_)
      return -1;
    return ((b0 * feature_angle_bins_ + b1) * feature_angle_bins_ + b2) * feature_angle_bins_ + b3;
  }
  int cells() const {
    return distance_bins_ * feature_angle_bins_ * feature_angle_bins_ * feature_angle_bins_;
  }
  int distance_bins() const { return distance_bins_; }
  int feature_angle_bins() const { return feature_angle_bins_; }
  float max_distance_m() const { return max_distance_; }

 private:
  float inv_distance_step_ = 1.0f, inv_angle_step_ = 1.0f, max_distance_ = 0.0f;
  int distance_bins_ = 1, feature_angle_bins_ = 1;
};

/// The rotation taking normal n onto the x axis (Drost's T_{m->g} without its translation).
Eigen::Matrix3f RotationToX(const Vec3f& n);
/// alpha of point q (already moved by T_{m->g} or T_{s->g}): the turn about x that brings q
/// into the half plane z = 0, y >= 0, in 2^16 steps per turn.
uint16_t AlphaOf(const Vec3f& q);

class PpfModel {
 public:
  /// Samples `surface` (object frame, metres, outward unit normals) and hashes its pairs.
  /// INVALID_ARGUMENT for bad options, no normals, or a diameter <= 0; FAILED_PRECONDITION when
  /// the sampled model has more than 65,535 points (the step is too fine for the object).
  static absl::StatusOr<PpfModel> Build(int object_id,
                                        const OrientedPoints& surface,
                                        double diameter_m,
                                        const PpfModelOptions& options);

  /// Binary file: magic, version, the options it was built with, points, table. Reading
  /// checks sizes and ranges: a truncated or corrupt file is INVALID_ARGUMENT, not a crash.
  absl::Status Write(const std::string& path) const;
  static absl::StatusOr<PpfModel> Read(const std::string& path);

  int object_id() const { return object_id_; }
  double diameter_m() const { return diameter_m_; }
  double step_m() const { return options_.sampling_step_fraction * diameter_m_; }
  const PpfModelOptions& options() const { return options_; }
  const PpfQuantizer& quantizer() const { return quantizer_; }
  /// The sampled model points (the reference points of the entries) with normals.
  const OrientedPoints& points() const { return points_; }
  /// Per sampled point, RotationToX(normal).
  const std::vector<Eigen::Matrix3f>& to_x() const { return to_x_; }
  /// Denser points for refinement and scoring, in a fixed shuffled order.
  const OrientedPoints& refine_points() const { return refine_points_; }
  /// The entries of cell c (PpfQuantizer::Cell), as [begin, end).
  const PpfEntry* begin(int c) const { return entries_.data() + cell_begin_[c]; }
  const PpfEntry* end(int c) const { return entries_.data() + cell_begin_[c + 1]; }
  size_t pairs() const { return entries_.size(); }
  size_t bytes() const;

 private:
  absl::Status Finish();  // quantizer and to_x from the stored fields
  int object_id_ = 0;
  double diameter_m_ = 0.0;
  PpfModelOptions options_;
  PpfQuantizer quantizer_;
  OrientedPoints points_, refine_points_;
  std::vector<Eigen::Matrix3f> to_x_;
  std::vector<uint32_t> cell_begin_;
  std::vector<PpfEntry> entries_;
};

/// One sampling pass: a voxel grid of edge `step_m`; in each voxel the points are grouped by
/// normal (a point joins the first group whose mean normal is within `cluster_deg`), and each
/// group gives one point (mean position, normalised mean normal). Input without normals is
/// INVALID_ARGUMENT. Deterministic (sorted by cell).
absl::StatusOr<OrientedPoints> SampleWithNormalClusters(const OrientedPoints& in,
                                                        double step_m,
                                                        double cluster_deg);
/// The sampling of model and scene alike (Vidal Sec. 2.2.1): the pass above at `step_m` and
/// normal_cluster_deg, then (flat_step_factor > 0) at flat_step_factor x step_m and
/// flat_cluster_deg.
absl::StatusOr<OrientedPoints> SamplePpfPoints(const OrientedPoints& in,
                                               double step_m,
                                               const PpfModelOptions& o);

}  // namespace scenepose
