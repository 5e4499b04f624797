// Request boundaries (the server's workers, Admin.ReloadBundle, the eval and train tools'
// per-frame loops) run their work through Guarded: a thrown exception (OpenCV's cv::Exception,
// std::bad_alloc, a PCL or standard-library throw) becomes a status instead of ending the
// process. bad_alloc is RESOURCE_EXHAUSTED (the request asked for more memory than there
// was); anything else is INTERNAL, with the exception's text.
#pragma once

#include <exception>
#include <new>
#include <string>
#include <type_traits>
#include <utility>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace scenepose {

/// The status for the exception being handled (call inside a catch block), naming `where`.
absl::Status StatusOfCurrentException(const std::string& where);

/// Runs f() and returns its result (an absl::Status or absl::StatusOr<T>), or the status of
/// what it threw.
template <class F>
auto Guarded(const std::string& where, F&& f) -> decltype(f()) {
  try {
    return std::forward<F>(f)();
  } catch (...) {
    return StatusOfCurrentException(where);
  }
}

}  // namespace scenepose
