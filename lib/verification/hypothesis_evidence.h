// The evidence for and against one pose hypothesis: the object rendered at the candidate
// pose into the frame (z-buffer, the frame's intrinsics, self-occlusion included) and compared
// with what the sensor saw, pixel by pixel. A rendered pixel is an inlier when the observed
// depth agrees, a free-space violation when the observed surface lies behind the model (the
// sensor looked through where the object would be), occluded when something is in front. The
// features below are what the calibrated score and the global selection work from; being
// occluded lowers no feature but the visible share, and never by itself drops a candidate.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/frame.h"
#include "verification/verification_object.h"

namespace scenepose {

struct EvidenceOptions {
  /// |z_observed - z_rendered| within this: the pixel supports the hypothesis, metres, > 0
  /// (ISRR'15's T_d).
  double depth_tolerance_m = 0.01;
  /// Inlier normals within this angle of the observed surface's agree, degrees, (0, 90).
  double normal_agreement_deg = 30.0;
  /// Inlier colours agree when their rg chromaticities, after a per-hypothesis gain per
  /// channel (robust to gain and white balance), differ by less than this (L1), > 0.
  double color_tolerance = 0.08;
  /// Pixels darker than this (sum of RGB, 0..765) carry no chromaticity, >= 0.
  int min_color_sum = 45;
  /// Saturated colours (both saturations, 1 - 3 min(rgb) / sum, at least `hue_min_saturation`)
  /// also agree when their hues differ by less than `hue_tolerance_deg`: a camera's saturation
  /// and clipping move a strong colour's chromaticity (lmo_frame3's yellow duck: blue 0.011 of
  /// the sum observed, 0.067 in the model) but not its hue. hue_tolerance_deg 0 turns it off,
  /// in [0, 90); saturation in (0, 1].
  double hue_tolerance_deg = 20.0;
  double hue_min_saturation = 0.25;
  /// A silhouette pixel is supported when the observed surface `edge_probe_px` outside it lies
  /// at least `edge_gap_m` farther than the model (or has no depth), and contradicted when it
  /// continues within the depth tolerance.
  double edge_gap_m = 0.02;
  int edge_probe_px = 3;  ///< >= 1
  /// Aldoma's clutter: observed points within this of the hypothesis' inliers on the same
  /// smooth surface (each step off the tangent plane of the last below `smooth_step_m` +
  /// `smooth_step_per_m2` z^2, normals within `smooth_normal_deg`) that the hypothesis does
  /// not explain, metres, > 0.
  double clutter_radius_m = 0.02;
  double smooth_step_m = 0.003;
  double smooth_step_per_m2 = 0.004;  ///< the noise and disparity steps grow with z^2, >= 0
  double smooth_normal_deg = 25.0;
  /// Observed normals: a plane fit over this radius of the depth image (DepthNormals), wide
  /// enough to span a structured-light sensor's disparity steps at 1 m, metres, > 0.
  double normal_radius_m = 0.01;
  /// Free-space violations are also counted apart at least this far inside the rendered
  /// silhouette (interior_violation_fraction), and normal agreement is judged there only: a
  /// real sensor's depth edges are uncertain by about half its correlation window (Kinect v1:
  /// 9 x 9), and rendered splats blend the faces they border, pixels, >= 0.
  int violation_edge_px = 4;

  absl::Status Validate() const;
};

/// Per-frame data every hypothesis is judged against, computed once.
struct ObservedScene {
  const Frame* frame = nullptr;
  /// Per pixel, camera frame, towards the camera, zero = unknown: a plane fit over
  /// EvidenceOptions::normal_radius_m (normal agreement), and central differences over 2
  /// pixels across smooth neighbourhoods (the clutter flood, which must stop at creases).
  Image<Vec3f> normals, sharp_normals;
  /// The frame's depth noise at 1 m (the plane fits' median residual / z^2), metres.
  double noise_at_1m = 0.0;
  /// Pixels an object may explain (workspace, above the support plane); empty = all.
  std::vector<uint8_t> explainable;
};

/// Normals and noise from the organised depth; the plane-fit normals only where `where` is set
/// (empty: everywhere; the pixels the candidates can cover, CandidatePixels). INVALID_ARGUMENT
/// for an invalid frame.
absl::StatusOr<ObservedScene> MakeObservedScene(const Frame& frame,
                                                std::vector<uint8_t> explainable = {},
                                                double normal_radius_m = 0.01,
                                                int threads = 1,
                                                const std::vector<uint8_t>& where = {});

/// The pixels `object` can cover at each of `poses` (their projected bounding boxes).
void MarkCandidatePixels(const VerificationObject& object,
                         const Eigen::Isometry3d& pose,
                         const Intrinsics& k,
                         std::vector<uint8_t>* mask);

/// Features of one hypothesis; fractions say which direction is better.
struct VerificationFeatures {
  int rendered_px = 0;   ///< pixels the object covers in the image at this pose
  int valid_px = 0;      ///< of those, with observed depth
  int inlier_px = 0;     ///< observed depth within the tolerance
  int violation_px = 0;  ///< observed surface behind the model (free space), lower is better
  int occluded_px = 0;   ///< observed surface in front of the model
  double inlier_fraction = 0.0;     ///< inlier / valid, higher is better
  double violation_fraction = 0.0;  ///< violation / valid, lower is better
  double occluded_fraction = 0.0;   ///< occluded / valid (neutral: occlusion is not evidence)
  double visible_fraction = 0.0;    ///< inlier / rendered, higher is better
  double normal_agreement = 0.0;    ///< share of inliers whose normals agree, higher is better
  /// Share of coloured inliers whose colour agrees, higher is better; -1 without colour.
  double color_agreement = -1.0;
  /// Correlation of observed and model grey values over the inliers, in [-1, 1]; 0 without
  /// colour or texture.
  double texture_correlation = 0.0;
  double depth_rms_m = 0.0;  ///< RMS depth residual of the inliers, lower is better
  /// depth_rms_m over the frame's noise at the inliers' mean depth (noise_at_1m x z^2), lower
  /// is better; 0 when the noise is unknown.
  double depth_rms_over_noise = 0.0;
  /// Violations among the valid pixels at least violation_edge_px inside the silhouette,
  /// lower is better.
  double interior_violation_fraction = 0.0;
  /// Inliers / (inliers + violations): support among the pixels where the model is not
  /// occluded, higher is better (occlusion-neutral).
  double unoccluded_inlier_fraction = 0.0;
  /// Supported / (supported + contradicted) silhouette pixels, higher is better; 0.5 when
  /// neither was seen.
  double edge_support = 0.5;
  double clutter_fraction = 0.0;  ///< clutter pixels / inlier pixels, lower is better
};

struct HypothesisEvidence {
  VerificationFeatures features;
  /// Reward per explained pixel in the global selection, in [0, 1]: the candidate's
  /// calibrated probability when there is a calibration, else 1 (Aldoma's cost).
  double weight = 1.0;
  std::vector<int> inliers;  ///< linear pixel indices (sorted)
  std::vector<int> clutter;  ///< linear pixel indices (sorted), not inliers of this one
};

/// Renders `object` at `pose` (object-to-camera) and compares it with `scene`.
absl::StatusOr<HypothesisEvidence> EvaluateHypothesis(const ObservedScene& scene,
                                                      const VerificationObject& object,
                                                      const Eigen::Isometry3d& pose,
                                                      const EvidenceOptions& options);

}  // namespace scenepose
