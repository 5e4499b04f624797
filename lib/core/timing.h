// Wall-clock stage timing (steady clock), milliseconds.
#pragma once

#include <chrono>

namespace scenepose {

using SteadyTime = std::chrono::steady_clock::time_point;

inline SteadyTime Now() { return std::chrono::steady_clock::now(); }

/// Milliseconds from `start` to now.
inline double MsSince(SteadyTime start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

}  // namespace scenepose
