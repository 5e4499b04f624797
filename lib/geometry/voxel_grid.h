// Voxel-grid downsampling: one centroid per occupied cubic cell.
#pragma once

#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry_types.h"

namespace scenepose {

struct VoxelGridOptions {
  double leaf_m = 0.004;  ///< voxel edge length, metres, > 0 (ISRR'15: 0.005, ICRA'16: 0.003)

  absl::Status Validate() const;
};

struct VoxelGridResult {
  OrientedPoints cloud;  ///< centroids (normals / colours averaged when the input has them)
  /// For every output point, the input index of one of its members (the one nearest the
  /// centroid), so callers can map back to pixels.
  std::vector<int> representative;
};

/// Non-finite input points are skipped. Output order is deterministic (sorted by cell).
absl::StatusOr<VoxelGridResult> VoxelDownsample(const OrientedPoints& input,
                                                const VoxelGridOptions& options);

}  // namespace scenepose
