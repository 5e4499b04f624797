// io/point_files (our PCD and PLY readers and writers, no PCL) against PCL 1.13's own io on
// the shared data and on files PCL writes in each of its encodings, and on hand-written
// known-answer files for what PCL does not write (ascii and big-endian PLY).
#include "io/point_files.h"

#include <gtest/gtest.h>
#include <pcl/PolygonMesh.h>
#include <pcl/conversions.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/point_types.h>

#include <cstring>
#include <filesystem>
#include <fstream>

#include "io/model_io.h"
#include "io/pcd_frame.h"
#include "test_support.h"

namespace scenepose {
namespace {
namespace fs = std::filesystem;

fs::path TempDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("scenepose_point_files_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string Bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// Every field of every point equal, bit for bit, between our table and PCL's blob.
void ExpectSameAsPcl(const PointTable& ours,
                     const pcl::PCLPointCloud2& pcl,
                     const std::string& what) {
  ASSERT_EQ(ours.width, pcl.width) << what;
  ASSERT_EQ(ours.height, pcl.height) << what;
  size_t compared = 0;
  for (const auto& pf : pcl.fields) {
    if (pf.name == "_") continue;  // padding
    const PointField* f = ours.Find(pf.name);
    ASSERT_NE(f, nullptr) << what << ": field " << pf.name;
    ASSERT_EQ(static_cast<uint32_t>(f->count), pf.count) << what;
    const size_t bytes = static_cast<size_t>(f->size) * f->count;
    for (size_t i = 0; i < ours.size(); ++i) {
      const uint8_t* a = ours.data.data() + i * ours.point_step + f->offset;
      const uint8_t* b = pcl.data.data() + i * pcl.point_step + pf.offset;
      if (std::memcmp(a, b, bytes) != 0) {
        ADD_FAILURE() << what << ": point " << i << " field " << pf.name << " differs";
        return;
      }
      ++compared;
    }
  }
  EXPECT_GT(compared, 0u) << what;
}

TEST(PointFilesTest, SharedPcdFilesReadAsPclReadsThem) {
  SKIP_WITHOUT_SHARED_DATA();
  const std::string d = testing::SharedData();
  for (const char* name :
       {"/kinect_frame/frame_20121214T142255.814212.pcd", "/kinect_milk/milk.pcd",
        "/kinect_milk/milk_color.pcd", "/kinect_milk/milk_cartoon_all_small_clorox.pcd",
        "/jhu_objects/node_uniform.pcd", "/jhu_objects/link_uniform.pcd"}) {
    const std::string path = d + name;
    auto ours = ReadPcd(path);
    ASSERT_TRUE(ours.ok()) << ours.status();
    pcl::PCLPointCloud2 theirs;
    ASSERT_EQ(pcl::io::loadPCDFile(path, theirs), 0) << path;
    ExpectSameAsPcl(*ours, theirs, path);
  }
}

TEST(PointFilesTest, SharedPlyModelsReadAsPclReadsThem) {
  SKIP_WITHOUT_SHARED_DATA();
  for (const char* name : {"drill", "sander", "old_hammer", "mallet_ball_pein"}) {
    const std::string path = testing::SharedData() + "/jhu_objects/" + name + ".ply";
    auto ours = ReadPly(path);
    ASSERT_TRUE(ours.ok()) << ours.status();
    pcl::PolygonMesh theirs;
    ASSERT_GE(pcl::io::loadPLYFile(path, theirs), 0) << path;
    pcl::PointCloud<pcl::PointNormal> cloud;
    pcl::fromPCLPointCloud2(theirs.cloud, cloud);
    ASSERT_EQ(ours->vertices.size(), cloud.size()) << path;
    const PointField* x = ours->vertices.Find("x");
    const PointField* nz = ours->vertices.Find("nz");
    ASSERT_NE(x, nullptr);
    ASSERT_NE(nz, nullptr);
    for (size_t i = 0; i < cloud.size(); ++i) {
      ASSERT_EQ(static_cast<float>(ours->vertices.Get(*x, i)), cloud[i].x)
          << path << " vertex " << i;
      ASSERT_EQ(static_cast<float>(ours->vertices.Get(*nz, i)), cloud[i].normal_z)
          << path << " vertex " << i;
    }
    ASSERT_EQ(ours->faces.size(), theirs.polygons.size()) << path;
    for (size_t k = 0; k < ours->faces.size(); ++k) {
      ASSERT_EQ(ours->faces[k].size(), theirs.polygons[k].vertices.size());
      for (size_t j = 0; j < ours->faces[k].size(); ++j)
        ASSERT_EQ(static_cast<uint32_t>(ours->faces[k][j]), theirs.polygons[k].vertices[j])
            << path << " face " << k;
    }
  }
}

pcl::PointCloud<pcl::PointXYZRGBNormal> SampleCloud() {
  pcl::PointCloud<pcl::PointXYZRGBNormal> c;
  c.width = 7;
  c.height = 5;
  for (int i = 0; i < 35; ++i) {
    pcl::PointXYZRGBNormal p;
    p.x = 0.1f * i - 1.234567f;
    p.y = i % 3 == 0 ? std::numeric_limits<float>::quiet_NaN() : 1e-3f * i * i;
    p.z = 0.5f + 0.01f * i;
    p.r = static_cast<uint8_t>(7 * i);
    p.g = static_cast<uint8_t>(255 - 3 * i);
    p.b = static_cast<uint8_t>(i);
    p.normal_x = 0.6f;
    p.normal_y = -0.8f;
    p.normal_z = 0.0f;
    p.curvature = 0.25f * i;
    c.push_back(p);
  }
  c.width = 7;
  c.height = 5;
  c.sensor_origin_ = Eigen::Vector4f(0.1f, -0.2f, 0.3f, 0.0f);
  return c;
}

TEST(PointFilesTest, EveryPclEncodingReadsBackTheSameValues) {
  const fs::path dir = TempDir("encodings");
  const auto cloud = SampleCloud();
  pcl::PCDWriter w;
  const std::string ascii = (dir / "a.pcd").string(), binary = (dir / "b.pcd").string(),
                    compressed = (dir / "c.pcd").string();
  ASSERT_EQ(w.writeASCII(ascii, cloud, 9), 0);
  ASSERT_EQ(w.writeBinary(binary, cloud), 0);
  ASSERT_EQ(w.writeBinaryCompressed(compressed, cloud), 0);
  for (const std::string& path : {binary, compressed}) {
    auto ours = ReadPcd(path);
    ASSERT_TRUE(ours.ok()) << ours.status();
    pcl::PCLPointCloud2 theirs;
    ASSERT_EQ(pcl::io::loadPCDFile(path, theirs), 0);
    ExpectSameAsPcl(*ours, theirs, path);
    EXPECT_EQ(ours->viewpoint, Vec3f(0.1f, -0.2f, 0.3f));
  }
  // ascii: numbers to 9 digits, colours as PCL writes them (the packed integer), NaN as nan.
  auto t = ReadPcd(ascii);
  ASSERT_TRUE(t.ok()) << t.status();
  ASSERT_EQ(t->size(), 35u);
  ASSERT_EQ(t->height, 5u);
  const PointField* x = t->Find("x");
  const PointField* y = t->Find("y");
  const PointField* rgb = t->Find("rgb");
  const PointField* curvature = t->Find("curvature");
  ASSERT_TRUE(x && y && rgb && curvature);
  for (size_t i = 0; i < 35; ++i) {
    EXPECT_NEAR(t->Get(*x, i), cloud[i].x, 1e-6) << i;
    EXPECT_EQ(std::isnan(t->Get(*y, i)), std::isnan(cloud[i].y)) << i;
    EXPECT_EQ(t->Bits32(*rgb, i) & 0xffffffu, cloud[i].rgba & 0xffffffu) << i;
    EXPECT_NEAR(t->Get(*curvature, i), cloud[i].curvature, 1e-6) << i;
  }
  // The organised frame reader on PCL's compressed file: points and colours.
  auto o = LoadOrganizedPcd(compressed);
  ASSERT_TRUE(o.ok()) << o.status();
  EXPECT_EQ(o->cloud.width, 7);
  EXPECT_EQ(o->cloud.height, 5);
  EXPECT_EQ(o->color.data[10].r, cloud[10].r);
  EXPECT_EQ(o->color.data[10].g, cloud[10].g);
  EXPECT_FLOAT_EQ(o->cloud.points[10].z(), cloud[10].z);
}

TEST(PointFilesTest, PclReadsWhatWeWrite) {
  const fs::path dir = TempDir("ours");
  OrientedPoints pts;
  for (int i = 0; i < 20; ++i) {
    pts.points.emplace_back(0.01f * i, -0.02f * i, 0.5f);
    pts.normals.push_back(Vec3f(1, i, 2).normalized());
  }
  const std::string pcd = (dir / "points.pcd").string();
  ASSERT_TRUE(SaveOrientedPointsPcd(pcd, pts, Vec3f(0, 0, -1)).ok());
  pcl::PointCloud<pcl::PointNormal> back;
  Eigen::Vector4f origin;
  Eigen::Quaternionf orientation;
  pcl::PCLPointCloud2 blob;
  ASSERT_EQ(pcl::io::loadPCDFile(pcd, blob, origin, orientation), 0);
  pcl::fromPCLPointCloud2(blob, back);
  ASSERT_EQ(back.size(), 20u);
  EXPECT_FLOAT_EQ(back[7].y, pts.points[7].y());
  EXPECT_FLOAT_EQ(back[7].normal_y, pts.normals[7].y());
  EXPECT_FLOAT_EQ(origin.z(), -1.0f);

  Mesh m;
  m.vertices = {Vec3f(0, 0, 0), Vec3f(1, 0, 0), Vec3f(0, 1, 0), Vec3f(0, 0, 1)};
  m.normals = {Vec3f(0, 0, 1), Vec3f(1, 0, 0), Vec3f(0, 1, 0), Vec3f(0, 0, 1)};
  m.colors = {Rgb8{1, 2, 3}, Rgb8{4, 5, 6}, Rgb8{7, 8, 9}, Rgb8{250, 251, 252}};
  m.triangles = {{0, 1, 2}, {0, 2, 3}, {0, 3, 1}, {1, 3, 2}};
  const std::string ply = (dir / "tet.ply").string();
  ASSERT_TRUE(SaveMeshPly(ply, m, 1e-3).ok());
  pcl::PolygonMesh pm;
  ASSERT_GE(pcl::io::loadPLYFile(ply, pm), 0);
  pcl::PointCloud<pcl::PointXYZRGBNormal> pc;
  pcl::fromPCLPointCloud2(pm.cloud, pc);
  ASSERT_EQ(pc.size(), 4u);
  EXPECT_FLOAT_EQ(pc[1].x, 1000.0f);  // millimetres in the file
  EXPECT_EQ(pc[3].r, 250);
  EXPECT_EQ(pc[3].b, 252);
  EXPECT_FLOAT_EQ(pc[1].normal_x, 1.0f);
  ASSERT_EQ(pm.polygons.size(), 4u);
  EXPECT_EQ(pm.polygons[3].vertices, (std::vector<pcl::index_t>{1, 3, 2}));
}

TEST(PointFilesTest, AsciiAndBigEndianPlyKnownAnswers) {
  const fs::path dir = TempDir("ply");
  // A square (one quad face, fanned into two triangles) with an extra element to skip.
  const std::string ascii = (dir / "square.ply").string();
  std::ofstream(ascii)
      << "ply\nformat ascii 1.0\ncomment hand-written\nelement vertex 4\n"
         "property double x\nproperty double y\nproperty double z\n"
         "property uchar red\nproperty uchar green\nproperty uchar blue\n"
         "element face 1\nproperty list uchar int vertex_indices\n"
         "element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n"
         "0 0 0 255 0 0\n1 0 0 0 255 0\n1 1 0 0 0 255\n0 1 0.5 10 20 30\n4 0 1 2 3\n0 2\n";
  auto g = LoadModel(ascii, 0.5);
  ASSERT_TRUE(g.ok()) << g.status();
  ASSERT_EQ(g->mesh.triangles.size(), 2u);
  EXPECT_EQ(g->mesh.triangles[1], (std::array<int32_t, 3>{0, 2, 3}));
  EXPECT_FLOAT_EQ(g->mesh.vertices[3].z(), 0.25f);
  EXPECT_EQ(g->mesh.colors[3], (Rgb8{10, 20, 30}));

  // Big endian: two float vertices and a short list count.
  std::string be =
      "ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list ushort uint vertex_indices\nend_header\n";
  auto put = [&be](const void* p, size_t n) {
    const char* c = static_cast<const char*>(p);
    for (size_t k = n; k-- > 0;) be.push_back(c[k]);  // reversed: host is little endian
  };
  for (float v : {1.5f, -2.0f, 3.25f, 0.0f, 0.0f, 1.0f, 4.0f, 5.0f, 6.0f}) put(&v, 4);
  const uint16_t three = 3;
  put(&three, 2);
  for (uint32_t i : {2u, 0u, 1u}) put(&i, 4);
  const std::string bep = (dir / "be.ply").string();
  std::ofstream(bep, std::ios::binary) << be;
  auto b = ReadPly(bep);
  ASSERT_TRUE(b.ok()) << b.status();
  ASSERT_EQ(b->vertices.size(), 3u);
  EXPECT_EQ(b->vertices.Get(*b->vertices.Find("y"), 0), -2.0);
  EXPECT_EQ(b->vertices.Get(*b->vertices.Find("z"), 2), 6.0);
  EXPECT_EQ(b->faces, (std::vector<std::vector<int32_t>>{{2, 0, 1}}));
}

TEST(PointFilesTest, MalformedFilesAreInvalidArgumentNamingTheProblem) {
  const fs::path dir = TempDir("bad");
  auto write = [&dir](const std::string& name, const std::string& bytes) {
    const std::string p = (dir / name).string();
    std::ofstream(p, std::ios::binary) << bytes;
    return p;
  };
  auto expect_bad = [](const absl::Status& s, const std::string& words) {
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
    EXPECT_NE(s.message().find(words), std::string::npos) << s;
  };
  EXPECT_EQ(ReadPcd((dir / "missing.pcd").string()).status().code(), absl::StatusCode::kNotFound);
  const std::string head =
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\n";
  expect_bad(ReadPcd(write("nodata.pcd", head)).status(), "DATA");
  expect_bad(ReadPcd(write("word.pcd", head + "DATA ascii\n1 2 3\n4 five 6\n")).status(),
             "'five' is not a number");
  expect_bad(ReadPcd(write("short.pcd", head + "DATA ascii\n1 2 3\n4\n")).status(), "truncated");
  expect_bad(
      ReadPcd(write("size.pcd", "FIELDS x\nSIZE 3\nTYPE F\nWIDTH 1\nDATA ascii\n1\n")).status(),
      "SIZE");
  expect_bad(
      ReadPcd(write("huge.pcd", "FIELDS x\nSIZE 4\nTYPE F\nWIDTH 99999999999\nDATA binary\n"))
          .status(),
      "too large");
  // A real compressed file with its LZF stream damaged, and with a lying size.
  const std::string good = (dir / "c.pcd").string();
  ASSERT_EQ(pcl::PCDWriter().writeBinaryCompressed(good, SampleCloud()), 0);
  std::string bytes = Bytes(good);
  const size_t body = bytes.find("DATA binary_compressed\n") + 23;
  std::string damaged = bytes;
  for (size_t i = body + 8; i < damaged.size(); ++i) damaged[i] = static_cast<char>(0xff);
  expect_bad(ReadPcd(write("damaged.pcd", damaged)).status(), "corrupt LZF");
  std::string lying = bytes;
  const uint32_t big = 1u << 30;
  std::memcpy(&lying[body + 4], &big, 4);
  expect_bad(ReadPcd(write("lying.pcd", lying)).status(), "uncompressed size");
  expect_bad(ReadPcd(write("cut.pcd", bytes.substr(0, bytes.size() - 20))).status(), "truncated");

  const std::string ply =
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float "
      "z\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 1 1\n";
  expect_bad(ReadPly(write("index.ply", ply + "3 0 1 2\n")).status(), "beyond 2 vertices");
  expect_bad(ReadPly(write("cutply.ply", ply + "3 0 1\n")).status(), "truncated");
  expect_bad(
      ReadPly(write("type.ply",
                    "ply\nformat ascii 1.0\nelement vertex 1\nproperty half x\nend_header\n0\n"))
          .status(),
      "unknown");
  expect_bad(ReadPly(write("magic.ply", "solid cube\n")).status(), "not a PLY file");
  expect_bad(ReadPly(write("noend.ply", "ply\nformat ascii 1.0\nelement vertex 1\n")).status(),
             "end_header");
  expect_bad(
      ReadPly(write("format.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n")).status(),
      "format");
}

}  // namespace
}  // namespace scenepose
