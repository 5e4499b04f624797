// Textured household objects for the ICARCV'14 setting: boxes and cylinders with distinct
// procedural labels (dense per-vertex colour), metres, centred.
#pragma once

#include <string>
#include <vector>

#include "core/geometry_types.h"

namespace scenepose {

struct HouseholdObject {
  std::string name;
  Mesh mesh;
};

/// Ten objects: six boxes (cereal, tea, crackers, book, tissues, juice) and four cylinders
/// (soup can, coffee tin, chips tube, spice jar), each with its own label design.
std::vector<HouseholdObject> MakeHouseholdObjects();

}  // namespace scenepose
