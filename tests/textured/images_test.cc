// SIFT + FLANN (the textured pipeline's feature stages) on real images from OpenCV's
// documentation data (../shared/data/images_2d): the Oxford graffiti pair against its
// ground-truth homography, and the textured box found in a cluttered scene with a consistent
// geometric fit. Depth is a flat 1 m plane here; only the 2-D side is under test.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "io/image_io.h"
#include "test_support.h"
#include "textured/textured.h"

namespace scenepose {
namespace {

Frame FlatFrame(const std::string& png) {
  auto c = ReadColorImage(png);
  EXPECT_TRUE(c.ok()) << c.status();
  Frame f;
  f.intrinsics = Intrinsics::Default();
  f.intrinsics.width = c->width;
  f.intrinsics.height = c->height;
  f.intrinsics.cx = c->width / 2.0;
  f.intrinsics.cy = c->height / 2.0;
  f.color = *c;
  f.depth = DepthImage(c->width, c->height, 1.0f);
  return f;
}

struct Matched {
  std::vector<cv::Point2f> a, b;
};

// Features of `model_png` as a one-object model, matched from `scene_png` (Lowe's ratio 0.8).
Matched MatchImages(const std::string& model_png,
                    const std::string& scene_png,
                    int checks = MatchOptions{}.checks) {
  const Frame model = FlatFrame(model_png), scene = FlatFrame(scene_png);
  SiftOptions so;
  auto fm = ExtractFeatures3d(model, {}, so);
  auto fs = ExtractFeatures3d(scene, {}, so);
  EXPECT_TRUE(fm.ok() && fs.ok());
  EXPECT_GT(fm->size(), 100u);
  EXPECT_GT(fs->size(), 100u);
  TexturedObjectModel obj;
  obj.id = 1;
  obj.features = *fm;
  for (const auto& p : obj.features.points) obj.extent.Extend(p);
  MatchOptions mo;
  mo.ratio_distinct_m = 0;  // one view: no copies of a keypoint, plain second neighbour
  mo.checks = mo.shared_checks = checks;
  auto tm = TexturedModel::Build({obj}, mo);
  EXPECT_TRUE(tm.ok()) << tm.status();
  Matched m;
  for (auto [s, j] : tm->Match(0, *fs, mo)) {
    m.a.emplace_back(fm->pixels[j].x(), fm->pixels[j].y());
    m.b.emplace_back(fs->pixels[s].x(), fs->pixels[s].y());
  }
  return m;
}

// The Oxford set's ground-truth homography from graf1 to graf3.
cv::Mat GraffitiHomography(const std::string& dir) {
  cv::FileStorage fsx(dir + "H1to3p.xml", cv::FileStorage::READ);
  cv::Mat H;
  fsx["H13"] >> H;
  return H;
}

TEST(SiftFlannImagesTest, GraffitiMatchesAgreeWithTheGroundTruthHomography) {
  SKIP_WITHOUT_SHARED_DATA();
  const std::string dir = testing::SharedData() + "/images_2d/";
  const cv::Mat H = GraffitiHomography(dir);
  ASSERT_EQ(H.rows, 3);
  auto agree = [&](const Matched& m) {
    std::vector<cv::Point2f> mapped;
    cv::perspectiveTransform(m.a, mapped, H);
    int within = 0;
    for (size_t i = 0; i < mapped.size(); ++i) within += cv::norm(mapped[i] - m.b[i]) < 3.0;
    return within;
  };
  const Matched m = MatchImages(dir + "graf1.png", dir + "graf3.png");  // FLANN, 32 checks
  const Matched exact = MatchImages(dir + "graf1.png", dir + "graf3.png", 1 << 20);  // every leaf
  ASSERT_GT(m.a.size(), 50u);
  const int within = agree(m), within_exact = agree(exact);
  std::printf(
      "graf1 -> graf3: %zu ratio-test matches, %d within 3 px of the true homography "
      "(exhaustive search: %zu, %d)\n",
      m.a.size(), within, exact.a.size(), within_exact);
  EXPECT_GE(within, 300);  // 40 degrees of viewpoint change: many, not all, survive
  EXPECT_GT(double(within) / m.a.size(), 0.5);
  // The approximate search keeps nearly all the correct matches an exhaustive one finds.
  EXPECT_GE(within, 0.9 * within_exact);
}

TEST(SiftFlannImagesTest, FindsTheBoxInTheClutteredScene) {
  SKIP_WITHOUT_SHARED_DATA();
  const std::string dir = testing::SharedData() + "/images_2d/";
  const Matched m = MatchImages(dir + "box.png", dir + "box_in_scene.png");
  ASSERT_GE(m.a.size(), 20u);
  cv::Mat inl;
  const cv::Mat H = cv::findHomography(m.a, m.b, cv::RANSAC, 3.0, inl, 2000, 0.999);
  ASSERT_FALSE(H.empty());
  const int inliers = cv::countNonZero(inl);
  std::printf("box -> box_in_scene: %zu matches, %d homography inliers\n", m.a.size(), inliers);
  EXPECT_GE(inliers, 25);
  EXPECT_GT(double(inliers) / m.a.size(), 0.5);
  // The box outline lands inside the scene as a convex quadrilateral of plausible size.
  const std::vector<cv::Point2f> corners{{0, 0}, {324, 0}, {324, 223}, {0, 223}};
  std::vector<cv::Point2f> out;
  cv::perspectiveTransform(corners, out, H);
  for (const auto& p : out) {
    EXPECT_GT(p.x, -5);
    EXPECT_LT(p.x, 517);
    EXPECT_GT(p.y, -5);
    EXPECT_LT(p.y, 389);
  }
  EXPECT_TRUE(cv::isContourConvex(out));
  const double area = cv::contourArea(out);
  EXPECT_GT(area, 0.1 * 324 * 223);
  EXPECT_LT(area, 1.0 * 324 * 223);
  // An unrelated image gives no such fit.
  const Matched none = MatchImages(dir + "box.png", dir + "graf1.png");
  int stray = 0;
  if (none.a.size() >= 4) {
    cv::Mat inl2;
    const cv::Mat H2 = cv::findHomography(none.a, none.b, cv::RANSAC, 3.0, inl2, 2000, 0.999);
    if (!H2.empty()) stray = cv::countNonZero(inl2);
  }
  EXPECT_LT(stray, inliers / 3);
}

// Lowe's matching of one scene against several objects: one index over both objects' features
// keeps each object's correct matches (those the ground-truth homography confirms) as one index
// per object does, and the answer does not depend on the number of search threads.
TEST(SiftFlannImagesTest, OneIndexOverTwoObjectsKeepsEachObjectsCorrectMatches) {
  SKIP_WITHOUT_SHARED_DATA();
  const std::string dir = testing::SharedData() + "/images_2d/";
  const cv::Mat H = GraffitiHomography(dir);
  ASSERT_EQ(H.rows, 3);
  SiftOptions so;
  auto graf = ExtractFeatures3d(FlatFrame(dir + "graf1.png"), {}, so);
  auto box = ExtractFeatures3d(FlatFrame(dir + "box.png"), {}, so);
  auto scene = ExtractFeatures3d(FlatFrame(dir + "graf3.png"), {}, so);
  ASSERT_TRUE(graf.ok() && box.ok() && scene.ok());
  std::vector<TexturedObjectModel> objs(2);
  objs[0].id = 7, objs[0].features = *graf;
  objs[1].id = 9, objs[1].features = *box;
  for (auto& o : objs)
    for (const auto& p : o.features.points) o.extent.Extend(p);
  auto correct = [&](const TexturedModel::Matches& m) {  // graffiti matches the homography confirms
    std::vector<cv::Point2f> a, mapped;
    for (auto [s, j] : m) a.emplace_back(graf->pixels[j].x(), graf->pixels[j].y());
    if (a.empty()) return 0;
    cv::perspectiveTransform(a, mapped, H);
    int within = 0;
    for (size_t i = 0; i < m.size(); ++i) {
      const auto& b = scene->pixels[m[i].first];
      within += cv::norm(mapped[i] - cv::Point2f(b.x(), b.y())) < 3.0;
    }
    return within;
  };
  MatchOptions own;
  own.one_index = false;
  own.ratio_distinct_m = 0;
  MatchOptions shared = own;
  shared.one_index = true;
  auto m_own = TexturedModel::Build(objs, own);
  auto m_shared = TexturedModel::Build(objs, shared);
  ASSERT_TRUE(m_own.ok() && m_shared.ok());
  EXPECT_FALSE(m_own->one_index());
  EXPECT_TRUE(m_shared->one_index());
  const auto a = m_own->Match({0, 1}, *scene, own), b = m_shared->Match({0, 1}, *scene, shared);
  ASSERT_EQ(a.size(), 2u);
  ASSERT_EQ(b.size(), 2u);
  const int ca = correct(a[0]), cb = correct(b[0]);
  std::printf(
      "graf3 against graffiti + box: per-object indices %zu / %zu matches (%d correct), one index "
      "%zu / %zu (%d)\n",
      a[0].size(), a[1].size(), ca, b[0].size(), b[1].size(), cb);
  EXPECT_GE(ca, 300);
  EXPECT_GE(cb, 0.95 * ca);
  // The box is not in the scene: its matches are the ratio test's leftovers, no more of them
  // with one index (a graffiti feature's nearest neighbours are graffiti features).
  EXPECT_LE(b[1].size(), a[1].size());
  // Indices into each object's own features, whichever index found them.
  for (auto [s, j] : b[1]) {
    ASSERT_GE(j, 0);
    ASSERT_LT(size_t(j), box->size());
    ASSERT_LT(size_t(s), scene->size());
  }
  // Only the objects asked for, in the order asked; the same answer on two threads.
  const auto box_only = m_shared->Match({1}, *scene, shared, 2);
  ASSERT_EQ(box_only.size(), 1u);
  EXPECT_EQ(box_only[0], b[1]);
  EXPECT_EQ(m_shared->Match({0, 1}, *scene, shared, 2), b);
  EXPECT_EQ(m_own->Match({1, 0}, *scene, own, 2)[1], a[0]);
}

}  // namespace
}  // namespace scenepose
