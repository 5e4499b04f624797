// Surface normals straight from a depth image, at a metric scale: each sampled pixel's normal
// is the least-variance direction of the measured points within a radius of it (a plane fit
// over a window of the organised image whose pixel size follows the depth). A radius of
// about a centimetre or more spans several of a structured-light sensor's disparity steps,
// so its terraces do not tilt the normals the way a fit over the nearest few pixels does.
#pragma once

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry_types.h"
#include "core/image.h"
#include "core/intrinsics.h"

namespace scenepose {

struct DepthNormalOptions {
  double radius_m = 0.012;  ///< neighbourhood radius, metres, > 0
  /// Centre pixels every this many pixels in each direction, >= 1.
  int stride_px = 1;
  /// At most this many window samples per side (the window's pixel step grows with it), >= 3.
  int max_samples_per_side = 9;
  int min_neighbours = 6;  ///< fewer measured points within the radius: no normal, >= 3
  int threads = 1;         ///< >= 1

  absl::Status Validate() const;
};

struct DepthNormalsResult {
  OrientedPoints points;    ///< camera frame, normals towards the camera
  std::vector<int> pixels;  ///< linear pixel index of each point
  /// Per point, the RMS distance of its neighbourhood from the fitted plane, metres: the
  /// sensor's noise where the surface is flat (and curvature where it is not).
  std::vector<float> residual_m;
};

/// The frame's depth noise at 1 m, metres: the median over points of residual / z^2 (noise
/// of a structured-light or stereo sensor grows with z^2). 0 without points.
double NoiseAt1m(const DepthNormalsResult& normals);

/// Points and normals of the pixels on the stride grid where `mask` (same size as depth, or
/// empty = every pixel) is set and depth is measured; the neighbourhood uses every measured
/// pixel. INVALID_ARGUMENT for bad options or sizes.
absl::StatusOr<DepthNormalsResult> DepthNormals(const DepthImage& depth,
                                                const Intrinsics& k,
                                                const std::vector<uint8_t>& mask,
                                                const DepthNormalOptions& options);

}  // namespace scenepose
