// Meshes in the formats users have (io/mesh_import.h, io/model_io.h): OBJ + MTL + PNG, glTF
// with an embedded image, STL, and BOP's textured PLY, read with their UV textures; and the
// clear errors for broken, texture-less and wrongly scaled files.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "io/image_io.h"
#include "io/model_io.h"
#include "pipelines/registry.h"
#include "render/rasterizer.h"
#include "test_support.h"
#include "workflow/trainer.h"

namespace scenepose {
namespace {
namespace fs = std::filesystem;

// A 2 x 2-block texture: red, green on the top row; blue, white below.
ColorImage Blocks() {
  ColorImage tex(16, 16);
  for (int v = 0; v < 16; ++v)
    for (int u = 0; u < 16; ++u)
      tex.at(u, v) = v < 8 ? (u < 8 ? Rgb8{255, 0, 0} : Rgb8{0, 255, 0})
                           : (u < 8 ? Rgb8{0, 0, 255} : Rgb8{255, 255, 255});
  return tex;
}

// One square of side 100 units in the z = 0 plane with the whole texture on it (v up).
const char* kSquareObj =
    "mtllib square.mtl\n"
    "v -50 -50 0\nv 50 -50 0\nv 50 50 0\nv -50 50 0\n"
    "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
    "usemtl label\n"
    "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n";

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// The colour rendered at the middle of each quarter of the square, seen from 1 m (square
// scaled to metres by 1 mm per unit), as [top left, top right, bottom left, bottom right].
std::vector<Rgb8> Quarters(const Mesh& m) {
  RenderObject r;
  r.mesh = &m;
  r.pose = Eigen::Isometry3d::Identity();
  // Object y up, as the OBJ is written: turn it so that the camera's y (down) sees it upright.
  r.pose.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  r.pose.translation() = Eigen::Vector3d(0, 0, 1);
  RenderOptions o;
  o.shade = false;
  auto img = Render({r}, Intrinsics::Default(), o);
  EXPECT_TRUE(img.ok()) << img.status();
  if (!img.ok()) return {};
  const int d = 13;  // 525 * 0.05 / 2 px
  return {img->color.at(320 - d, 240 - d), img->color.at(320 + d, 240 - d),
          img->color.at(320 - d, 240 + d), img->color.at(320 + d, 240 + d)};
}

const std::vector<Rgb8> kUpright = {{255, 0, 0}, {0, 255, 0}, {0, 0, 255}, {255, 255, 255}};

TEST(MeshImportTest, ObjWithMtlAndPngKeepsItsUvTexture) {
  const fs::path dir = testing::FreshTempDir("obj");
  fs::create_directories(dir);
  std::ofstream(dir / "square.obj") << kSquareObj;
  std::ofstream(dir / "square.mtl") << "newmtl label\nKd 1 1 1\nmap_Kd label.png\n";
  ASSERT_TRUE(WriteColorPng((dir / "label.png").string(), Blocks()).ok());
  auto g = LoadModel((dir / "square.obj").string(), 1e-3);
  ASSERT_TRUE(g.ok()) << g.status();
  ASSERT_TRUE(g->is_mesh());
  EXPECT_EQ(g->mesh.triangles.size(), 2u);
  ASSERT_TRUE(g->mesh.has_texture());
  EXPECT_EQ(g->mesh.texture->width, 16);
  for (const Vec3f& v : g->mesh.vertices)
    EXPECT_NEAR(v.head<2>().cwiseAbs().maxCoeff(), 0.05, 1e-6);
  EXPECT_EQ(Quarters(g->mesh), kUpright);
  // Vertex colours come from the texture too (for what reads colours per point).
  ASSERT_TRUE(g->points.has_colors());
  // Its texture gone: an error that names it.
  fs::remove(dir / "label.png");
  auto missing = LoadModel((dir / "square.obj").string(), 1e-3);
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(missing.status().message().find("label.png"), std::string::npos) << missing.status();
  fs::remove_all(dir);
}

TEST(MeshImportTest, GltfWithAnEmbeddedImageAndStlRead) {
  const fs::path dir = testing::FreshTempDir("gltf");
  fs::create_directories(dir);
  ASSERT_TRUE(WriteColorPng((dir / "t.png").string(), Blocks()).ok());
  const std::string png = Slurp(dir / "t.png");
  // Positions (4 x vec3), uvs (4 x vec2) and 6 uint16 indices in one buffer. glTF's uvs run
  // from the image's top (v down), the mirror of OBJ's.
  const float pos[12] = {-0.05f, -0.05f, 0, 0.05f, -0.05f, 0, 0.05f, 0.05f, 0, -0.05f, 0.05f, 0};
  const float uv[8] = {0, 1, 1, 1, 1, 0, 0, 0};
  const uint16_t idx[6] = {0, 1, 2, 0, 2, 3};
  std::string buf(reinterpret_cast<const char*>(pos), sizeof pos);
  buf.append(reinterpret_cast<const char*>(uv), sizeof uv);
  buf.append(reinterpret_cast<const char*>(idx), sizeof idx);
  nlohmann::json gltf = {
      {"asset", {{"version", "2.0"}}},
      {"scene", 0},
      {"scenes", {{{"nodes", {0}}}}},
      {"nodes", {{{"mesh", 0}}}},
      {"meshes",
       {{{"primitives",
          {{{"attributes", {{"POSITION", 0}, {"TEXCOORD_0", 1}}},
            {"indices", 2},
            {"material", 0}}}}}}},
      {"materials", {{{"pbrMetallicRoughness", {{"baseColorTexture", {{"index", 0}}}}}}}},
      {"textures", {{{"source", 0}}}},
      {"images", {{{"uri", "data:image/png;base64," + absl::Base64Escape(png)}}}},
      {"buffers",
       {{{"byteLength", buf.size()},
         {"uri", "data:application/octet-stream;base64," + absl::Base64Escape(buf)}}}},
      {"bufferViews",
       {{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", 48}},
        {{"buffer", 0}, {"byteOffset", 48}, {"byteLength", 32}},
        {{"buffer", 0}, {"byteOffset", 80}, {"byteLength", 12}}}},
      {"accessors",
       {{{"bufferView", 0},
         {"componentType", 5126},
         {"count", 4},
         {"type", "VEC3"},
         {"min", {-0.05, -0.05, 0}},
         {"max", {0.05, 0.05, 0}}},
        {{"bufferView", 1}, {"componentType", 5126}, {"count", 4}, {"type", "VEC2"}},
        {{"bufferView", 2}, {"componentType", 5123}, {"count", 6}, {"type", "SCALAR"}}}}};
  fs::remove(dir / "t.png");  // the image is inside the file
  std::ofstream(dir / "square.gltf") << gltf.dump();
  auto g = LoadModel((dir / "square.gltf").string(), 1.0);
  ASSERT_TRUE(g.ok()) << g.status();
  ASSERT_TRUE(g->mesh.has_texture());
  EXPECT_EQ(Quarters(g->mesh), kUpright);

  std::ofstream(dir / "tetra.stl")
      << "solid t\n"
         "facet normal 0 0 -1\nouter loop\nvertex 0 0 0\nvertex 0 40 0\n"
         "vertex 30 0 0\nendloop\nendfacet\n"
         "facet normal 0 -1 0\nouter loop\nvertex 0 0 0\nvertex 30 0 0\n"
         "vertex 0 0 20\nendloop\nendfacet\nendsolid t\n";
  auto stl = LoadModel((dir / "tetra.stl").string(), 1e-3);
  ASSERT_TRUE(stl.ok()) << stl.status();
  EXPECT_EQ(stl->mesh.triangles.size(), 2u);
  EXPECT_FALSE(stl->mesh.has_texture());
  Box3 box;
  for (const Vec3f& v : stl->mesh.vertices) box.Extend(v);
  EXPECT_NEAR(box.Extent().y(), 0.04, 1e-6);
  fs::remove_all(dir);
}

TEST(MeshImportTest, TexturedPlyRoundTripsWithItsImage) {
  const fs::path dir = testing::FreshTempDir("texply");
  fs::create_directories(dir);
  auto obj = (fs::path(dir) / "square.obj");
  std::ofstream(obj) << kSquareObj;
  std::ofstream(dir / "square.mtl") << "newmtl label\nmap_Kd label.png\n";
  ASSERT_TRUE(WriteColorPng((dir / "label.png").string(), Blocks()).ok());
  auto g = LoadModel(obj.string(), 1e-3);
  ASSERT_TRUE(g.ok()) << g.status();
  const fs::path ply = dir / "models" / "obj_000001.ply";
  fs::create_directories(ply.parent_path());
  ASSERT_TRUE(SaveMeshPly(ply.string(), g->mesh, 1e-3).ok());
  EXPECT_TRUE(fs::exists(dir / "models" / "obj_000001.png"));
  EXPECT_NE(Slurp(ply).find("comment TextureFile obj_000001.png"), std::string::npos);
  auto back = LoadModel(ply.string(), 1e-3);
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_TRUE(back->mesh.has_texture());
  EXPECT_EQ(back->mesh.texture->data, g->mesh.texture->data);
  ASSERT_EQ(back->mesh.uvs.size(), g->mesh.uvs.size());
  for (size_t i = 0; i < g->mesh.uvs.size(); ++i) EXPECT_EQ(back->mesh.uvs[i], g->mesh.uvs[i]);
  EXPECT_EQ(Quarters(back->mesh), kUpright);
  // Its image gone, or its TextureFile line gone: errors that say so.
  fs::remove(dir / "models" / "obj_000001.png");
  auto no_image = LoadModel(ply.string(), 1e-3);
  EXPECT_EQ(no_image.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(no_image.status().message().find("obj_000001.png"), std::string::npos);
  std::string bytes = Slurp(ply);
  const size_t at = bytes.find("comment TextureFile");
  bytes.replace(at, std::string("comment TextureFile").size(), "comment XextureFile");
  std::ofstream(dir / "no_line.ply", std::ios::binary) << bytes;
  auto no_line = LoadModel((dir / "no_line.ply").string(), 1e-3);
  EXPECT_EQ(no_line.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(no_line.status().message().find("names no texture"), std::string::npos)
      << no_line.status();
  fs::remove_all(dir);
}

TEST(MeshImportTest, BrokenMeshFilesAreClearErrors) {
  const fs::path dir = testing::FreshTempDir("badmesh");
  fs::create_directories(dir);
  const std::pair<const char*, std::string> cases[] = {
      {"empty.obj", ""},
      {"points.obj", "v 0 0 0\nv 1 0 0\n"},
      {"garbage.glb", "glTF\x02\x00\x00\x00garbage"},
      {"garbage.gltf", "{\"asset\": {\"version\": \"2.0\"}, \"meshes\": [{}]"},
      {"cut.stl", "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0"},
      {"nan.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"},
      // A POINTS line without its value (model_fuzz: the reader indexed an empty list).
      {"points_line.pcd",
       "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1\n"
       "HEIGHT 1\nPOINTS\nDATA ascii\n0 0 0\n"},
  };
  for (const auto& [name, text] : cases) {
    std::ofstream(dir / name, std::ios::binary) << text;
    auto g = LoadModel((dir / name).string(), 1.0);
    EXPECT_EQ(g.status().code(), absl::StatusCode::kInvalidArgument) << name << ": " << g.status();
    EXPECT_NE(g.status().message().find(name), std::string::npos) << g.status();
  }
  // A GLB whose JSON chunk claims 4.2 GB (model_fuzz: Assimp allocated it): refused first.
  {
    auto u32 = [](uint32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); };
    const std::string json = "{\"asset\":{\"version\":\"2.0\"}}   ";
    std::ofstream(dir / "claims.glb", std::ios::binary)
        << "glTF" << u32(2) << u32(20 + json.size()) << u32(0xfb00032cu) << "JSON" << json;
    auto g = LoadModel((dir / "claims.glb").string(), 1.0);
    EXPECT_EQ(g.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(g.status().message().find("runs past the file"), std::string::npos) << g.status();
  }
  // Two textures in one model: scenepose reads one.
  std::ofstream(dir / "two.obj") << "mtllib two.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n"
                                    "vt 0 0\nvt 1 0\nvt 0 1\nvt 1 1\n"
                                    "usemtl a\nf 1/1 2/2 3/3\nusemtl b\nf 2/2 4/4 3/3\n";
  std::ofstream(dir / "two.mtl") << "newmtl a\nmap_Kd a.png\nnewmtl b\nmap_Kd b.png\n";
  ASSERT_TRUE(WriteColorPng((dir / "a.png").string(), Blocks()).ok());
  ASSERT_TRUE(WriteColorPng((dir / "b.png").string(), Blocks()).ok());
  auto two = LoadModel((dir / "two.obj").string(), 1.0);
  EXPECT_EQ(two.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(two.status().message().find("more than one texture"), std::string::npos)
      << two.status();
  fs::remove_all(dir);
}

// A model file over the bound is refused before it is read, in every format, and the error
// gives the file and both sizes but no flag (LoadModel's callers name what sets the bound: the
// bundle loader the server's --max-model-mb, ModelBundleTest); at the bound it reads.
TEST(MeshImportTest, AModelFileOverTheBoundIsRefusedNamingBothSizes) {
  const fs::path dir = testing::FreshTempDir("bound");
  fs::create_directories(dir);
  std::ofstream(dir / "square.obj") << "v -50 -50 0\nv 50 -50 0\nv 50 50 0\nf 1 2 3\n";
  Mesh tri;
  tri.vertices = {Vec3f(0, 0, 0), Vec3f(0.1f, 0, 0), Vec3f(0, 0.1f, 0)};
  tri.triangles = {{0, 1, 2}};
  ASSERT_TRUE(SaveMeshPly((dir / "tri.ply").string(), tri, 1.0).ok());
  for (const char* name : {"square.obj", "tri.ply"}) {
    const std::string path = (dir / name).string();
    const uint64_t bytes = fs::file_size(path);
    auto over = LoadModel(path, 1e-3, bytes - 1);
    EXPECT_EQ(over.status().code(), absl::StatusCode::kResourceExhausted) << name;
    const std::string message(over.status().message());
    EXPECT_NE(message.find(name), std::string::npos) << over.status();
    EXPECT_NE(message.find(absl::StrCat("is ", bytes, " bytes")), std::string::npos) << message;
    EXPECT_NE(message.find(absl::StrCat("at most ", bytes - 1, " bytes")), std::string::npos)
        << message;
    EXPECT_EQ(message.find("--max-model-mb"), std::string::npos) << message;
    auto at = LoadModel(path, 1e-3, bytes);
    ASSERT_TRUE(at.ok()) << name << ": " << at.status();
    EXPECT_EQ(at->mesh.triangles.size(), 1u) << name;
  }
  fs::remove_all(dir);
}

// A mesh in millimetres read as metres is a 100 m square: the trainer says which flag fixes it.
TEST(MeshImportTest, AModelInTheWrongUnitsNamesTheFlag) {
  const fs::path dir = testing::FreshTempDir("units");
  fs::create_directories(dir);
  std::ofstream(dir / "square.obj") << kSquareObj;
  std::ofstream(dir / "square.mtl") << "newmtl label\nmap_Kd label.png\n";
  ASSERT_TRUE(WriteColorPng((dir / "label.png").string(), Blocks()).ok());
  TrainOptions o;
  o.objects_dir = (dir / "square.obj").string();
  o.out_dir = (dir / "bundle").string();
  o.also = {};
  o.calibrate = false;
  auto r = TrainBundle(o);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("pass --model-units mm"), std::string::npos) << r.status();
  o.units = "mm";  // and now it is 0.1 m across, a size objects have
  o.out_dir = (dir / "bundle_mm").string();
  auto ok = TrainBundle(o);
  ASSERT_TRUE(ok.ok()) << ok.status();
  auto b = LoadBundle(o.out_dir);  // the bundle keeps the texture beside its PLY
  ASSERT_TRUE(b.ok()) << b.status();
  ASSERT_EQ((*b)->objects().size(), 1u);
  EXPECT_TRUE((*b)->objects()[0].mesh.has_texture());
  EXPECT_EQ(Quarters((*b)->objects()[0].mesh), kUpright);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace scenepose
