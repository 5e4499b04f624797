// FPFH (Rusu et al., ICRA 2009) through PCL's FPFHEstimationOMP: the 33-bin descriptor of the
// ICRA'16 FPFH pooling domain (Sec. VI: radius 0.02 m, L2-normalised).
#pragma once

#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry_types.h"

namespace scenepose {

struct FpfhOptions {
  double radius_m = 0.02;  ///< descriptor support radius (ICRA'16 Sec. VI: 0.02 m), > 0
  int threads = 1;         ///< OpenMP threads for this call, >= 1
  absl::Status Validate() const;
};

struct FpfhDescriptors {
  static constexpr int kDim = 33;
  int count = 0;
  std::vector<float> rows;     ///< count x kDim, unit rows (zero when invalid)
  std::vector<uint8_t> valid;  ///< per point: finite and non-empty
};

/// Descriptors at every point of `cloud` (needs normals), `cloud` itself the search surface.
absl::StatusOr<FpfhDescriptors> ComputeFpfh(const OrientedPoints& cloud,
                                            const FpfhOptions& options);

/// Descriptors at the points `indices` of `cloud` only (row i describes cloud point
/// indices[i]), with every point of `cloud` as the support: PCL then computes the simplified
/// histograms of those points' neighbours only. INVALID_ARGUMENT for an index outside the cloud.
absl::StatusOr<FpfhDescriptors> ComputeFpfhAt(const OrientedPoints& cloud,
                                              const std::vector<int>& indices,
                                              const FpfhOptions& options);

}  // namespace scenepose
