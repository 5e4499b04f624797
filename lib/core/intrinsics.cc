#include "core/intrinsics.h"

#include <cmath>
#include <string>

#include "absl/strings/str_cat.h"

namespace scenepose {
namespace {
constexpr int kMaxImageSide = 8192;
}  // namespace

absl::Status Intrinsics::Validate() const {
  for (auto [name, v] : {std::pair<const char*, double>{"fx", fx}, {"fy", fy}}) {
    if (!std::isfinite(v) || v <= 0.0) {
      return absl::InvalidArgumentError(
          absl::StrCat("intrinsics: ", name, " = ", v, "; expected a finite value > 0 pixels"));
    }
  }
  for (auto [name, v] : {std::pair<const char*, double>{"cx", cx}, {"cy", cy}}) {
    if (!std::isfinite(v)) {
      return absl::InvalidArgumentError(
          absl::StrCat("intrinsics: ", name, " = ", v, "; expected a finite value in pixels"));
    }
  }
  if (width <= 0 || height <= 0 || width > kMaxImageSide || height > kMaxImageSide) {
    return absl::InvalidArgumentError(absl::StrCat("intrinsics: size ", width, " x ", height,
                                                   "; expected 1..", kMaxImageSide,
                                                   " pixels per side"));
  }
  return absl::OkStatus();
}

Intrinsics Intrinsics::Scaled(double s) const {
  Intrinsics k = *this;
  k.fx *= s;
  k.fy *= s;
  // Pixel centres: u' + 0.5 = s * (u + 0.5).
  k.cx = s * (cx + 0.5) - 0.5;
  k.cy = s * (cy + 0.5) - 0.5;
  k.width = static_cast<int>(std::lround(width * s));
  k.height = static_cast<int>(std::lround(height * s));
  return k;
}

}  // namespace scenepose
