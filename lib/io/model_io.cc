// Models read and written through io/point_files (no PCL): PLY meshes and points, PCD points.
#include "io/model_io.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <memory>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "io/image_io.h"
#include "io/mesh_import.h"
#include "io/point_files.h"

namespace scenepose {
namespace {

const PointField* FindEither(const PointTable& t, const char* a, const char* b) {
  const PointField* f = t.Find(a);
  return f != nullptr ? f : t.Find(b);
}

uint8_t Channel(double v) {
  return static_cast<uint8_t>(std::isfinite(v) ? std::clamp(v, 0.0, 255.0) : 0.0);
}

absl::StatusOr<OrientedPoints> FromTable(const PointTable& t,
                                         double scale,
                                         const std::string& path) {
  const PointField* fx = t.Find("x");
  const PointField* fy = t.Find("y");
  const PointField* fz = t.Find("z");
  if (fx == nullptr || fy == nullptr || fz == nullptr) {
    return absl::InvalidArgumentError(path + ": model has no x, y, z fields");
  }
  for (const auto* f : {fx, fy, fz}) {
    if (f->type != 'F')
      return absl::InvalidArgumentError(path + ": coordinates must be float or double");
  }
  // PCD names normals normal_x.., PLY nx..; PCD packs colours in rgb / rgba, PLY has red..
  const PointField* nx = FindEither(t, "normal_x", "nx");
  const PointField* ny = FindEither(t, "normal_y", "ny");
  const PointField* nz = FindEither(t, "normal_z", "nz");
  const bool normals = nx && ny && nz;
  const PointField* packed = t.PackedColour();
  const PointField* red = t.Find("red");
  const PointField* green = t.Find("green");
  const PointField* blue = t.Find("blue");
  const bool channels = packed == nullptr && red && green && blue;
  const size_t n = t.size();
  OrientedPoints out;
  out.points.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    // In float, as the values are stored (and as PCL's reader gave them to us before): a model
    // read twice, or by an older build, gives the same surface samples to the last bit.
    const Vec3f v(static_cast<float>(t.Get(*fx, i)), static_cast<float>(t.Get(*fy, i)),
                  static_cast<float>(t.Get(*fz, i)));
    if (!v.allFinite()) {
      return absl::InvalidArgumentError(path + ": model holds a non-finite point");
    }
    out.points.push_back(v * static_cast<float>(scale));
    if (normals) {
      const Vec3f m = Eigen::Vector3d(t.Get(*nx, i), t.Get(*ny, i), t.Get(*nz, i)).cast<float>();
      const float len = m.norm();
      out.normals.push_back(std::isfinite(len) && len > 1e-12f ? Vec3f(m / len) : Vec3f(0, 0, 1));
    }
    if (packed != nullptr) {
      out.colors.push_back(t.Colour(*packed, i));
    } else if (channels) {
      out.colors.push_back(
          Rgb8{Channel(t.Get(*red, i)), Channel(t.Get(*green, i)), Channel(t.Get(*blue, i))});
    }
  }
  if (out.points.empty()) return absl::InvalidArgumentError(path + ": model has no points");
  return out;
}

// PLY texture coordinates: BOP's texture_u / texture_v, else s / t; false when none.
bool ReadUvs(const PointTable& t, std::vector<Eigen::Vector2f>* uvs) {
  const PointField* u = FindEither(t, "texture_u", "s");
  const PointField* v = FindEither(t, "texture_v", "t");
  if (u == nullptr || v == nullptr) return false;
  uvs->resize(t.size());
  for (size_t i = 0; i < t.size(); ++i)
    (*uvs)[i] = Eigen::Vector2f(static_cast<float>(t.Get(*u, i)), static_cast<float>(t.Get(*v, i)));
  return true;
}

// A textured PLY (MeshLab's and BOP's layout): per-vertex texture_u / texture_v and a
// "comment TextureFile NAME" line, NAME relative to the PLY's folder.
absl::Status AttachPlyTexture(const PlyData& ply, const std::string& path, ModelGeometry* g) {
  std::string texture_file;
  for (const std::string& c : ply.comments) {
    if (absl::StartsWithIgnoreCase(c, "TextureFile ")) texture_file = c.substr(12);
  }
  std::vector<Eigen::Vector2f> uvs;
  const bool has_uvs = ReadUvs(ply.vertices, &uvs);
  if (!has_uvs && texture_file.empty()) return absl::OkStatus();
  if (texture_file.empty()) {
    return absl::InvalidArgumentError(
        path +
        ": has texture coordinates but names no texture (a 'comment TextureFile NAME' "
        "header line)");
  }
  if (!has_uvs) {
    return absl::InvalidArgumentError(
        path + ": names the texture " + texture_file +
        " but its vertices carry no texture_u / texture_v (per-face texcoord lists are not read: "
        "split the vertices at the seams, e.g. MeshLab's 'Convert PerWedge UV into PerVertex "
        "UV')");
  }
  if (!g->is_mesh()) return absl::OkStatus();  // a textured point set: its colours stand
  const std::string file =
      (std::filesystem::path(path).parent_path() / texture_file).lexically_normal().string();
  auto tex = ReadColorImage(file);
  if (!tex.ok()) {
    return absl::InvalidArgumentError(path + ": its texture " + texture_file + " cannot be read (" +
                                      std::string(tex.status().message()) + ")");
  }
  if (tex->empty())
    return absl::InvalidArgumentError(path + ": its texture " + texture_file + " is empty");
  g->mesh.uvs = std::move(uvs);
  g->mesh.texture = std::make_shared<const ColorImage>(*std::move(tex));
  if (!g->mesh.has_colors()) {
    g->mesh.BakeTextureColors();
    g->points.colors = g->mesh.colors;
  }
  return absl::OkStatus();
}

}  // namespace

bool IsModelFile(const std::string& path) {
  return absl::EndsWithIgnoreCase(path, ".ply") || absl::EndsWithIgnoreCase(path, ".pcd") ||
         IsImportedMeshFile(path);
}

absl::StatusOr<ModelGeometry> LoadModel(const std::string& path,
                                        double metres_per_unit,
                                        uint64_t max_file_bytes) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return absl::NotFoundError("model file not found: " + path);
  }
  const uintmax_t file_bytes = std::filesystem::file_size(path, ec);
  if (ec) return absl::NotFoundError("cannot read the size of model file " + path);
  if (file_bytes > max_file_bytes) {
    return absl::ResourceExhaustedError(
        absl::StrCat(path, ": is ", file_bytes, " bytes (", file_bytes >> 20,
                     " MiB); model files may hold at most ", max_file_bytes, " bytes here (",
                     max_file_bytes >> 20, " MiB)"));
  }
  if (!std::isfinite(metres_per_unit) || metres_per_unit <= 0.0) {
    return absl::InvalidArgumentError(
        absl::StrCat("model units: ", metres_per_unit, " metres per unit; expected > 0"));
  }
  ModelGeometry g;
  if (absl::EndsWithIgnoreCase(path, ".pcd")) {
    auto t = ReadPcd(path);
    if (!t.ok()) return t.status();
    g.sensor_origin = t->viewpoint * static_cast<float>(metres_per_unit);
    auto pts = FromTable(*t, metres_per_unit, path);
    if (!pts.ok()) return pts.status();
    g.points = *std::move(pts);
    return g;
  }
  if (IsImportedMeshFile(path)) return ImportMesh(path, metres_per_unit);
  if (!absl::EndsWithIgnoreCase(path, ".ply")) {
    return absl::InvalidArgumentError(
        path + ": unknown model format; expected .ply, .pcd, .obj, .gltf, .glb or .stl");
  }
  auto ply = ReadPly(path);
  if (!ply.ok()) return ply.status();
  auto pts = FromTable(ply->vertices, metres_per_unit, path);
  if (!pts.ok()) return pts.status();
  g.points = *std::move(pts);
  for (const auto& v : ply->faces) {  // indices were checked against the vertex count
    for (size_t k = 2; k < v.size(); ++k)
      g.mesh.triangles.push_back({v[0], v[k - 1], v[k]});  // fan
  }
  if (!g.mesh.triangles.empty()) {
    g.mesh.vertices = g.points.points;
    g.mesh.normals = g.points.normals;
    g.mesh.colors = g.points.colors;
  }
  const absl::Status textured = AttachPlyTexture(*ply, path, &g);
  if (!textured.ok()) return textured;
  return g;
}

absl::Status SaveMeshPly(const std::string& path, const Mesh& mesh, double metres_per_unit) {
  const float inv = static_cast<float>(1.0 / metres_per_unit);
  const bool normals = mesh.normals.size() == mesh.vertices.size();
  PlyData ply;
  PointTable& t = ply.vertices;
  for (const char* f : {"x", "y", "z"}) t.AddField(f, 'F', 4);
  if (normals)
    for (const char* f : {"nx", "ny", "nz"}) t.AddField(f, 'F', 4);
  for (const char* f : {"red", "green", "blue"}) t.AddField(f, 'U', 1);  // BOP's vertex layout
  const bool textured = mesh.has_texture();
  if (textured) {  // BOP's and MeshLab's: per-vertex UVs, the texture beside the PLY
    for (const char* f : {"texture_u", "texture_v"}) t.AddField(f, 'F', 4);
    const std::filesystem::path png = std::filesystem::path(path).replace_extension(".png");
    const absl::Status written = WriteColorPng(png.string(), *mesh.texture);
    if (!written.ok()) return written;
    ply.comments.push_back("TextureFile " + png.filename().string());
  }
  t.width = static_cast<uint32_t>(mesh.vertices.size());
  t.data.resize(t.size() * t.point_step);
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    uint8_t* p = t.data.data() + i * t.point_step;
    const Vec3f v = mesh.vertices[i] * inv;
    std::memcpy(p, v.data(), 12);
    if (normals) std::memcpy(p + 12, mesh.normals[i].data(), 12);
    const Rgb8 c = mesh.has_colors() ? mesh.colors[i] : Rgb8{200, 200, 200};
    const uint8_t rgb[3] = {c.r, c.g, c.b};
    std::memcpy(p + (normals ? 24 : 12), rgb, 3);
    if (textured) std::memcpy(p + (normals ? 27 : 15), mesh.uvs[i].data(), 8);
  }
  for (const auto& tri : mesh.triangles) ply.faces.push_back({tri[0], tri[1], tri[2]});
  return WritePlyBinary(path, ply);
}

absl::StatusOr<OrientedPoints> LoadOrientedPointsPcd(const std::string& path) {
  auto g = LoadModel(path, 1.0);
  if (!g.ok()) return g.status();
  if (!g->points.has_normals()) return absl::InvalidArgumentError(path + ": points lack normals");
  return std::move(g->points);
}

absl::Status SaveOrientedPointsPcd(const std::string& path,
                                   const OrientedPoints& pts,
                                   const Vec3f& sensor_origin) {
  PointTable t;
  for (const char* f : {"x", "y", "z", "normal_x", "normal_y", "normal_z", "curvature"})
    t.AddField(f, 'F', 4);
  t.width = static_cast<uint32_t>(pts.size());
  t.viewpoint = sensor_origin;
  t.data.assign(t.size() * t.point_step, 0);
  for (size_t i = 0; i < pts.size(); ++i) {
    uint8_t* p = t.data.data() + i * t.point_step;
    std::memcpy(p, pts.points[i].data(), 12);
    const Vec3f n = pts.has_normals() ? pts.normals[i] : Vec3f(0, 0, 1);
    std::memcpy(p + 12, n.data(), 12);
  }
  return WritePcdBinary(path, t);
}

}  // namespace scenepose
