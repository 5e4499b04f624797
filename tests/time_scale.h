// The tests' deadlines and waits, scaled for slow builds instead of failing on the clock: a
// sanitizer build runs several times slower than release. The factor is SCENEPOSE_TIME_SCALE
// from the environment when it is a number in (0, 1000) (a machine slower still), else 5 in a
// binary built with AddressSanitizer, else 1.
#pragma once

#include <chrono>
#include <cstdlib>

namespace scenepose::testing {

inline double TimeScale() {
  if (const char* s = std::getenv("SCENEPOSE_TIME_SCALE")) {
    char* end = nullptr;
    const double v = std::strtod(s, &end);
    if (end != s && v > 0 && v < 1000) return v;
  }
#if defined(__SANITIZE_ADDRESS__)
  return 5.0;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
  return 5.0;
#else
  return 1.0;
#endif
#else
  return 1.0;
#endif
}

/// `d` times TimeScale().
template <class Duration>
Duration Scaled(Duration d) {
  return std::chrono::duration_cast<Duration>(d * TimeScale());
}

/// A count of polls (each a fixed sleep) times TimeScale().
inline int ScaledPolls(int n) { return static_cast<int>(n * TimeScale()); }

/// A gRPC deadline `d` (scaled) from now.
template <class Duration>
std::chrono::system_clock::time_point DeadlineIn(Duration d) {
  return std::chrono::system_clock::now() +
         std::chrono::duration_cast<std::chrono::system_clock::duration>(Scaled(d));
}

}  // namespace scenepose::testing
