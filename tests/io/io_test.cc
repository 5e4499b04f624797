#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "io/bop_dataset.h"
#include "io/image_io.h"
#include "io/model_io.h"
#include "io/pcd_frame.h"
#include "synth/bop_writer.h"
#include "synth/hand_tools.h"
#include "synth/procedural_objects.h"
#include "test_support.h"

namespace scenepose {
namespace {
namespace fs = std::filesystem;

fs::path TempDir(const std::string& name) {
  const fs::path p =
      fs::temp_directory_path() / ("scenepose_io_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

TEST(ImageIoTest, DepthPngRoundTripIsExactToTheMillimetre) {
  DepthImage d(64, 48);
  for (int v = 0; v < 48; ++v)
    for (int u = 0; u < 64; ++u) d.at(u, v) = (u + 64 * v) * 0.001f + 0.0004f;
  d.at(0, 0) = 0.0f;
  auto bytes = EncodeDepthPng(d, 0.001);
  ASSERT_TRUE(bytes.ok());
  auto back = DecodeDepthPng(*bytes, 0.001);
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->width, 64);
  for (size_t i = 0; i < d.size(); ++i)
    EXPECT_NEAR(back->data[i], std::round(d.data[i] * 1000) / 1000, 1e-6);
  EXPECT_EQ(back->data[0], 0.0f);
}

TEST(ImageIoTest, ColourPngRoundTripIsLossless) {
  ColorImage c(7, 5);
  for (size_t i = 0; i < c.size(); ++i)
    c.data[i] = Rgb8{uint8_t(i * 3), uint8_t(255 - i), uint8_t(i * 7)};
  auto bytes = EncodeColorImage(c);
  ASSERT_TRUE(bytes.ok());
  auto back = DecodeColorImage(*bytes);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->data, c.data);
}

TEST(ImageIoTest, CorruptOrWrongImagesAreInvalidArgument) {
  EXPECT_EQ(DecodeDepthPng("not a png at all", 0.001).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(DecodeDepthPng("", 0.001).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(DecodeColorImage("\x89PNG\r\n\x1a\n truncated").status().code(),
            absl::StatusCode::kInvalidArgument);
  // An 8-bit colour PNG is not depth.
  auto colour = EncodeColorImage(ColorImage(4, 4));
  EXPECT_EQ(DecodeDepthPng(*colour, 0.001).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(DecodeDepthPng(*colour, 0.0).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ReadDepthImage("/nonexistent/depth.png", 0.001).status().code(),
            absl::StatusCode::kNotFound);
}

uint32_t Crc32(const std::string& bytes) {  // PNG's chunk CRC (ISO 3309), bit by bit
  uint32_t c = 0xffffffffu;
  for (unsigned char b : bytes) {
    c ^= b;
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
  }
  return ~c;
}

TEST(ImageIoTest, HeaderSizesAreReadWithoutDecoding) {
  auto png = EncodeColorImage(ColorImage(7, 5));
  auto jpeg = EncodeColorImage(ColorImage(37, 21), 90);
  auto depth = EncodeDepthPng(DepthImage(64, 48), 0.001);
  ASSERT_TRUE(png.ok() && jpeg.ok() && depth.ok());
  EXPECT_EQ(*EncodedImageSize(*png), std::make_pair(7, 5));
  EXPECT_EQ(*EncodedImageSize(*jpeg), std::make_pair(37, 21));
  EXPECT_EQ(*EncodedImageSize(*depth), std::make_pair(64, 48));
  EXPECT_EQ(EncodedImageSize("").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(EncodedImageSize("\xff\xd8\xff").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(EncodedImageSize(jpeg->substr(0, 20)).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(EncodedImageSize(png->substr(0, 20)).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(ImageIoTest, AHeaderClaimingAHugeImageIsRefusedBeforeDecoding) {
  // Found by the fuzz target (tests/fuzz): a 16-bit PNG of 4 x 4 pixels whose IHDR (with a
  // valid CRC) says 20000 x 20000 made OpenCV allocate 800 MB before reading a row.
  auto small = EncodeDepthPng(DepthImage(4, 4), 0.001);
  ASSERT_TRUE(small.ok());
  std::string bomb = *small;
  const char big[4] = {0, 0, 0x4e, 0x20};  // 20000, big-endian
  bomb.replace(16, 4, big, 4);
  bomb.replace(20, 4, big, 4);
  const uint32_t crc = Crc32(bomb.substr(12, 17));  // "IHDR" + 13 data bytes
  for (int k = 0; k < 4; ++k) bomb[29 + k] = static_cast<char>(crc >> (24 - 8 * k));
  EXPECT_EQ(*EncodedImageSize(bomb), std::make_pair(20000, 20000));
  auto d = DecodeDepthPng(bomb, 0.001);
  ASSERT_EQ(d.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(d.status().message().find("header says 20000 x 20000"), std::string::npos)
      << d.status();
  EXPECT_EQ(DecodeColorImage(bomb).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ModelIoTest, MeshPlyRoundTripInMillimetres) {
  const Mesh m = MakeDrill();
  const fs::path dir = TempDir("ply");
  const std::string path = (dir / "drill.ply").string();
  ASSERT_TRUE(SaveMeshPly(path, m, 1e-3).ok());
  auto g = LoadModel(path, 1e-3);
  ASSERT_TRUE(g.ok()) << g.status();
  ASSERT_TRUE(g->is_mesh());
  ASSERT_EQ(g->mesh.vertices.size(), m.vertices.size());
  ASSERT_EQ(g->mesh.triangles.size(), m.triangles.size());
  ASSERT_TRUE(g->mesh.has_colors());
  for (size_t i = 0; i < m.vertices.size(); i += 37) {
    EXPECT_LT((g->mesh.vertices[i] - m.vertices[i]).norm(), 1e-6);
    EXPECT_EQ(g->mesh.colors[i], m.colors[i]);
  }
  EXPECT_EQ(g->mesh.triangles[5], m.triangles[5]);
}

TEST(ModelIoTest, ReadsTheRealJhuModels) {
  SKIP_WITHOUT_SHARED_DATA();
  const std::string dir = testing::SharedData() + "/jhu_objects/";
  auto drill = LoadModel(dir + "drill.ply", 1.0);
  ASSERT_TRUE(drill.ok()) << drill.status();
  EXPECT_TRUE(drill->is_mesh());
  EXPECT_EQ(drill->points.size(), 4900u);
  EXPECT_TRUE(drill->points.has_normals());
  const Eigen::Vector3f e = BoundingBox(drill->points.points).Extent();
  // README: 0.18 x 0.15 x 0.12 m.
  std::vector<float> sorted{e.x(), e.y(), e.z()};
  std::sort(sorted.begin(), sorted.end());
  EXPECT_NEAR(sorted[2], 0.18, 0.01);
  EXPECT_NEAR(sorted[1], 0.15, 0.01);
  EXPECT_NEAR(sorted[0], 0.12, 0.01);
  auto link = LoadModel(dir + "link_uniform.pcd", 1.0);
  ASSERT_TRUE(link.ok()) << link.status();
  EXPECT_FALSE(link->is_mesh());
  EXPECT_EQ(link->points.size(), 4589u);
  EXPECT_NEAR(BoundingBox(link->points.points).Extent().z(), 0.244, 0.005);
}

TEST(ModelIoTest, CorruptAndMissingModelsAreClearErrors) {
  const fs::path dir = TempDir("corrupt");
  EXPECT_EQ(LoadModel((dir / "missing.ply").string(), 1.0).status().code(),
            absl::StatusCode::kNotFound);
  const std::string good = (dir / "good.ply").string();
  ASSERT_TRUE(SaveMeshPly(good, MakeNode(), 1.0).ok());
  std::string bytes;
  {
    std::ifstream in(good, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  const std::string truncated = (dir / "truncated.ply").string();
  std::ofstream(truncated, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  EXPECT_EQ(LoadModel(truncated, 1.0).status().code(), absl::StatusCode::kInvalidArgument);
  const std::string short_body = (dir / "short_body.ply").string();
  std::ofstream(short_body, std::ios::binary) << bytes.substr(0, bytes.size() - 10);
  EXPECT_EQ(LoadModel(short_body, 1.0).status().code(), absl::StatusCode::kInvalidArgument);
  const std::string garbage = (dir / "garbage.pcd").string();
  std::ofstream(garbage) << "this is not a point cloud\n";
  EXPECT_EQ(LoadModel(garbage, 1.0).status().code(), absl::StatusCode::kInvalidArgument);
  // PCL 1.13's reader segfaults on this one-line file; our header check refuses it.
  const std::string one_line = (dir / "one_line.pcd").string();
  std::ofstream(one_line) << "this is not a point cloud\n";
  EXPECT_EQ(LoadModel(one_line, 1.0).status().code(), absl::StatusCode::kInvalidArgument);
  // A binary PCD cut short.
  const std::string pcd = (dir / "points.pcd").string();
  OrientedPoints pts;
  for (int i = 0; i < 100; ++i)
    pts.points.emplace_back(0.01f * i, 0, 0), pts.normals.emplace_back(0, 0, 1);
  ASSERT_TRUE(SaveOrientedPointsPcd(pcd, pts).ok());
  ASSERT_TRUE(LoadModel(pcd, 1.0).ok());
  std::string pcd_bytes;
  {
    std::ifstream in(pcd, std::ios::binary);
    pcd_bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  const std::string short_pcd = (dir / "short.pcd").string();
  std::ofstream(short_pcd, std::ios::binary) << pcd_bytes.substr(0, pcd_bytes.size() - 100);
  EXPECT_EQ(LoadModel(short_pcd, 1.0).status().code(), absl::StatusCode::kInvalidArgument);
  const std::string other = (dir / "model.obj").string();
  std::ofstream(other) << "v 0 0 0\n";
  EXPECT_EQ(LoadModel(other, 1.0).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(PcdFrameTest, ReadsTheRealKinectFrameAndRejectsWrongIntrinsics) {
  SKIP_WITHOUT_SHARED_DATA();
  const std::string path = testing::SharedData() + "/kinect_milk/milk_cartoon_all_small_clorox.pcd";
  auto f = LoadPcdFrame(path, Intrinsics::Default());
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_GT(f->ValidDepthCount(), 200000u);
  EXPECT_FALSE(f->color.empty());
  Intrinsics wrong = Intrinsics::Default();
  wrong.fx = wrong.fy = 600;
  EXPECT_EQ(LoadPcdFrame(path, wrong).status().code(), absl::StatusCode::kInvalidArgument);
  Intrinsics small = Intrinsics::Default();
  small.width = 320;
  EXPECT_EQ(LoadPcdFrame(path, small).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(BopTest, WrittenDatasetReadsBackInMetres) {
  const fs::path root = TempDir("bop");
  RenderedFrame rf;
  rf.frame.intrinsics = Intrinsics::Default();
  rf.frame.depth = DepthImage(640, 480, 0.0f);
  rf.frame.depth.at(10, 20) = 0.8234f;
  rf.frame.color = ColorImage(640, 480, Rgb8{1, 2, 3});
  rf.labels = LabelImage(640, 480);
  rf.labels.at(10, 20) = 4;
  GtInstance g;
  g.object_id = 4;
  g.pose.linear() =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  g.pose.translation() = Eigen::Vector3d(0.1, -0.2, 0.9);
  g.visib_fract = 0.25;
  rf.gt.push_back(g);
  BopSceneWriter w(root.string(), (root / "test").string(), 3);
  ASSERT_TRUE(w.Add(0, rf).ok());
  ASSERT_TRUE(w.Add(5, rf).ok());
  ASSERT_TRUE(w.Finish().ok());
  for (const std::string& dir : {root.string(), (root / "test").string()}) {
    auto ds = BopDataset::Open(dir);
    ASSERT_TRUE(ds.ok()) << ds.status();
    ASSERT_EQ(ds->frames().size(), 2u);
    EXPECT_EQ(ds->frames()[1].scene_id, 3);
    EXPECT_EQ(ds->frames()[1].im_id, 5);
    auto f = ds->Read(ds->frames()[1]);
    ASSERT_TRUE(f.ok()) << f.status();
    EXPECT_NEAR(f->frame.depth.at(10, 20), 0.823, 1e-6);  // stored in whole millimetres
    EXPECT_EQ(f->frame.depth.at(11, 20), 0.0f);
    EXPECT_EQ(f->labels.at(10, 20), 4);
    EXPECT_EQ(f->frame.color.at(0, 0), (Rgb8{1, 2, 3}));
    ASSERT_EQ(f->gt.size(), 1u);
    EXPECT_EQ(f->gt[0].object_id, 4);
    EXPECT_TRUE(f->gt[0].pose.isApprox(g.pose, 1e-9));
    EXPECT_DOUBLE_EQ(f->gt[0].visib_fract, 0.25);
    EXPECT_DOUBLE_EQ(f->frame.intrinsics.fx, 525.0);
  }
  EXPECT_EQ(BopDataset::Open((root / "nothing").string()).status().code(),
            absl::StatusCode::kNotFound);
}

TEST(BopTest, ModelsInfoAndResultsCsvRoundTrip) {
  const fs::path root = TempDir("models");
  std::vector<BopModelEntry> models;
  for (const auto& p : ProceduralObjectSet()) {
    models.push_back(BopModelOf(p));
  }
  ASSERT_TRUE(WriteBopModels((root / "models").string(), models).ok());
  auto info = ReadModelsInfo((root / "models" / "models_info.json").string());
  ASSERT_TRUE(info.ok()) << info.status();
  ASSERT_EQ(info->size(), 4u);
  EXPECT_NEAR(info->at(1).diameter_m, Diameter(MakeLink().vertices), 1e-6);
  EXPECT_TRUE(info->at(2).has_symmetries);
  EXPECT_FALSE(info->at(3).has_symmetries);
  EXPECT_EQ(CubeSymmetries().size(), 23u);

  std::vector<BopResult> rows(2);
  rows[0] = {1, 2, 3, 0.75, Eigen::Isometry3d::Identity(), 0.5};
  rows[1].pose.linear() = Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
  rows[1].pose.translation() = Eigen::Vector3d(0.01, 0.02, 1.5);
  const std::string csv = (root / "r.csv").string();
  ASSERT_TRUE(WriteBopResultsCsv(csv, rows).ok());
  auto back = ReadBopResultsCsv(csv);
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->size(), 2u);
  EXPECT_EQ((*back)[0].obj_id, 3);
  EXPECT_DOUBLE_EQ((*back)[0].score, 0.75);
  EXPECT_TRUE((*back)[1].pose.isApprox(rows[1].pose, 1e-7));
  std::ifstream in(csv);
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header, "scene_id,im_id,obj_id,score,R,t,time");
  std::string line;
  std::getline(in, line);
  std::getline(in, line);
  EXPECT_NE(line.find("1500"), std::string::npos) << "t must be millimetres: " << line;
}

}  // namespace
}  // namespace scenepose
