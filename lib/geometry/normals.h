// Surface normals of an unorganised cloud (PCL's OpenMP normal estimation).
#pragma once

#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry_types.h"

namespace scenepose {

struct NormalOptions {
  double radius_m = 0.01;  ///< neighbourhood radius, metres, > 0
  int threads = 1;         ///< OpenMP threads for this call, >= 1

  absl::Status Validate() const;
};

/// Unit normals, flipped to face `viewpoint` (the camera origin for scene clouds).
/// Points with fewer than 3 neighbours within the radius get NaN normals.
absl::StatusOr<std::vector<Vec3f>> EstimateNormals(const std::vector<Vec3f>& points,
                                                   const NormalOptions& options,
                                                   const Vec3f& viewpoint = Vec3f::Zero());

/// Keeps the points whose normal is finite; returns the kept input indices.
std::vector<int> KeepWithNormals(OrientedPoints* cloud);

}  // namespace scenepose
