// Codebooks for local descriptors (ISRR'15 Sec. 3.1.1): hierarchical k-means learns K
// codewords from randomly sampled descriptors; the hard encoder (Eq. 2) assigns a descriptor
// to its nearest codeword. The hierarchy is built top-down by bisection: the leaf with the
// largest squared error is split in two with seeded k-means++ and Lloyd iterations until
// there are K leaves; the leaves' means are the codewords.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace scenepose {

struct CodebookOptions {
  int codewords = 200;      ///< K per CSHOT part (ISRR'15 Sec. 4: 200), >= 1
  int max_iterations = 25;  ///< Lloyd iterations per split, >= 1
  uint64_t seed = 1;

  absl::Status Validate() const;
};

class Codebook {
 public:
  Codebook() = default;
  Codebook(int dim, std::vector<float> centers);

  /// Learns from `n` rows of `dim` floats (row-major). Fewer distinct rows than K give fewer
  /// codewords. INVALID_ARGUMENT for empty or non-finite data.
  static absl::StatusOr<Codebook> Train(const std::vector<float>& rows,
                                        int dim,
                                        const CodebookOptions& o);

  int size() const { return dim_ == 0 ? 0 : static_cast<int>(centers_.size() / dim_); }
  int dim() const { return dim_; }
  const std::vector<float>& centers() const { return centers_; }

  /// Hard assignment (Eq. 2): the index of the nearest codeword (Euclidean) of each of the
  /// `n` rows; -1 for rows flagged invalid in `valid` (when given).
  std::vector<int> Encode(const float* rows,
                          int n,
                          const std::vector<uint8_t>* valid = nullptr) const;

  /// Binary file: magic "SPCB", version 1, dim, K, K x dim float32 (little endian).
  absl::Status Save(const std::string& path) const;
  /// INVALID_ARGUMENT for a corrupt or truncated file, or one whose dim is not `expected_dim`
  /// (when > 0); NOT_FOUND when it is missing.
  static absl::StatusOr<Codebook> Load(const std::string& path, int expected_dim = 0);

 private:
  int dim_ = 0;
  std::vector<float> centers_;   ///< K x dim
  std::vector<float> sq_norms_;  ///< K
};

}  // namespace scenepose
