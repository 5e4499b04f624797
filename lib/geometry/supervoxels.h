// Supervoxels (Papon et al., "Voxel Cloud Connectivity Segmentation", CVPR 2013) through PCL's
// SupervoxelClustering: the graph the ICRA'16 region hierarchy grows on.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry_types.h"

namespace scenepose {

struct SupervoxelOptions {
  double voxel_resolution_m =
      0.003;  ///< PCL's voxel resolution (ICRA'16 downsamples at 0.003 m), > 0
  double seed_resolution_m = 0.02;  ///< spacing of the supervoxel seeds, metres, > voxel resolution
  double color_importance =
      0.2;  ///< PCL's weights of the colour, spatial and normal distances, >= 0
  double spatial_importance = 0.4;
  double normal_importance = 1.0;
  absl::Status Validate() const;
};

struct Supervoxels {
  int count = 0;                           ///< supervoxels, ids 0..count-1
  std::vector<int> label;                  ///< per input point: its supervoxel, -1 = none
  std::vector<std::pair<int, int>> edges;  ///< adjacent supervoxels, a < b
};

/// Clusters `cloud` (camera frame, metres; colours and normals used when present).
/// INVALID_ARGUMENT for bad options; an empty cloud gives no supervoxels.
absl::StatusOr<Supervoxels> ComputeSupervoxels(const OrientedPoints& cloud,
                                               const SupervoxelOptions& options);

}  // namespace scenepose
