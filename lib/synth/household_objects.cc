#include "synth/household_objects.h"

#include "synth/mesh_builder.h"
#include "synth/textures.h"

namespace scenepose {

std::vector<HouseholdObject> MakeHouseholdObjects() {
  struct BoxSpec {
    const char* name;
    float x, y, z;
  };
  struct CylSpec {
    const char* name;
    float r, h;
  };
  const BoxSpec boxes[] = {
      {"cereal_box", 0.19f, 0.065f, 0.27f}, {"tea_box", 0.13f, 0.075f, 0.07f},
      {"cracker_box", 0.16f, 0.06f, 0.21f}, {"book", 0.15f, 0.22f, 0.03f},
      {"tissue_box", 0.23f, 0.12f, 0.09f},  {"juice_carton", 0.07f, 0.07f, 0.20f}};
  const CylSpec cylinders[] = {{"soup_can", 0.034f, 0.10f},
                               {"coffee_tin", 0.05f, 0.14f},
                               {"chips_tube", 0.038f, 0.23f},
                               {"spice_jar", 0.025f, 0.09f}};
  std::vector<HouseholdObject> out;
  uint64_t seed = 1000;
  for (const auto& b : boxes)
    out.push_back({b.name, MakeTexturedBox({b.x, b.y, b.z}, At(0, 0, 0), seed++)});
  for (const auto& c : cylinders)
    out.push_back({c.name, MakeTexturedCylinder(c.r, c.h, At(0, 0, 0), seed++)});
  return out;
}

}  // namespace scenepose
