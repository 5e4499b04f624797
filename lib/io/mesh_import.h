// Meshes in the formats people have, read with Debian's Assimp (libassimp-dev): Wavefront OBJ
// (+ MTL), glTF 2 (.gltf with its buffers, or binary .glb with embedded images) and STL. One
// model per file: every mesh of the file's scene, node transforms applied, merged into one;
// UVs and the diffuse (base colour) texture kept, per-vertex colours when the file has them.
// PLY and PCD stay with io/point_files (model_io.h reads them all).
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "io/model_io.h"

namespace scenepose {

/// Whether Assimp reads `path` here (by its extension: .obj, .gltf, .glb, .stl).
bool IsImportedMeshFile(const std::string& path);

/// Reads a mesh file, scaling coordinates by `metres_per_unit` (glTF is metres by its
/// specification; OBJ and STL carry no units). INVALID_ARGUMENT, naming the file, for a file
/// Assimp cannot read, a scene without triangles, non-finite vertices, a texture that is
/// missing or unreadable, or more than one texture (scenepose reads one per model). Reached
/// through LoadModel, which has checked that the file exists and bounded its size.
absl::StatusOr<ModelGeometry> ImportMesh(const std::string& path, double metres_per_unit);

}  // namespace scenepose
