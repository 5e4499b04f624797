// Statistics of a depth sensor read off one frame, to check the simulated Kinect against real
// ones: depth noise on planar patches, the quantisation step, and how much depth is missing
// near depth edges (the structured-light projector's shadow) and on which side. The same
// measurement runs on a real frame and on a simulation of that frame's own geometry
// (`MeshFromDepth` + the sensor model), so the comparison is not confounded by content.
#pragma once

#include "absl/status/statusor.h"
#include "core/frame.h"
#include "core/geometry_types.h"
#include "synth/sensor_model.h"

namespace scenepose {

struct SensorStatsOptions {
  int patch_px = 7;  ///< planar patch edge, pixels, odd, >= 3
  /// Patches whose plane-fit RMS / z^2 exceeds this are not planar (edges, curvature), m.
  double max_patch_rms_at_1m = 0.008;
  double min_depth_m = 0.5, max_depth_m = 3.0;  ///< patches outside are skipped, metres
  /// A depth discontinuity: neighbouring pixels (after filling holes along rows with the
  /// farther side) differing by more than this, metres, > 0.
  double edge_jump_m = 0.05;
  int edge_band_px = 5;  ///< pixels within this (Chebyshev) of an edge form the band, >= 1

  absl::Status Validate() const;
};

struct SensorStats {
  int planar_patches = 0;
  /// Median over planar patches of the plane-fit RMS divided by z^2 (the disparity-domain
  /// noise and quantisation together), metres at 1 m; lower is a cleaner sensor.
  double planar_noise_at_1m = 0.0;
  /// Median step between neighbouring distinct depth values, divided by z^2, metres at 1 m.
  double quantum_at_1m = 0.0;
  int edge_band_pixels = 0;
  double edge_missing_fraction = 0.0;  ///< band pixels without depth / band pixels
  double missing_fraction = 0.0;       ///< pixels without depth / all pixels
  /// Of the missing band pixels beside horizontal jumps, the share on the far surface left
  /// of the near one (1 = shadows always fall to the left: the projector sits at +x).
  double shadow_left_share = 0.0;
};

/// INVALID_ARGUMENT when the depth and the intrinsics differ in size or options are bad.
absl::StatusOr<SensorStats> MeasureSensorStats(const DepthImage& depth,
                                               const Intrinsics& k,
                                               const SensorStatsOptions& options = {});

/// Holes filled along rows with the farther of their two valid ends (a shadow belongs to the
/// far surface), then each row's ends extended; pixels of empty rows stay 0.
DepthImage FillDepthHoles(const DepthImage& depth);

/// A camera-frame mesh of a depth image: one vertex per pixel with depth (after
/// `FillDepthHoles` and an edge-preserving smoothing of `smooth_px` pixels), two triangles per
/// 2 x 2 block, jumps included (they render edge-on from the camera, but occlude the
/// projector). Vertex colours from `color` when given. Render it at the identity pose.
absl::StatusOr<Mesh> MeshFromDepth(const DepthImage& depth,
                                   const Intrinsics& k,
                                   const ColorImage* color,
                                   int smooth_px = 5);

/// The frame's own geometry (MeshFromDepth of its depth and colour) rendered at the identity
/// pose and measured through `sensor`: a simulation with the same content as the real frame.
absl::StatusOr<Frame> ResimulateFrame(const Frame& frame,
                                      const SensorOptions& sensor,
                                      uint64_t seed);

}  // namespace scenepose
