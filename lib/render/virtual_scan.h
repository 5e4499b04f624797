// Virtual scanning of models from a sphere of viewpoints: the visible surface of a mesh
// (no internal faces) with outward normals, and outward orientation of point-model normals.
#pragma once

#include "absl/status/statusor.h"
#include "core/geometry_types.h"

namespace scenepose {

struct VirtualScanOptions {
  int views = 64;                ///< viewpoints on a Fibonacci sphere, >= 6
  double pixel_m = 0.0015;       ///< image sampling on the object, metres per pixel, > 0
  double distance_factor = 3.0;  ///< camera distance / model diameter, > 1
  /// Tolerance of the visibility test when orienting point normals, in point spacings, > 0.
  double visibility_tolerance = 1.5;

  absl::Status Validate() const;
};

/// Points seen from outside on the mesh surface (about one per pixel_m^2 per view), with
/// outward normals from the rendered faces, in the mesh frame.
absl::StatusOr<OrientedPoints> ScanMesh(const Mesh& mesh, const VirtualScanOptions& options);

/// Flips each normal of `points` (unoriented, e.g. from PCA) to face the viewpoints that see
/// the point. Points never seen keep their sign. Returns how many points were seen.
absl::StatusOr<int> OrientNormalsByVisibility(OrientedPoints* points,
                                              const VirtualScanOptions& options);

/// Unit directions on a Fibonacci sphere (deterministic).
std::vector<Eigen::Vector3d> SphereDirections(int n);
/// Camera pose (camera-to-world) at `eye` looking at `target`, y axis towards -`up`.
Eigen::Isometry3d LookAt(const Eigen::Vector3d& eye,
                         const Eigen::Vector3d& target,
                         const Eigen::Vector3d& up);

}  // namespace scenepose
