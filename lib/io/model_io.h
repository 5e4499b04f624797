// Object model files: PLY meshes (optionally with normals, vertex colours or a UV texture), PCD /
// PLY point models, and OBJ, glTF / GLB and STL meshes. Files may be in metres or millimetres;
// lib works in metres.
#pragma once

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "core/geometry_types.h"

namespace scenepose {

/// A model as read from disk: a mesh (empty for point-only models) and its points.
struct ModelGeometry {
  Mesh mesh;              ///< triangles; empty for point-only models (PCD, PLY without faces)
  OrientedPoints points;  ///< the file's vertices / points, with normals and colours if present
  /// Where the recording sensor was, in the model frame (PCD VIEWPOINT; origin otherwise).
  Vec3f sensor_origin = Vec3f::Zero();
  bool is_mesh() const { return !mesh.triangles.empty(); }
};

/// Whether LoadModel reads `path`, by its extension: .ply, .pcd, and through Assimp
/// (io/mesh_import.h) .obj, .gltf, .glb, .stl.
bool IsModelFile(const std::string& path);

/// The largest model file LoadModel reads unless told otherwise: 1 GiB, a mesh of tens of
/// millions of triangles. The server's --max-model-mb sets the bound of the bundles it loads;
/// the offline tools read up to this default, the server's too, so whatever they train loads
/// in a server started with its defaults.
inline constexpr uint64_t kDefaultMaxModelFileBytes = uint64_t{1} << 30;

/// Reads a PLY (mesh or points; a textured PLY's texture_u / texture_v and its
/// "comment TextureFile NAME" image too), PCD (points), OBJ, glTF / GLB or STL (meshes with
/// their UV texture, io/mesh_import.h) model, scaling coordinates by
/// `metres_per_unit` (1 for metres, 0.001 for millimetres). NOT_FOUND for a missing file,
/// INVALID_ARGUMENT for an unreadable, empty or non-finite one, RESOURCE_EXHAUSTED for a file
/// larger than `max_file_bytes` (refused before it is read, in every format; the message gives
/// both sizes and the caller names what sets the bound).
absl::StatusOr<ModelGeometry> LoadModel(const std::string& path,
                                        double metres_per_unit,
                                        uint64_t max_file_bytes = kDefaultMaxModelFileBytes);

/// Writes a mesh as binary PLY with normals and vertex colours when present, coordinates
/// divided by `metres_per_unit` (BOP models: 0.001, millimetres).
absl::Status SaveMeshPly(const std::string& path, const Mesh& mesh, double metres_per_unit);

/// Reads / writes oriented points as binary PCD (metres) with normal fields.
absl::StatusOr<OrientedPoints> LoadOrientedPointsPcd(const std::string& path);
absl::Status SaveOrientedPointsPcd(const std::string& path,
                                   const OrientedPoints& points,
                                   const Vec3f& sensor_origin = Vec3f::Zero());

}  // namespace scenepose
