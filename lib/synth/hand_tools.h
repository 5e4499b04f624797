// Ten procedural hand tools for the JHUScene-50 setting (ICRA'16), with look-alike pairs:
// two cordless drills, a claw hammer and a mallet. Metres, centred on the bounding box.
#pragma once

#include "core/geometry_types.h"

namespace scenepose {

Mesh MakeHammer();       ///< wooden handle, steel head with face and claw, 0.30 m
Mesh MakeDrill();        ///< orange cordless drill: body, chuck, grip, battery, 0.19 m
Mesh MakeDrillB();       ///< look-alike drill: longer blue body, slimmer grip, flat battery
Mesh MakeMallet();       ///< look-alike of the hammer: round rubber head on a wooden handle
Mesh MakeScrewdriver();  ///< coaxial handle and shaft: symmetric about its z axis
Mesh MakeWrench();       ///< flat open-ended spanner
Mesh MakePliers();       ///< two handles meeting at a jaw
Mesh MakeSander();       ///< palm sander: body, round pad, knob
Mesh MakeClamp();        ///< C-clamp with its screw
Mesh MakeTapeMeasure();  ///< case with a belt clip and tape tip

}  // namespace scenepose
