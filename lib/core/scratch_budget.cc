#include "core/scratch_budget.h"

#include <algorithm>

#include "absl/strings/str_cat.h"

namespace scenepose {

absl::Status ScratchBudget::Reserve(const std::string& what, size_t bytes) {
  if (limit_ != 0 && (bytes > limit_ || used_ > limit_ - bytes)) {
    constexpr double kMiB = 1024.0 * 1024.0;
    return absl::ResourceExhaustedError(absl::StrCat(
        what, " needs ", absl::SixDigits(bytes / kMiB), " MiB of working memory, ",
        absl::SixDigits(used_ / kMiB), " MiB are held already; the per-request limit is ",
        absl::SixDigits(limit_ / kMiB),
        " MiB (server --request-memory-mb): send a smaller frame or a workspace"));
  }
  used_ += bytes;
  peak_ = std::max(peak_, used_);
  return absl::OkStatus();
}

}  // namespace scenepose
