#include "io/mesh_import.h"

#include <assimp/BaseImporter.h>
#include <assimp/material.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <assimp/Importer.hpp>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "io/image_io.h"

namespace scenepose {
namespace fs = std::filesystem;

bool IsImportedMeshFile(const std::string& path) {
  const std::string ext = absl::AsciiStrToLower(fs::path(path).extension().string());
  return ext == ".obj" || ext == ".gltf" || ext == ".glb" || ext == ".stl";
}

namespace {

absl::Status Bad(const std::string& path, const std::string& why) {
  return absl::InvalidArgumentError(path + ": " + why);
}

// The diffuse texture a material names ("" when none): glTF 2's base colour, else diffuse.
std::string TextureOf(const aiMaterial& m) {
  aiString name;
  for (aiTextureType type : {aiTextureType_BASE_COLOR, aiTextureType_DIFFUSE}) {
    if (m.GetTextureCount(type) > 0 && m.GetTexture(type, 0, &name) == AI_SUCCESS)
      return name.C_Str();
  }
  return "";
}

// The texture `name` of the scene: embedded ("*0", or a GLB's image) or a file beside `path`.
absl::StatusOr<ColorImage> ReadTexture(const aiScene& scene,
                                       const std::string& name,
                                       const std::string& path) {
  if (const aiTexture* t = scene.GetEmbeddedTexture(name.c_str())) {
    if (t->mHeight == 0) {  // compressed (PNG, JPEG): mWidth bytes
      auto img = DecodeColorImage(
          std::string(reinterpret_cast<const char*>(t->pcData), static_cast<size_t>(t->mWidth)));
      if (!img.ok())
        return Bad(
            path, "its embedded texture cannot be decoded: " + std::string(img.status().message()));
      return img;
    }
    ColorImage img(static_cast<int>(t->mWidth), static_cast<int>(t->mHeight));
    for (size_t i = 0; i < img.data.size(); ++i)
      img.data[i] = Rgb8{t->pcData[i].r, t->pcData[i].g, t->pcData[i].b};
    return img;
  }
  const fs::path file = fs::path(path).parent_path() / fs::path(name).lexically_normal();
  auto img = ReadColorImage(file.string());
  if (!img.ok())
    return Bad(path, "its texture " + name + " cannot be read (" +
                         std::string(img.status().message()) + ")");
  return img;
}

// Keeps only the importers of the formats read here. When the importer of a file's extension
// refuses it, Assimp guesses the format from the content and tries any other; its PLY importer
// then hangs on a malformed header (model_fuzz found a PLY header named .glb that took over 12
// s). The importers removed are Assimp's own objects, deleted here (UnregisterLoader does not).
void KeepOnlyOurFormats(Assimp::Importer* importer) {
  std::vector<Assimp::BaseImporter*> others;
  for (size_t i = 0; i < importer->GetImporterCount(); ++i) {
    const aiImporterDesc* d = importer->GetImporterInfo(i);
    bool ours = false;
    if (d != nullptr && d->mFileExtensions != nullptr) {
      for (absl::string_view ext : absl::StrSplit(d->mFileExtensions, ' ', absl::SkipEmpty()))
        ours = ours || ext == "obj" || ext == "gltf" || ext == "glb" || ext == "stl";
    }
    if (!ours) others.push_back(importer->GetImporter(i));
  }
  for (Assimp::BaseImporter* other : others) {
    if (importer->UnregisterLoader(other) == AI_SUCCESS) delete other;
  }
}

uint32_t U32At(const std::string& b, size_t at) {
  uint32_t v = 0;
  std::memcpy(&v, b.data() + at, 4);  // GLB is little endian, as this machine
  return v;
}

// Assimp allocates what a GLB's chunks and a glTF's buffers declare before it reads them: a
// 1 kB GLB whose JSON chunk claimed 4.2 GB took a 4.2 GB allocation (model_fuzz). The declared
// sizes are checked against the bytes that can back them first.
absl::Status CheckGltfSizes(const std::string& path, bool binary) {
  std::ifstream in(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), {});
  std::string json_text = bytes;
  uint64_t bin_chunk = 0;
  if (binary) {
    if (bytes.size() < 20 || bytes.compare(0, 4, "glTF") != 0)
      return Bad(path, "not a GLB file (no 'glTF' magic)");
    if (U32At(bytes, 4) != 2) return Bad(path, "GLB version is not 2");
    if (U32At(bytes, 8) != bytes.size())
      return Bad(path, absl::StrCat("GLB header states ", U32At(bytes, 8), " bytes; the file has ",
                                    bytes.size()));
    const uint64_t json_len = U32At(bytes, 12);
    if (bytes.compare(16, 4, "JSON") != 0 || 20 + json_len > bytes.size())
      return Bad(path, "GLB's first chunk is not JSON or runs past the file");
    json_text = bytes.substr(20, json_len);
    const uint64_t next = 20 + json_len;
    if (next + 8 <= bytes.size()) {
      bin_chunk = U32At(bytes, next);
      if (next + 8 + bin_chunk > bytes.size())
        return Bad(path, "GLB's BIN chunk runs past the file");
    }
  }
  const nlohmann::json j = nlohmann::json::parse(json_text, nullptr, false);
  if (!j.is_object()) return Bad(path, "its glTF JSON does not parse");
  const auto buffers = j.find("buffers");
  if (buffers == j.end() || !buffers->is_array()) return absl::OkStatus();  // Assimp decides
  for (const auto& b : *buffers) {
    if (!b.is_object() || !b.contains("byteLength") || !b["byteLength"].is_number_unsigned())
      return Bad(path, "a glTF buffer without a byteLength");
    const uint64_t declared = b["byteLength"].get<uint64_t>();
    uint64_t backed = bin_chunk;  // a GLB's buffer without a uri: the BIN chunk
    if (b.contains("uri") && b["uri"].is_string()) {
      const std::string uri = b["uri"].get<std::string>();
      if (uri.rfind("data:", 0) == 0) {
        backed = uri.size() * 3 / 4 + 3;
      } else {
        std::error_code ec;
        backed = fs::file_size(fs::path(path).parent_path() / uri, ec);
        if (ec) return Bad(path, "its glTF buffer " + uri + " cannot be read");
      }
    }
    if (declared > backed)
      return Bad(path, absl::StrCat("a glTF buffer declares ", declared, " bytes, more than its ",
                                    backed, " bytes of data"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<ModelGeometry> ImportMesh(const std::string& path, double metres_per_unit) {
  const std::string ext = absl::AsciiStrToLower(fs::path(path).extension().string());
  if (ext == ".gltf" || ext == ".glb") {
    const absl::Status sizes = CheckGltfSizes(path, ext == ".glb");
    if (!sizes.ok()) return sizes;
  }
  Assimp::Importer importer;
  KeepOnlyOurFormats(&importer);
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE,
                              aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  const aiScene* scene = importer.ReadFile(
      path, aiProcess_Triangulate | aiProcess_JoinIdenticalVertices | aiProcess_SortByPType |
                aiProcess_PreTransformVertices | aiProcess_ValidateDataStructure);
  if (scene == nullptr || scene->mRootNode == nullptr ||
      (scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE) != 0) {
    return Bad(path, absl::StrCat("not a readable mesh (", importer.GetErrorString(), ")"));
  }
  const float scale = static_cast<float>(metres_per_unit);
  // One texture per model: every textured mesh of the file must name the same one.
  std::string texture_name;
  bool any_untextured = false;
  for (unsigned i = 0; i < scene->mNumMeshes; ++i) {
    const aiMesh& m = *scene->mMeshes[i];
    const std::string t = m.mMaterialIndex < scene->mNumMaterials && m.HasTextureCoords(0)
                              ? TextureOf(*scene->mMaterials[m.mMaterialIndex])
                              : "";
    if (t.empty()) {
      any_untextured = true;
    } else if (texture_name.empty()) {
      texture_name = t;
    } else if (t != texture_name) {
      return Bad(path, "uses more than one texture (" + texture_name + ", " + t +
                           "); scenepose reads one per model: bake them into one atlas");
    }
  }
  ModelGeometry g;
  Mesh& mesh = g.mesh;
  bool normals = true, colors = true;
  for (unsigned i = 0; i < scene->mNumMeshes; ++i) {
    const aiMesh& m = *scene->mMeshes[i];
    normals = normals && m.HasNormals();
    colors = colors && m.HasVertexColors(0);
  }
  for (unsigned i = 0; i < scene->mNumMeshes; ++i) {
    const aiMesh& m = *scene->mMeshes[i];
    const int32_t offset = static_cast<int32_t>(mesh.vertices.size());
    aiColor3D diffuse(0.7f, 0.7f, 0.7f);
    if (m.mMaterialIndex < scene->mNumMaterials)
      scene->mMaterials[m.mMaterialIndex]->Get(AI_MATKEY_COLOR_DIFFUSE, diffuse);
    for (unsigned v = 0; v < m.mNumVertices; ++v) {
      const Vec3f p(m.mVertices[v].x, m.mVertices[v].y, m.mVertices[v].z);
      if (!p.allFinite()) return Bad(path, "holds a non-finite vertex");
      mesh.vertices.push_back(p * scale);
      if (normals) {
        Vec3f n(m.mNormals[v].x, m.mNormals[v].y, m.mNormals[v].z);
        const float len = n.norm();
        mesh.normals.push_back(std::isfinite(len) && len > 1e-12f ? Vec3f(n / len)
                                                                  : Vec3f(0, 0, 1));
      }
      if (!texture_name.empty()) {
        mesh.uvs.push_back(m.HasTextureCoords(0)
                               ? Eigen::Vector2f(m.mTextureCoords[0][v].x, m.mTextureCoords[0][v].y)
                               : Eigen::Vector2f::Zero());
      }
      auto channel = [](float x) {
        return static_cast<uint8_t>(std::clamp(std::isfinite(x) ? x : 0.f, 0.f, 1.f) * 255.f +
                                    0.5f);
      };
      if (colors) {
        const aiColor4D& c = m.mColors[0][v];
        mesh.colors.push_back(Rgb8{channel(c.r), channel(c.g), channel(c.b)});
      } else {
        mesh.colors.push_back(Rgb8{channel(diffuse.r), channel(diffuse.g), channel(diffuse.b)});
      }
    }
    for (unsigned f = 0; f < m.mNumFaces; ++f) {
      const aiFace& face = m.mFaces[f];
      if (face.mNumIndices != 3) continue;  // points and lines were removed; be safe
      mesh.triangles.push_back({offset + static_cast<int32_t>(face.mIndices[0]),
                                offset + static_cast<int32_t>(face.mIndices[1]),
                                offset + static_cast<int32_t>(face.mIndices[2])});
    }
  }
  if (mesh.triangles.empty()) return Bad(path, "holds no triangles");
  if (!texture_name.empty()) {
    if (any_untextured)
      return Bad(path, "textures some of its meshes (" + texture_name +
                           ") and not others; scenepose reads one texture for the whole model");
    auto tex = ReadTexture(*scene, texture_name, path);
    if (!tex.ok()) return tex.status();
    if (tex->empty()) return Bad(path, "its texture " + texture_name + " is empty");
    mesh.texture = std::make_shared<const ColorImage>(*std::move(tex));
    mesh.BakeTextureColors();
  }
  g.points.points = mesh.vertices;
  g.points.normals = mesh.normals;
  g.points.colors = mesh.colors;
  return g;
}

}  // namespace scenepose
