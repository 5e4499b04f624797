// A Kinect-like RGB-D sensor applied to rendered images. Every effect is an option and
// `Clean()` turns them all off. Depth: Gaussian noise and quantisation growing with the
// square of range (in depth, or, for a structured-light sensor, in disparity = inverse
// depth), missing depth in the projector's shadow beside occluding edges, on dark and on
// shiny surfaces (in blobs, as a correlation window fails), at ragged depth discontinuities
// and grazing angles, a range limit. Colour: per-pixel noise and a per-frame illumination
// change (gain, offset, colour temperature).
//
// The default-constructed options are the sensor of the earlier presets (table, ln66,
// jhuscene, textured), kept so their datasets stay the same for the same seed; `KinectV1()`
// is the structured-light model of the clutter preset, its statistics checked against real
// Kinect frames (tests/synth/kinect_statistics_test.cc).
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
  /// Apply noise and quantisation to inverse depth 1/z (a disparity, up to the factor f b)
  /// with std `depth_noise_at_1m` and step `quantum_at_1m` in 1/m: what a structured-light
  /// sensor does. false: to depth, scaled by z^2 (the earlier presets).
  bool disparity_domain = false;
  /// Projector-to-camera baseline along the camera's x axis, metres (Kinect v1: 0.075); the
  /// camera sees no depth where the projector's pattern is blocked. 0 turns shadows off.
  double baseline_m = 0.0;
  /// +1: the projector sits at +x of the IR camera (its shadows fall to the left of near
  /// objects in the image), -1: at -x.
  int projector_side = 1;
  /// Depth registered to the colour camera, which sits this far from the IR camera towards
  /// the projector, metres (Kinect v1: 0.025; 0 = depth in the IR camera's own view). The
  /// image is the colour camera's: the projector's shadows narrow to baseline - offset and the
  /// parts the IR camera cannot see go missing on the other side of near objects.
  double registration_offset_m = 0.0;
  /// The correlation window locks onto the near side of a depth edge: the near surface's
  /// depth grows this many pixels into a shadow or over the far surface beside it (and so
  /// narrow shadows vanish), pixels, >= 0.
  int edge_fattening_px = 0;
  /// Pixels next to a depth jump larger than this are lost with `edge_dropout` probability,
  /// metres (ragged edges of the correlation window), > 0.
  double edge_jump_m = 0.03;
  double edge_dropout = 0.6;  ///< in [0, 1]; 0 turns the effect off
  /// Surfaces seen at more than this from their normal return no depth, degrees, (0, 90].
  double max_incidence_deg = 78.0;
  double max_range_m = 4.0;  ///< farther returns are dropped, metres, > 0
  double min_range_m = 0.4;  ///< nearer returns are dropped (Kinect), metres, >= 0
  /// Dark surfaces return no depth: pixels whose rendered luminance (0..1) is below this are
  /// lost with a chance growing to `dark_dropout` at black, in blobs. 0 turns it off.
  double dark_luminance = 0.0;
  double dark_dropout = 0.0;  ///< in [0, 1]
  /// Shiny surfaces (the `specular` mask of SimulateSensor) lose this share of their depth,
  /// in blobs, in [0, 1].
  double specular_dropout = 0.0;
  double blob_px = 6.0;      ///< correlation length of lost-depth blobs, pixels, >= 1
  double color_noise = 3.0;  ///< std of per-pixel colour noise, in 0..255 units, >= 0
  /// Per-frame illumination, drawn uniformly in [1 - gain_jitter, 1 + gain_jitter] etc.
  double gain_jitter = 0.15;         ///< multiplicative brightness, in [0, 1)
  double offset_jitter = 8.0;        ///< additive brightness, 0..255 units, >= 0
  double temperature_jitter = 0.08;  ///< red/blue balance shift, in [0, 1)

  /// All effects off: depth is the rendered depth (range limits kept), colour unchanged.
  static SensorOptions Clean();
  /// A structured-light Kinect v1 (640 x 480): disparity-domain noise and 1/8-pixel steps,
  /// the projector's shadow, losses on dark, shiny and grazing surfaces; the values match the
  /// real frames of ../shared/data (README, "The clutter preset").
  static SensorOptions KinectV1();
  absl::Status Validate() const;
};

/// Turns a rendering into a measured frame (depth in metres, registered colour). Seeded.
/// `specular` (optional, the rendering's size) marks shiny pixels (non-zero).
absl::StatusOr<Frame> SimulateSensor(const RenderResult& render,
                                     const Intrinsics& k,
                                     const SensorOptions& options,
                                     uint64_t seed,
                                     const Image<uint8_t>* specular = nullptr);

/// Pixels whose surface cannot be seen from a viewpoint `offset_m` along the camera's x axis
/// (a projector that cannot light it, or a second camera that cannot see it): a nearer
/// surface on the same image row blocks it (a horizontal offset keeps the epipolar line on
/// the row). 1 = hidden. `offset_m` != 0; its sign says the side.
Image<uint8_t> HiddenFrom(const DepthImage& depth, const Intrinsics& k, double offset_m);

}  // namespace scenepose
