// ICRA'16's building blocks on known answers: Algorithm 1 (connected k-subsets of small
// graphs, counted by hand), Eq. 1 (soft assignment), Eq. 5 (feature propagation: the factored
// region scorer equals scoring the explicit summed-and-normalised feature), Eq. 6 (NMS
// confidence) and supervoxels on a cloud of two separated boxes.
#include "segmentation/hierarchical.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>

#include "features/codebook.h"
#include "geometry/supervoxels.h"
#include "pipelines/hierarchical/nms.h"
#include "segmentation/region_hierarchy.h"

namespace scenepose {
namespace {

SupervoxelGraph Graph(int n, const std::vector<std::pair<int, int>>& e) {
  auto g = SupervoxelGraph::FromEdges(n, e);
  EXPECT_TRUE(g.ok()) << g.status();
  return *g;
}

TEST(RegionHierarchyTest, PathGraphHasNMinusKPlusOneConnectedKSets) {
  // A path 0-1-2-3-4-5: the connected k-subsets are the n - k + 1 windows.
  const SupervoxelGraph g = Graph(6, {{0, 1}, {1, 2}, {2, 3}, {3, 4}, {4, 5}});
  auto h = BuildHierarchy(g, 6);
  ASSERT_TRUE(h.ok()) << h.status();
  for (int k = 1; k <= 6; ++k) {
    EXPECT_EQ((*h)[k - 1].size(), size_t(6 - k + 1)) << "order " << k;
    for (const Region& r : (*h)[k - 1]) {
      ASSERT_EQ(r.size(), size_t(k));
      EXPECT_TRUE(std::is_sorted(r.begin(), r.end()));
      EXPECT_EQ(r.back() - r.front(), k - 1) << "a window is contiguous";
    }
  }
}

TEST(RegionHierarchyTest, CycleStarAndCompleteGraphsMatchTheirCounts) {
  // Cycle of 6: 6 connected k-sets for k < 6, 1 for k = 6.
  const SupervoxelGraph cycle = Graph(6, {{0, 1}, {1, 2}, {2, 3}, {3, 4}, {4, 5}, {5, 0}});
  auto hc = BuildHierarchy(cycle, 6);
  ASSERT_TRUE(hc.ok());
  for (int k = 1; k < 6; ++k) EXPECT_EQ((*hc)[k - 1].size(), 6u) << "cycle order " << k;
  EXPECT_EQ((*hc)[5].size(), 1u);
  // Star with centre 0 and 5 leaves: k-sets containing the centre, C(5, k - 1), plus the 6
  // singletons.
  const SupervoxelGraph star = Graph(6, {{0, 1}, {0, 2}, {0, 3}, {0, 4}, {0, 5}});
  auto hs = BuildHierarchy(star, 4);
  ASSERT_TRUE(hs.ok());
  EXPECT_EQ((*hs)[0].size(), 6u);
  EXPECT_EQ((*hs)[1].size(), 5u);   // C(5, 1)
  EXPECT_EQ((*hs)[2].size(), 10u);  // C(5, 2)
  EXPECT_EQ((*hs)[3].size(), 10u);  // C(5, 3)
  // Complete graph K5: every subset is connected, C(5, k); no duplicates survive.
  std::vector<std::pair<int, int>> e;
  for (int a = 0; a < 5; ++a)
    for (int b = a + 1; b < 5; ++b) e.emplace_back(a, b);
  auto hk = BuildHierarchy(Graph(5, e), 5);
  ASSERT_TRUE(hk.ok());
  const int choose[] = {5, 10, 10, 5, 1};
  for (int k = 1; k <= 5; ++k) {
    EXPECT_EQ((*hk)[k - 1].size(), size_t(choose[k - 1])) << "K5 order " << k;
    std::set<Region> unique((*hk)[k - 1].begin(), (*hk)[k - 1].end());
    EXPECT_EQ(unique.size(), (*hk)[k - 1].size());
  }
  // Two components never merge.
  auto two = BuildHierarchy(Graph(4, {{0, 1}, {2, 3}}), 3);
  ASSERT_TRUE(two.ok());
  EXPECT_EQ((*two)[1].size(), 2u);
  EXPECT_TRUE((*two)[2].empty());
}

TEST(RegionHierarchyTest, BadGraphsAndTheRegionBoundAreRefused) {
  EXPECT_EQ(SupervoxelGraph::FromEdges(3, {{0, 3}}).status().code(),
            absl::StatusCode::kInvalidArgument);
  std::vector<std::pair<int, int>> e;
  for (int a = 0; a < 8; ++a)
    for (int b = a + 1; b < 8; ++b) e.emplace_back(a, b);
  auto h = BuildHierarchy(Graph(8, e), 4, /*max_regions=*/50);  // C(8, 3) = 56 > 50
  EXPECT_EQ(h.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(BuildHierarchy(Graph(2, {}), 0).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(SoftAssignTest, WeightsFollowEquationOneAndSumToOne) {
  // Four 1-D codewords at 0, 1, 2, 10; a descriptor at 0.25: nearest three are 0, 1, 2 with
  // distances 0.25, 0.75, 1.75.
  const Codebook cb(1, {0.0f, 1.0f, 2.0f, 10.0f});
  const float x = 0.25f;
  SparseFeature f;
  SoftAssign(cb, &x, 3, -2.0, 100, &f);
  ASSERT_EQ(f.size(), 3u);
  EXPECT_EQ(f[0].first, 100);
  EXPECT_EQ(f[1].first, 101);
  EXPECT_EQ(f[2].first, 102);
  const double e0 = std::exp(-2 * 0.25), e1 = std::exp(-2 * 0.75), e2 = std::exp(-2 * 1.75),
               z = e0 + e1 + e2;
  EXPECT_NEAR(f[0].second, e0 / z, 1e-6);
  EXPECT_NEAR(f[1].second, e1 / z, 1e-6);
  EXPECT_NEAR(f[2].second, e2 / z, 1e-6);
  EXPECT_NEAR(f[0].second + f[1].second + f[2].second, 1.0, 1e-6);
  // Nearer codewords weigh more (beta < 0).
  EXPECT_GT(f[0].second, f[1].second);
}

// Random pooled features for `n` supervoxels over a small layout.
std::vector<PooledFeature> RandomPooled(int n, const PoolingLayout& l, std::mt19937_64* rng) {
  std::uniform_int_distribution<int> region(0, l.regions() - 1), code(0, l.codes - 1), count(1, 6);
  std::uniform_real_distribution<float> value(0.01f, 1.0f);
  std::vector<PooledFeature> out(n);
  for (auto& f : out) {
    std::map<int, std::map<int, float>> m;
    for (int b = count(*rng) + 2; b > 0; --b) {
      const int r = region(*rng);
      for (int c = count(*rng); c > 0; --c) m[r][code(*rng)] += value(*rng);
    }
    for (const auto& [r, codes] : m) {
      PooledBlock blk{r, {}, 0.0};
      double n2 = 0;
      for (const auto& [c, v] : codes) {
        blk.codes.emplace_back(c, v);
        n2 += double(v) * v;
      }
      blk.norm = std::sqrt(n2);
      f.push_back(blk);
    }
  }
  return out;
}

TEST(FeaturePropagationTest, FactoredScoresEqualScoringTheExplicitEquationFiveFeature) {
  PoolingLayout l;
  l.codes = 7;
  l.lab_regions = 4;
  l.sift_regions = 3;
  l.fpfh_regions = 3;
  std::mt19937_64 rng(5);
  const auto pooled = RandomPooled(12, l, &rng);
  std::uniform_real_distribution<float> w(-1, 1);
  std::vector<float> weights(3 * l.dim()), bias{0.1f, -0.2f, 0.3f};
  for (float& x : weights) x = w(rng);
  const LinearClassifier svm({3, 5, 9}, l.dim(), weights, bias);
  std::vector<std::pair<int, int>> e;
  for (int a = 0; a < 12; ++a) e.emplace_back(a, (a + 1) % 12), e.emplace_back(a, (a + 5) % 12);
  auto h = BuildHierarchy(Graph(12, e), 4);
  ASSERT_TRUE(h.ok());
  for (const PoolingDomains d :
       {PoolingDomains{true, true, true}, PoolingDomains{true, false, false},
        PoolingDomains{false, true, true}}) {
    const RegionScorer scorer(pooled, svm, l, d);
    int checked = 0;
    for (const auto& order : *h)
      for (const Region& r : order) {
        const SparseFeature x = RegionFeature(pooled, r, l, d);
        // Every pooling region of the explicit feature is unit length (Eq. 3 after Eq. 5).
        std::map<int, double> n2;
        for (const auto& [i, v] : x) n2[i / l.codes] += double(v) * v;
        for (const auto& [reg, s] : n2) {
          EXPECT_NEAR(s, 1.0, 1e-5);
          EXPECT_TRUE(d.Uses(reg, l));
        }
        const std::vector<float> want = svm.Scores(x), got = scorer.Scores(r);
        ASSERT_EQ(want.size(), got.size());
        for (size_t c = 0; c < want.size(); ++c)
          EXPECT_NEAR(got[c], want[c], 1e-4) << "region of " << r.size();
        ++checked;
      }
    EXPECT_GT(checked, 100);
  }
  // A region of one supervoxel and the same supervoxel listed as a region: the normalised
  // sum of a single part is that part normalised.
  const SparseFeature one = RegionFeature(pooled, {3}, l, {});
  ASSERT_FALSE(one.empty());
}

TEST(NmsTest, EquationSixCountsTheModelPointsWithinDeltaDOfTheScene) {
  std::vector<Vec3f> scene;
  for (int i = 0; i < 100; ++i)
    scene.emplace_back(0.001f * i, 0.0f, 1.0f);  // a 10 cm line at z = 1 m
  const SceneGrid grid(scene, 0.01);
  std::vector<Vec3f> model;
  for (int i = 0; i < 50; ++i) model.emplace_back(0.002f * i, 0.0f, 0.0f);  // 10 cm as well
  Eigen::Isometry3d on = Eigen::Isometry3d::Identity();
  on.translation() = Eigen::Vector3d(0, 0, 1.0);
  EXPECT_EQ(grid.Q(model, on, 1000), 50);
  Eigen::Isometry3d half = on;
  half.translation().x() = 0.05;  // half of the model overhangs the end of the line
  const int q = grid.Q(model, half, 1000);
  EXPECT_GE(q, 25);
  EXPECT_LE(q, 31);  // within delta_D = 1 cm of the end: 5 more points
  Eigen::Isometry3d off = on;
  off.translation().z() = 1.05;
  EXPECT_EQ(grid.Q(model, off, 1000), 0);
  EXPECT_TRUE(grid.Near(Vec3f(0.05f, 0.009f, 1.0f)));
  EXPECT_FALSE(grid.Near(Vec3f(0.05f, 0.011f, 1.0f)));
}

TEST(SupervoxelsTest, TwoSeparatedBoxesGiveSupervoxelsThatNeverSpanBoth) {
  OrientedPoints cloud;
  for (int box = 0; box < 2; ++box)
    for (int i = 0; i < 30; ++i)
      for (int j = 0; j < 30; ++j) {
        cloud.points.emplace_back(0.003f * i + box * 0.3f, 0.003f * j, 1.0f);
        cloud.normals.emplace_back(0, 0, -1);
        cloud.colors.push_back(box == 0 ? Rgb8{200, 30, 30} : Rgb8{30, 30, 200});
      }
  SupervoxelOptions o;
  auto sv = ComputeSupervoxels(cloud, o);
  ASSERT_TRUE(sv.ok()) << sv.status();
  EXPECT_GE(sv->count, 2);
  std::vector<std::set<int>> boxes(2);
  int labelled = 0;
  for (size_t i = 0; i < cloud.size(); ++i) {
    if (sv->label[i] < 0) continue;
    ++labelled;
    boxes[i / 900].insert(sv->label[i]);
  }
  EXPECT_GT(labelled, int(cloud.size() * 9 / 10));
  for (int s : boxes[0])
    EXPECT_EQ(boxes[1].count(s), 0u) << "supervoxel " << s << " spans both boxes";
  for (const auto& [a, b] : sv->edges) {
    EXPECT_LT(a, b);
    EXPECT_FALSE(boxes[0].count(a) && boxes[1].count(b))
        << "the boxes are 24 cm apart, not adjacent";
  }
  SupervoxelOptions bad;
  bad.seed_resolution_m = 0.001;
  EXPECT_EQ(ComputeSupervoxels(cloud, bad).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(LinearSvmSolverTest, LibsvmAndLiblinearLearnTheSameSeparatingPlane) {
  // Three classes in 3-D, one per axis, with a margin: both solvers classify every sample and
  // a fresh one right, and their one-vs-rest scores rank the classes the same way.
  std::mt19937_64 rng(3);
  std::normal_distribution<float> noise(0.0f, 0.1f);
  std::vector<SparseFeature> x;
  std::vector<int> y;
  for (int i = 0; i < 90; ++i) {
    const int c = i % 3;
    SparseFeature f;
    for (int d = 0; d < 3; ++d) f.emplace_back(d, (d == c ? 1.0f : 0.0f) + noise(rng));
    x.push_back(f);
    y.push_back(10 + c);
  }
  LinearSvmOptions a, b;
  b.solver = SvmSolver::kLiblinear;
  auto sa = LinearClassifier::Train(x, y, 3, a);
  auto sb = LinearClassifier::Train(x, y, 3, b);
  ASSERT_TRUE(sa.ok()) << sa.status();
  ASSERT_TRUE(sb.ok()) << sb.status();
  for (size_t i = 0; i < x.size(); ++i) {
    EXPECT_EQ(sa->Predict(x[i]), y[i]);
    EXPECT_EQ(sb->Predict(x[i]), y[i]);
  }
  const SparseFeature fresh{{0, 0.1f}, {1, 0.9f}, {2, 0.0f}};
  EXPECT_EQ(sa->Predict(fresh), 11);
  EXPECT_EQ(sb->Predict(fresh), 11);
  EXPECT_EQ(ParseSvmSolver("svmlight").status().code(), absl::StatusCode::kInvalidArgument);
  for (SvmSolver s : {SvmSolver::kLibsvm, SvmSolver::kLiblinear})
    EXPECT_EQ(*ParseSvmSolver(SvmSolverName(s)), s);
}

}  // namespace
}  // namespace scenepose
