// Uniform sampling of oriented points on a mesh surface.
#pragma once

#include <cstdint>

#include "absl/status/statusor.h"
#include "core/geometry_types.h"

namespace scenepose {

struct SurfaceSamplingOptions {
  int num_points = 2000;  ///< samples, >= 1
  uint64_t seed = 1;      ///< sampling seed
};

/// Area-weighted uniform samples with the face normal (outward for counter-clockwise faces)
/// and the barycentric-interpolated vertex colour. INVALID_ARGUMENT for a mesh without area.
absl::StatusOr<OrientedPoints> SampleSurface(const Mesh& mesh,
                                             const SurfaceSamplingOptions& options);

}  // namespace scenepose
