// The project's own procedural rigid objects (metres, centred on their bounding box),
// with colours. The first cut of the object set: textureless LN-66-like parts (a truss
// 'link' and a cubic 'node') and two hand tools (hammer, drill), as in ISRR'15 / ICRA'16.
#pragma once

#include <string>
#include <vector>

#include "core/geometry_types.h"

namespace scenepose {

struct ProceduralObject {
  int id = 0;            ///< BOP obj_id
  std::string name;
  Mesh mesh;             ///< closed, metres, origin at the bounding-box centre
  bool symmetric = false;  ///< has a discrete rotational symmetry
};

Mesh MakeLink();    ///< square truss beam, 0.055 x 0.055 x 0.24 m
Mesh MakeNode();    ///< cubic connector with a boss on each face, 0.055 m across
Mesh MakeHammer();  ///< wooden handle with a steel head, 0.30 m long
Mesh MakeDrill();   ///< cordless drill: body, chuck, grip and battery, 0.19 m long

/// Ids 1..4: link, node, hammer, drill.
std::vector<ProceduralObject> ProceduralObjectSet();

/// Moves the mesh so its bounding-box centre is the origin.
void CentreOnBoundingBox(Mesh* mesh);

}  // namespace scenepose
