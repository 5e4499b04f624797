// CSHOT (Tombari et al., SHOT with colour) through PCL's SHOTColorEstimationOMP, split into
// its shape and colour parts as ISRR'15 Sec. 3.1.1 does. PCL's SHOT1344 holds the 352 shape
// bins first (32 sectors x 11) and the 992 colour bins after them (32 x 31); each part is
// L2-normalised on its own here, so neither dominates the codebook distance.
#pragma once

#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry_types.h"

namespace scenepose {

struct CshotOptions {
  double radius_m = 0.03;  ///< descriptor support radius (ISRR'15 Sec. 4: 0.03 m), > 0
  int threads = 1;         ///< OpenMP threads for this call, >= 1

  absl::Status Validate() const;
};

struct CshotDescriptors {
  static constexpr int kShapeDim = 352;
  static constexpr int kColorDim = 992;
  int count = 0;
  std::vector<float> shape;    ///< count x kShapeDim, row-major, unit rows (zero when invalid)
  std::vector<float> color;    ///< count x kColorDim, row-major, unit rows (zero when invalid)
  std::vector<uint8_t> valid;  ///< per point: PCL produced a finite, non-empty descriptor
};

/// Descriptors at every point of `cloud` (which needs normals and colours), using `cloud`
/// itself as the search surface. INVALID_ARGUMENT when normals or colours are missing.
absl::StatusOr<CshotDescriptors> ComputeCshot(const OrientedPoints& cloud,
                                              const CshotOptions& options);

/// Descriptors at the points `indices` of `cloud` only (row i describes cloud point
/// indices[i]), with every point of `cloud` as the search surface: the same rows as the full
/// call gives those points. INVALID_ARGUMENT for an index outside the cloud.
absl::StatusOr<CshotDescriptors> ComputeCshotAt(const OrientedPoints& cloud,
                                                const std::vector<int>& indices,
                                                const CshotOptions& options);

}  // namespace scenepose
