// Known-answer tests of the ISRR'15 segmentation's parts: LAB regions, integral-image pooling
// against direct pooling, the hard encoder and hierarchical k-means, the linear SVM's primal
// weights, CSHOT at a subset of points, and refusal of corrupt trained files.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "features/codebook.h"
#include "features/cshot.h"
#include "features/fpfh.h"
#include "pooling/integral_pooling.h"
#include "pooling/lab_pooling.h"
#include "segmentation/linear_svm.h"
#include "segmentation/midlevel.h"

namespace scenepose {
namespace {
namespace fs = std::filesystem;

// A wavy, multicoloured 10 x 10 cm patch at 0.8 m with exact normals, points 5 mm apart.
OrientedPoints WavyPatch() {
  OrientedPoints c;
  for (int i = 0; i < 21; ++i)
    for (int j = 0; j < 21; ++j) {
      const float x = -0.05f + 0.005f * i, y = -0.05f + 0.005f * j;
      const float z = 0.8f + 0.01f * std::sin(60.0f * x) * std::cos(40.0f * y);
      const float dzdx = 0.6f * std::cos(60.0f * x) * std::cos(40.0f * y);
      const float dzdy = -0.4f * std::sin(60.0f * x) * std::sin(40.0f * y);
      c.points.emplace_back(x, y, z);
      c.normals.push_back(Vec3f(dzdx, dzdy, -1.0f).normalized());
      c.colors.push_back(
          Rgb8{static_cast<uint8_t>(40 + 10 * i), static_cast<uint8_t>(200 - 8 * j), 90});
    }
  return c;
}

// Training describes only the voxels its windows read (ComputeCshotAt); those rows must be the
// rows the full call gives the same points, since the support is still the whole cloud.
TEST(CshotTest, DescribingASubsetGivesTheFullCallsRows) {
  const OrientedPoints cloud = WavyPatch();
  const CshotOptions o{0.03, 1};
  auto all = ComputeCshot(cloud, o);
  ASSERT_TRUE(all.ok()) << all.status();
  const std::vector<int> at{220, 0, 37, 440, 221};
  auto some = ComputeCshotAt(cloud, at, o);
  ASSERT_TRUE(some.ok()) << some.status();
  ASSERT_EQ(some->count, 5);
  int valid = 0;
  for (int r = 0; r < 5; ++r) {
    const int p = at[r];
    EXPECT_EQ(some->valid[r], all->valid[p]) << "point " << p;
    valid += some->valid[r];
    for (int k = 0; k < CshotDescriptors::kShapeDim; ++k)
      ASSERT_FLOAT_EQ(some->shape[size_t(r) * CshotDescriptors::kShapeDim + k],
                      all->shape[size_t(p) * CshotDescriptors::kShapeDim + k]);
    for (int k = 0; k < CshotDescriptors::kColorDim; ++k)
      ASSERT_FLOAT_EQ(some->color[size_t(r) * CshotDescriptors::kColorDim + k],
                      all->color[size_t(p) * CshotDescriptors::kColorDim + k]);
  }
  EXPECT_GE(valid, 3);  // the centre points have a full support, so their rows are compared
  auto none = ComputeCshotAt(cloud, {}, o);
  ASSERT_TRUE(none.ok());
  EXPECT_EQ(none->count, 0);
  EXPECT_EQ(ComputeCshotAt(cloud, {3, 441}, o).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ComputeCshotAt(cloud, {-1}, o).status().code(), absl::StatusCode::kInvalidArgument);
}

// The same for FPFH (hierarchical training's seeds): PCL computes the simplified histograms of
// the described points' neighbours only, and the rows must not change.
TEST(FpfhTest, DescribingASubsetGivesTheFullCallsRows) {
  const OrientedPoints cloud = WavyPatch();
  const FpfhOptions o{0.02, 1};
  auto all = ComputeFpfh(cloud, o);
  ASSERT_TRUE(all.ok()) << all.status();
  const std::vector<int> at{220, 0, 37, 440, 221};
  auto some = ComputeFpfhAt(cloud, at, o);
  ASSERT_TRUE(some.ok()) << some.status();
  ASSERT_EQ(some->count, 5);
  for (int r = 0; r < 5; ++r) {
    const int p = at[r];
    ASSERT_EQ(some->valid[r], all->valid[p]) << "point " << p;
    EXPECT_TRUE(some->valid[r]);
    for (int k = 0; k < FpfhDescriptors::kDim; ++k)
      ASSERT_FLOAT_EQ(some->rows[size_t(r) * FpfhDescriptors::kDim + k],
                      all->rows[size_t(p) * FpfhDescriptors::kDim + k]);
  }
  EXPECT_EQ(ComputeFpfhAt(cloud, {441}, o).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(LabPoolingTest, RegionsOfFourLevelsAndKnownColours) {
  EXPECT_EQ(LabRegionCount(4), 100);  // 1 + 8 + 27 + 64
  const Vec3f white = RgbToLab({255, 255, 255}), black = RgbToLab({0, 0, 0}),
              red = RgbToLab({255, 0, 0});
  EXPECT_NEAR(white.x(), 100.0, 0.01);
  EXPECT_NEAR(white.y(), 0.0, 0.01);
  EXPECT_NEAR(white.z(), 0.0, 0.01);
  EXPECT_NEAR(black.x(), 0.0, 0.01);
  EXPECT_NEAR(red.x(), 53.24, 0.05);  // sRGB red, D65
  EXPECT_NEAR(red.y(), 80.09, 0.05);
  EXPECT_NEAR(red.z(), 67.20, 0.05);
  int r[4];
  LabRegions(white, 4, r);
  // Level 1 has one region; at level 3 (offset 1 + 8) white falls in the top L bin and the
  // middle a and b bins (a = b = 0 sits on a bin edge at even levels).
  EXPECT_EQ(r[0], 0);
  EXPECT_EQ(r[2], 9 + (2 * 3 + 1) * 3 + 1);
  LabRegions(black, 4, r);
  EXPECT_EQ(r[2], 9 + (0 * 3 + 1) * 3 + 1);
  LabRegions(red, 4, r);  // L 53 -> bin 2 of 4, a 80 -> bin 3, b 67 -> bin 3
  EXPECT_EQ(r[3], 36 + (2 * 4 + 3) * 4 + 3);
  for (int l = 0; l < 4; ++l) {
    LabRegions(red, 4, r);
    const int lo = LabRegionCount(l), hi = LabRegionCount(l + 1);
    EXPECT_GE(r[l], lo);
    EXPECT_LT(r[l], hi);
  }
}

std::vector<PoolingPoint> RandomPoints(int n, int w, int h, int cells, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> du(0, w - 1), dv(0, h - 1), dc(0, cells - 1);
  // Points cluster in a few blobs so that cells have small boxes, as objects do.
  std::vector<PoolingPoint> pts(n);
  for (auto& p : pts) {
    const int blob = int(rng() % 4);
    p.u = std::clamp(du(rng) / 3 + blob * w / 4, 0, w - 1);
    p.v = dv(rng);
    p.num_cells = 8;
    for (int k = 0; k < 8; ++k) p.cells[k] = (dc(rng) / 8) * 8 + k;  // 8 distinct cells per point
  }
  return pts;
}

TEST(IntegralPoolingTest, EqualsDirectPoolingOverWindows) {
  const int w = 128, h = 96, cells = 40000;
  const auto pts = RandomPoints(3000, w, h, cells, 7);
  const int max_half = 6;
  const SparseIntegralImages ii = SparseIntegralImages::Build(pts, w, h, max_half);
  std::mt19937_64 rng(3);
  std::uniform_int_distribution<int> cu(-3, w + 2), cv(-3, h + 2),
      half(0, 9);  // some beyond max_half
  SparseCounts fast;
  int nonempty = 0;
  for (int k = 0; k < 400; ++k) {
    const int u = cu(rng), v = cv(rng), hu = half(rng), hv = half(rng);
    const PoolWindow win{u - hu, v - hv, u + hu, v + hv};
    ii.Pool(win, &fast);
    const SparseCounts direct = DirectPool(pts, win);
    ASSERT_EQ(fast, direct) << "window " << win.u0 << "," << win.v0 << " - " << win.u1 << ","
                            << win.v1;
    nonempty += !direct.empty();
  }
  EXPECT_GT(nonempty, 200);
  // The whole grid is every point.
  ii.Pool({0, 0, w - 1, h - 1}, &fast);
  uint64_t total = 0;
  for (const auto& c : fast) total += c.second;
  EXPECT_EQ(total, 3000u * 8);
  // Far below dense float images of every cell (40,000 x 129 x 97 x 4 B = 2 GB).
  std::printf("sparse integral images: %d occupied cells, %.1f MB\n", ii.occupied_cells(),
              ii.memory_bytes() / 1e6);
  EXPECT_LT(ii.memory_bytes(), size_t(200) << 20);
}

TEST(IntegralPoolingTest, WideCountsBeyondSixteenBits) {
  // 70,000 points on one pixel: 16-bit counts would wrap.
  std::vector<PoolingPoint> pts(70000);
  for (auto& p : pts) {
    p.u = 5, p.v = 4, p.num_cells = 2;
    p.cells[0] = 11, p.cells[1] = 12;
  }
  const auto ii = SparseIntegralImages::Build(pts, 10, 8, 2);
  SparseCounts c;
  ii.Pool({4, 3, 6, 5}, &c);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c[0], (std::pair<int32_t, uint32_t>(11, 70000)));
  ii.Pool({6, 0, 9, 7}, &c);
  EXPECT_TRUE(c.empty());
}

TEST(IntegralPoolingTest, PerRegionL2Normalisation) {
  // Region 0: counts 3 and 4 -> 0.6, 0.8; region 2 (cells 800..1199 at 400 codes): one count.
  const SparseCounts c{{5, 3}, {399, 4}, {801, 7}};
  const SparseFeature f = NormalisePooled(c, 400);
  ASSERT_EQ(f.size(), 3u);
  EXPECT_FLOAT_EQ(f[0].second, 0.6f);
  EXPECT_FLOAT_EQ(f[1].second, 0.8f);
  EXPECT_FLOAT_EQ(f[2].second, 1.0f);
}

TEST(CodebookTest, HardEncoderPicksTheNearestCodeword) {
  const Codebook cb(2, {0, 0, 10, 0, 0, 10});
  const std::vector<float> x{1, 1, 9, 2, 2, 7, 5.1f, 4.9f};
  const auto code = cb.Encode(x.data(), 4);
  EXPECT_EQ(code, (std::vector<int>{0, 1, 2, 1}));
  const std::vector<uint8_t> valid{1, 0, 1, 1};
  EXPECT_EQ(cb.Encode(x.data(), 4, &valid)[1], -1);
}

TEST(CodebookTest, HierarchicalKMeansRecoversSeparatedClustersAndRoundTrips) {
  std::mt19937_64 rng(1);
  std::normal_distribution<float> noise(0.0f, 0.05f);
  const std::vector<std::array<float, 3>> means{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  std::vector<float> rows;
  for (int i = 0; i < 800; ++i) {
    const auto& m = means[i % 4];
    for (int j = 0; j < 3; ++j) rows.push_back(m[j] + noise(rng));
  }
  CodebookOptions o;
  o.codewords = 4;
  auto cb = Codebook::Train(rows, 3, o);
  ASSERT_TRUE(cb.ok()) << cb.status();
  ASSERT_EQ(cb->size(), 4);
  for (const auto& m : means) {  // every true mean has a codeword within 0.02
    double best = 1e9;
    for (int k = 0; k < 4; ++k) {
      double d = 0;
      for (int j = 0; j < 3; ++j) d += std::pow(cb->centers()[k * 3 + j] - m[j], 2);
      best = std::min(best, std::sqrt(d));
    }
    EXPECT_LT(best, 0.02);
  }
  auto again = Codebook::Train(rows, 3, o);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->centers(), cb->centers()) << "the same seed gives the same codebook";
  // Fewer distinct rows than K give fewer codewords.
  auto few = Codebook::Train({1, 1, 1, 1, 1, 1}, 3, o);
  ASSERT_TRUE(few.ok());
  EXPECT_EQ(few->size(), 1);

  const fs::path dir = fs::temp_directory_path() / ("scenepose_cb_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string path = (dir / "cb.bin").string();
  ASSERT_TRUE(cb->Save(path).ok());
  auto loaded = Codebook::Load(path, 3);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ(loaded->centers(), cb->centers());
  EXPECT_EQ(Codebook::Load(path, 352).status().code(), absl::StatusCode::kInvalidArgument);
  fs::resize_file(path, fs::file_size(path) - 4);
  EXPECT_EQ(Codebook::Load(path).status().code(), absl::StatusCode::kInvalidArgument);
  std::ofstream(path) << "not a codebook";
  EXPECT_EQ(Codebook::Load(path).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(Codebook::Load((dir / "missing.bin").string()).status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(Codebook::Train({}, 3, o).status().code(), absl::StatusCode::kInvalidArgument);
  fs::remove_all(dir);
}

TEST(LinearSvmTest, PrimalWeightsOfAKnownMarginAndOneVsRest) {
  // Two points at x = +1 (class 7) and x = -1 (class 3), hard margin: w = +-1, b = 0.
  LinearSvmOptions o;
  o.c = 100.0;
  auto two = LinearClassifier::Train({{{0, 1.0f}}, {{0, -1.0f}}}, {7, 3}, 2, o);
  ASSERT_TRUE(two.ok()) << two.status();
  ASSERT_EQ(two->classes(), (std::vector<int>{3, 7}));
  EXPECT_NEAR(two->weights(1)[0], 1.0, 1e-3);
  EXPECT_NEAR(two->weights(0)[0], -1.0, 1e-3);
  EXPECT_NEAR(two->bias(1), 0.0, 1e-3);
  EXPECT_EQ(two->Predict({{0, 0.3f}}), 7);
  EXPECT_EQ(two->Predict({{0, -0.3f}}), 3);
  // Three classes on three axes, one-vs-rest.
  std::vector<SparseFeature> x;
  std::vector<int> y;
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<float> u(0.6f, 1.0f), n(0.0f, 0.3f);
  for (int i = 0; i < 90; ++i) {
    const int c = i % 3;
    SparseFeature f;
    for (int j = 0; j < 3; ++j) f.emplace_back(j, j == c ? u(rng) : n(rng));
    x.push_back(f);
    y.push_back(c == 0 ? 0 : c + 10);
  }
  auto three = LinearClassifier::Train(x, y, 3, LinearSvmOptions{});
  ASSERT_TRUE(three.ok()) << three.status();
  int right = 0;
  for (size_t i = 0; i < x.size(); ++i) right += three->Predict(x[i]) == y[i];
  EXPECT_EQ(right, 90);
  const fs::path dir = fs::temp_directory_path() / ("scenepose_svm_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string path = (dir / "svm.bin").string();
  ASSERT_TRUE(three->Save(path).ok());
  auto loaded = LinearClassifier::Load(path, 3);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ(loaded->classes(), three->classes());
  EXPECT_EQ(loaded->Scores(x[4]), three->Scores(x[4]));
  EXPECT_EQ(LinearClassifier::Load(path, 40000).status().code(),
            absl::StatusCode::kInvalidArgument);
  fs::resize_file(path, 20);
  EXPECT_EQ(LinearClassifier::Load(path).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(LinearClassifier::Train(x, std::vector<int>(90, 1), 3, {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace scenepose
