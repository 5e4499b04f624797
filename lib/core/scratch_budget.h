// The most working memory one request may take (server --request-memory-mb). Stages that
// allocate in proportion to the frame (preprocessing, the midlevel segmentation's CSHOT
// descriptors, SIFT's scale space) reserve their estimate here before allocating, so an
// oversized request is refused with RESOURCE_EXHAUSTED instead of taking the process's memory.
// One per request; not thread-safe.
#pragma once

#include <cstddef>
#include <string>

#include "absl/status/status.h"

namespace scenepose {

class ScratchBudget {
 public:
  /// 0 = unlimited.
  explicit ScratchBudget(size_t limit_bytes = 0) : limit_(limit_bytes) {}

  /// Counts `bytes` for `what`; RESOURCE_EXHAUSTED (naming the stage, the bytes asked for,
  /// what is reserved already and the limit) when the total would exceed the limit.
  absl::Status Reserve(const std::string& what, size_t bytes);
  /// Gives back what a finished stage no longer holds.
  void Release(size_t bytes) { used_ = bytes > used_ ? 0 : used_ - bytes; }

  size_t limit() const { return limit_; }
  size_t used() const { return used_; }
  size_t peak() const { return peak_; }

 private:
  size_t limit_;
  size_t used_ = 0, peak_ = 0;
};

}  // namespace scenepose
