// A Kinect-like RGB-D sensor applied to rendered images. Every effect is an option and
// `Clean()` turns them all off. Depth: Gaussian noise growing with the square of range,
// disparity-like quantisation (step growing with range squared), missing depth at depth
// discontinuities and at grazing angles, a range limit. Colour: per-pixel noise and a
// per-frame illumination change (gain, offset, colour temperature).
#pragma once

#include <cstdint>

#include "absl/status/status.h"
#include "core/frame.h"
#include "render/rasterizer.h"

namespace scenepose {

struct SensorOptions {
  /// Std of the depth noise at 1 m, metres; std(z) = this * z^2 (Kinect, Khoshelham 2012), >= 0.
  double depth_noise_at_1m = 0.0015;
  /// Depth quantisation step at 1 m, metres; step(z) = this * z^2 (disparity steps), >= 0.
  double quantum_at_1m = 0.0025;
  /// Pixels next to a depth jump larger than this are lost with `edge_dropout` probability,
  /// metres (the IR projector/camera baseline shadows one side of every edge), > 0.
  double edge_jump_m = 0.03;
  double edge_dropout = 0.6;  ///< in [0, 1]; 0 turns the effect off
  /// Surfaces seen at more than this from their normal return no depth, degrees, (0, 90].
  double max_incidence_deg = 78.0;
  double max_range_m = 4.0;        ///< farther returns are dropped, metres, > 0
  double min_range_m = 0.4;        ///< nearer returns are dropped (Kinect), metres, >= 0
  double color_noise = 3.0;        ///< std of per-pixel colour noise, in 0..255 units, >= 0
  /// Per-frame illumination, drawn uniformly in [1 - gain_jitter, 1 + gain_jitter] etc.
  double gain_jitter = 0.15;       ///< multiplicative brightness, in [0, 1)
  double offset_jitter = 8.0;      ///< additive brightness, 0..255 units, >= 0
  double temperature_jitter = 0.08;  ///< red/blue balance shift, in [0, 1)

  /// All effects off: depth is the rendered depth (range limits kept), colour unchanged.
  static SensorOptions Clean();
  absl::Status Validate() const;
};

/// Turns a rendering into a measured frame (depth in metres, registered colour). Seeded.
absl::StatusOr<Frame> SimulateSensor(const RenderResult& render, const Intrinsics& k,
                                     const SensorOptions& options, uint64_t seed);

}  // namespace scenepose
