// What hypothesis verification knows of an object: its outer surface as oriented points a
// few millimetres apart, with the model's own colours where it has them, drawn as splats at a
// candidate pose by the z-buffer renderer (so self-occlusion is rendered too).
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "core/geometry_types.h"

namespace scenepose {

struct VerificationObject {
  int id = 0;
  std::string name;
  /// Object frame, metres, outward normals; colours (albedo) when the model has them.
  OrientedPoints points;
  double diameter_m = 0.0;
  Box3 extent;                  ///< of the points, object frame
  double spacing_m = 0.0;       ///< the points' median nearest-neighbour spacing
  double splat_radius_m = 0.0;  ///< 1.5 x spacing_m
  bool has_color() const { return points.has_colors(); }
};

struct VerificationObjectOptions {
  double voxel_m = 0.003;  ///< spacing of the rendered surface points, metres, > 0
  absl::Status Validate() const;
};

/// `surface` (outward normals, e.g. a bundle's surface samples) thinned to `voxel_m`, with
/// colours at the nearest point of `mesh`'s triangles (its texture there, else its vertex
/// colours interpolated) when the mesh has a texture or vertex colours,
/// else taken from the nearest of `colored_points` when those have colours (point models).
/// INVALID_ARGUMENT for a surface without normals.
absl::StatusOr<VerificationObject> BuildVerificationObject(
    int id,
    const std::string& name,
    const OrientedPoints& surface,
    const Mesh& mesh,
    const OrientedPoints& colored_points,
    const VerificationObjectOptions& options = {});

}  // namespace scenepose
