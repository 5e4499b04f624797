// Known-answer case for a defect of PCL 1.13's ObjRecRANSAC port, found because the asan
// preset reported leaks from pcl::recognition::ORROctreeZProjection::build under
// PclObjRecRansacTest. In orr_octree_zprojection.cpp, build() projects every full leaf with
//   this->getPixelCoordinates (full_leave->getCenter(), num_pixels_x_, num_pixels_y_);
// i.e. it passes its own grid size as the output arguments, so after build the grid size is
// the pixel of the last leaf. Two consequences, both shown here on a flat 20 x 20 patch:
//  - getPixel() bounds-checks against that smaller size and answers nullptr for occupied
//    pixels beyond it (ObjRecRANSAC then misses scene points when it tests hypotheses);
//  - clear() frees only that many rows, so every build leaks the rest (the LeakSanitizer
//    report, suppressed for libpcl_recognition in tests/lsan.supp).
// The test asserts what 1.13 does; when it fails, PCL has fixed build() and the suppression
// can go.
#include <gtest/gtest.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/recognition/ransac_based/orr_octree.h>
#include <pcl/recognition/ransac_based/orr_octree_zprojection.h>

#include <cstdio>

namespace {

TEST(PclZProjectionTest, BuildOverwritesItsGridSizeWithTheLastLeafsPixel) {
  pcl::PointCloud<pcl::PointXYZ> points;
  for (int i = 0; i < 20; ++i) {
    for (int j = 0; j < 20; ++j) points.push_back({0.005f + 0.01f * i, 0.005f + 0.01f * j, 1.0f});
  }
  pcl::recognition::ORROctree octree;
  octree.build(points, 0.01f);
  const auto& leaves = octree.getFullLeaves();
  ASSERT_EQ(leaves.size(), 400u);  // one leaf per point: 1 cm voxels, points at their centres

  pcl::recognition::ORROctreeZProjection projection;
  projection.build(octree, 0.001f, 0.001f);
  // One pixel per leaf: the patch is one voxel thick.
  EXPECT_EQ(projection.getFullPixels().size(), 400u);
  int nx = 0, ny = 0;
  projection.getNumberOfPixels(nx, ny);
  size_t reachable = 0;
  for (const auto* leaf : leaves) reachable += projection.getPixel(leaf->getCenter()) != nullptr;
  std::printf(
      "PCL 1.13 ORROctreeZProjection of a 20 x 20 patch: grid %d x %d, %zu of %zu occupied pixels "
      "reachable through getPixel\n",
      nx, ny, reachable, leaves.size());
  // A correct build would report a 20 x 20 grid and reach all 400.
  EXPECT_LT(nx * ny, 400);
  EXPECT_LT(reachable, leaves.size());
}

}  // namespace
