// Procedural textures for the textured household objects (ICARCV'14 setting): rich, distinct
// label-like images (blocks, discs, stripes, rows of glyph-like marks) so SIFT has corners to
// match, baked into dense per-vertex colour so the renderer (and PLY files) carry them.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>

#include "core/geometry_types.h"
#include "core/image.h"

namespace scenepose {

/// A `width` x `height` label texture; every seed gives a different design.
ColorImage MakeLabelTexture(int width, int height, uint64_t seed);

/// A box whose faces are grids of about `spacing` metres, coloured from one texture per face
/// (seeded from `seed`). Outward counter-clockwise faces, centred at `pose`'s origin.
Mesh MakeTexturedBox(const Eigen::Vector3f& size,
                     const Eigen::Isometry3f& pose,
                     uint64_t seed,
                     float spacing = 0.0015f);

/// A capped cylinder along z with a wrap-around label on its side and plain-coloured caps.
Mesh MakeTexturedCylinder(float radius,
                          float length,
                          const Eigen::Isometry3f& pose,
                          uint64_t seed,
                          float spacing = 0.0015f);

}  // namespace scenepose
