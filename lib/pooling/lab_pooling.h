// LAB colour pooling domain (ISRR'15 Sec. 3.1.1, Eq. 3): level k divides each CIE L*a*b*
// channel into k equal bins, so levels 1..4 give sum k^3 = 100 pooling regions; a point
// falls in exactly one region per level.
#pragma once

#include <vector>

#include "core/geometry_types.h"
#include "core/image.h"

namespace scenepose {

constexpr int kMaxLabLevels = 8;

/// Number of pooling regions of `levels` levels: sum_{k=1..levels} k^3.
int LabRegionCount(int levels);

/// CIE L*a*b* (D65 white, sRGB input): L in [0, 100], a and b roughly in [-128, 127].
Vec3f RgbToLab(const Rgb8& c);

/// The region index (in [0, LabRegionCount(levels))) of `lab` at every level 1..levels,
/// written to out[0..levels-1]. L spans [0, 100], a and b [-128, 128); values outside clamp.
void LabRegions(const Vec3f& lab, int levels, int* out);

}  // namespace scenepose
