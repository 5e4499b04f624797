// libFuzzer entry point over object model files: the first input byte picks the format (PLY,
// PCD, OBJ, glTF, GLB, STL) and the rest is the file, read by LoadModel (io/model_io.h: our
// PLY / PCD reader, Assimp for the mesh formats). Every call must return OK, with a model
// that is usable (triangle indices in range, texture coordinates with a texture, finite
// vertices), or an error status: no crash, no sanitizer report, no leak, no allocation beyond
// libFuzzer's limits.
//
// SCENEPOSE_FUZZ_WRITE_SEEDS=DIR ./model_fuzz writes a seed corpus (a small coloured box in
// every format, a textured PLY whose image is missing, a glTF with an embedded image) to DIR
// and exits.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "absl/strings/escaping.h"
#include "io/image_io.h"
#include "io/model_io.h"

namespace {

namespace fs = std::filesystem;
using namespace scenepose;

const char* const kExtensions[] = {".ply", ".pcd", ".obj", ".gltf", ".glb", ".stl"};
constexpr int kFormats = 6;

fs::path Scratch() {
  static const fs::path dir =
      fs::temp_directory_path() / ("scenepose_model_fuzz_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir;
}

void CheckUsable(const ModelGeometry& g) {
  const Mesh& m = g.mesh;
  const size_t n = m.vertices.size();
  for (const auto& t : m.triangles)
    for (int k : t)
      if (k < 0 || static_cast<size_t>(k) >= n) std::abort();
  if (!m.uvs.empty() && m.uvs.size() != n) std::abort();
  if (m.texture != nullptr && m.texture->empty()) std::abort();
  for (const Vec3f& p : g.points.points)
    if (!p.allFinite()) std::abort();
  if (g.points.empty() && m.triangles.empty()) std::abort();  // OK must hold something
}

// A 10 cm box of 8 corners and 12 triangles, in metres.
Mesh Box() {
  Mesh m;
  for (int i = 0; i < 8; ++i)
    m.vertices.emplace_back(i & 1 ? 0.05f : -0.05f, i & 2 ? 0.05f : -0.05f, i & 4 ? 0.05f : -0.05f);
  m.triangles = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                 {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (int i = 0; i < 8; ++i)
    m.colors.push_back(Rgb8{static_cast<uint8_t>(30 * i), 120, static_cast<uint8_t>(255 - 30 * i)});
  return m;
}

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void WriteSeeds(const std::string& dir) {
  int n = 0;
  auto write = [&](int format, const std::string& file) {
    std::ofstream(dir + "/seed" + std::to_string(n++), std::ios::binary)
        << static_cast<char>(format) << file;
  };
  const fs::path tmp = Scratch();
  const Mesh box = Box();
  if (!SaveMeshPly((tmp / "box.ply").string(), box, 1.0).ok()) std::abort();
  write(0, Slurp(tmp / "box.ply"));
  // A textured PLY: uvs and a TextureFile line whose image the input cannot carry.
  Mesh textured = box;
  textured.uvs.assign(8, Eigen::Vector2f(0.5f, 0.5f));
  textured.texture = std::make_shared<ColorImage>(4, 4, Rgb8{200, 10, 10});
  if (!SaveMeshPly((tmp / "tex.ply").string(), textured, 1.0).ok()) std::abort();
  write(0, Slurp(tmp / "tex.ply"));
  write(0,
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nproperty float texture_u\nproperty float texture_v\nelement face 1\n"
        "property list uchar int vertex_indices\nend_header\n0 0 0 0 0\n0.1 0 0 1 0\n0 0.1 0 0 1\n"
        "3 0 1 2\n");
  OrientedPoints pts;
  for (const Vec3f& v : box.vertices)
    pts.points.push_back(v), pts.normals.push_back(v.normalized());
  if (!SaveOrientedPointsPcd((tmp / "box.pcd").string(), pts).ok()) std::abort();
  write(1, Slurp(tmp / "box.pcd"));
  std::string obj = "o box\n";
  for (const Vec3f& v : box.vertices)
    obj += "v " + std::to_string(v.x()) + " " + std::to_string(v.y()) + " " +
           std::to_string(v.z()) + "\n";
  obj += "vt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\n";
  for (const auto& t : box.triangles)
    obj += "f " + std::to_string(t[0] + 1) + "/1/1 " + std::to_string(t[1] + 1) + "/2/1 " +
           std::to_string(t[2] + 1) + "/3/1\n";
  write(2, obj);
  // glTF with its buffer and a 4 x 4 PNG as data URIs; the same as a GLB (JSON + BIN chunks).
  if (!WriteColorPng((tmp / "t.png").string(), ColorImage(4, 4, Rgb8{10, 200, 10})).ok())
    std::abort();
  std::string buf;
  for (const Vec3f& v : box.vertices) buf.append(reinterpret_cast<const char*>(v.data()), 12);
  for (int i = 0; i < 8; ++i) {
    const float uv[2] = {static_cast<float>(i & 1), static_cast<float>((i >> 1) & 1)};
    buf.append(reinterpret_cast<const char*>(uv), 8);
  }
  for (const auto& t : box.triangles)
    for (int k : t) {
      const uint16_t i = static_cast<uint16_t>(k);
      buf.append(reinterpret_cast<const char*>(&i), 2);
    }
  auto gltf_json = [&](const std::string& buffer, const std::string& image) {
    return "{\"asset\":{\"version\":\"2.0\"},\"scene\":0,\"scenes\":[{\"nodes\":[0]}],"
           "\"nodes\":[{\"mesh\":0}],\"meshes\":[{\"primitives\":[{\"attributes\":{\"POSITION\":0,"
           "\"TEXCOORD_0\":1},\"indices\":2,\"material\":0}]}],\"materials\":[{"
           "\"pbrMetallicRoughness\":{\"baseColorTexture\":{\"index\":0}}}],\"textures\":[{"
           "\"source\":0}],\"images\":[" +
           image + "],\"buffers\":[{\"byteLength\":" + std::to_string(buf.size()) + buffer +
           "}],\"bufferViews\":[{\"buffer\":0,\"byteOffset\":0,\"byteLength\":96},{\"buffer\":0,"
           "\"byteOffset\":96,\"byteLength\":64},{\"buffer\":0,\"byteOffset\":160,"
           "\"byteLength\":72}],\"accessors\":[{\"bufferView\":0,\"componentType\":5126,"
           "\"count\":8,\"type\":\"VEC3\",\"min\":[-0.05,-0.05,-0.05],\"max\":[0.05,0.05,0.05]},"
           "{\"bufferView\":1,\"componentType\":5126,\"count\":8,\"type\":\"VEC2\"},"
           "{\"bufferView\":2,\"componentType\":5123,\"count\":36,\"type\":\"SCALAR\"}]}";
  };
  const std::string png = Slurp(tmp / "t.png");
  write(3, gltf_json(
               ",\"uri\":\"data:application/octet-stream;base64," + absl::Base64Escape(buf) + "\"",
               "{\"uri\":\"data:image/png;base64," + absl::Base64Escape(png) + "\"}"));
  {
    std::string bin = buf + png;
    while (bin.size() % 4) bin += '\0';
    std::string json = gltf_json("", "{\"bufferView\":3,\"mimeType\":\"image/png\"}");
    json.insert(json.rfind("],\"accessors\""),
                ",{\"buffer\":0,\"byteOffset\":" + std::to_string(buf.size()) +
                    ",\"byteLength\":" + std::to_string(png.size()) + "}");
    json.replace(json.find("\"byteLength\":" + std::to_string(buf.size())),
                 13 + std::to_string(buf.size()).size(),
                 "\"byteLength\":" + std::to_string(bin.size()));
    while (json.size() % 4) json += ' ';
    auto u32 = [](uint32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); };
    const std::string glb = "glTF" + u32(2) + u32(12 + 8 + json.size() + 8 + bin.size()) +
                            u32(json.size()) + "JSON" + json + u32(bin.size()) + "BIN" +
                            std::string(1, '\0') + bin;
    write(4, glb);
  }
  std::string stl = "solid box\n";
  for (const auto& t : box.triangles) {
    stl += "facet normal 0 0 1\nouter loop\n";
    for (int k : t) {
      const Vec3f& v = box.vertices[k];
      stl += "vertex " + std::to_string(v.x()) + " " + std::to_string(v.y()) + " " +
             std::to_string(v.z()) + "\n";
    }
    stl += "endloop\nendfacet\n";
  }
  write(5, stl + "endsolid box\n");
  std::string binary_stl(80, '\0');
  const uint32_t count = static_cast<uint32_t>(box.triangles.size());
  binary_stl.append(reinterpret_cast<const char*>(&count), 4);
  for (const auto& t : box.triangles) {
    const float normal[3] = {0, 0, 1};
    binary_stl.append(reinterpret_cast<const char*>(normal), 12);
    for (int k : t) binary_stl.append(reinterpret_cast<const char*>(box.vertices[k].data()), 12);
    binary_stl.append(2, '\0');
  }
  write(5, binary_stl);
  fs::remove_all(tmp);
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  if (const char* dir = std::getenv("SCENEPOSE_FUZZ_WRITE_SEEDS")) {
    WriteSeeds(dir);
    std::exit(0);
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const fs::path path = Scratch() / (std::string("model") + kExtensions[data[0] % kFormats]);
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data) + 1, static_cast<std::streamsize>(size - 1));
  }
  auto g = LoadModel(path.string(), 1.0);
  if (g.ok()) CheckUsable(*g);
  if (std::getenv("SCENEPOSE_FUZZ_VERBOSE") != nullptr)  // what a seed or finding reads as
    std::fprintf(stderr, "model_fuzz: %s: %s\n", path.extension().c_str(),
                 g.ok() ? (std::to_string(g->mesh.triangles.size()) + " triangles" +
                           (g->mesh.has_texture() ? ", textured" : ""))
                              .c_str()
                        : g.status().ToString().c_str());
  fs::remove(path);
  return 0;
}
