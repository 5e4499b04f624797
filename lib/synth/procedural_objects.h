// The project's own procedural rigid objects (metres, centred on their bounding box), in the
// sets the papers test: `ln66` (textureless truss 'link' and cubic 'node', ISRR'15),
// `jhuscene` (ten hand tools with look-alike pairs, ICRA'16), `textured` (household boxes and
// cylinders with rich labels, ICARCV'14). Object ids are fixed across sets, so `all` is
// their union.
#pragma once

#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry_types.h"

namespace scenepose {

struct ProceduralObject {
  int id = 0;  ///< BOP obj_id, stable across sets
  std::string name;
  std::string set;  ///< "ln66", "jhuscene" or "textured"
  Mesh mesh;        ///< closed, metres, origin at the bounding-box centre
  /// Rotations (other than the identity) that map the object onto itself.
  std::vector<Eigen::Isometry3d> symmetries;
  /// Axis of a continuous rotational symmetry through the origin, if any.
  std::optional<Eigen::Vector3d> symmetry_axis;
  bool symmetric() const { return !symmetries.empty() || symmetry_axis.has_value(); }
};

Mesh MakeLink();  ///< square truss beam, 0.055 x 0.055 x 0.24 m
Mesh MakeNode();  ///< cubic connector with a boss on each face, 0.055 m across

/// The set by name: "ln66", "jhuscene", "textured", "all", "desk" (the clutter benchmark's
/// eight known objects: hammer, drill, sander, tape measure, cereal box, tea box, soup can,
/// chips tube) or "demo" (ids 1-4: link, node, hammer, drill; the demo and the unit tests).
/// INVALID_ARGUMENT otherwise.
absl::StatusOr<std::vector<ProceduralObject>> ProceduralObjects(const std::string& set);
/// The "demo" set: ids 1..4 (link, node, hammer, drill).
std::vector<ProceduralObject> ProceduralObjectSet();

/// Moves the mesh so its bounding-box centre is the origin.
void CentreOnBoundingBox(Mesh* mesh);

/// The 23 non-identity rotations mapping an axis-aligned cube onto itself.
std::vector<Eigen::Isometry3d> CubeSymmetries();

}  // namespace scenepose
