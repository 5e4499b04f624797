// Known answers for the geometric stages of the textured pipeline (ICARCV'14): Kabsch / SVD
// poses, SORSAC and the RANSAC baseline with 50 % random outliers, mean shift of two
// instances, and pose combination.
#include "textured/sorsac.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "textured/textured.h"

namespace scenepose {
namespace {

Eigen::Isometry3d SomePose(double angle, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  T.translation() = t;
  return T;
}

double AngleDeg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return Eigen::AngleAxisd(a.rotation().transpose() * b.rotation()).angle() * 180.0 / M_PI;
}

// Points on the faces of a 12 x 8 x 5 cm box (object frame), like keypoints on a carton.
std::vector<Vec3f> BoxKeypoints(int n, std::mt19937_64& rng) {
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::uniform_int_distribution<int> face(0, 5);
  const Vec3f half(0.06f, 0.04f, 0.025f);
  std::vector<Vec3f> p;
  for (int i = 0; i < n; ++i) {
    Vec3f q(u(rng) * half.x(), u(rng) * half.y(), u(rng) * half.z());
    const int f = face(rng);
    q[f / 2] = (f % 2 ? 1.f : -1.f) * half[f / 2];
    p.push_back(q);
  }
  return p;
}

TEST(RigidFitTest, ExactCorrespondencesGiveThePoseBack) {
  std::mt19937_64 rng(3);
  const auto model = BoxKeypoints(20, rng);
  const Eigen::Isometry3d T = SomePose(1.1, {0.2, -0.7, 0.4}, {0.1, -0.05, 0.8});
  std::vector<Vec3f> scene;
  for (const auto& p : model) scene.push_back((T * p.cast<double>()).cast<float>());
  const auto fit = EstimateRigid(model, scene);
  ASSERT_TRUE(fit.has_value());
  EXPECT_LT(AngleDeg(*fit, T), 1e-3);
  EXPECT_LT((fit->translation() - T.translation()).norm(), 1e-6);
  EXPECT_NEAR(fit->linear().determinant(), 1.0, 1e-9);  // a rotation, never a reflection
  // Four non-coplanar points are enough (Alg. 1's sample size).
  const auto four = EstimateRigid(model, scene, {0, 5, 9, 13});
  ASSERT_TRUE(four.has_value());
  EXPECT_LT((four->translation() - T.translation()).norm(), 1e-5);
}

TEST(RigidFitTest, NoisyCorrespondencesStayWithinTheNoise) {
  std::mt19937_64 rng(4);
  const auto model = BoxKeypoints(200, rng);
  const Eigen::Isometry3d T = SomePose(-2.3, {1, 1, 0}, {-0.2, 0.1, 1.2});
  std::normal_distribution<float> noise(0.f, 0.002f);  // Kinect-like 2 mm at 1 m
  std::vector<Vec3f> scene;
  for (const auto& p : model)
    scene.push_back((T * p.cast<double>()).cast<float>() +
                    Vec3f(noise(rng), noise(rng), noise(rng)));
  const auto fit = EstimateRigid(model, scene);
  ASSERT_TRUE(fit.has_value());
  EXPECT_LT(AngleDeg(*fit, T), 1.0);
  EXPECT_LT((fit->translation() - T.translation()).norm(), 0.001);
}

TEST(RigidFitTest, DegenerateSetsAreRefused) {
  const std::vector<Vec3f> two{{0, 0, 0}, {1, 0, 0}};
  EXPECT_FALSE(EstimateRigid(two, two).has_value());
  const std::vector<Vec3f> line{{0, 0, 0}, {0.1f, 0, 0}, {0.2f, 0, 0}, {0.3f, 0, 0}};
  EXPECT_FALSE(EstimateRigid(line, line).has_value());        // rotation about the line is free
  const std::vector<Vec3f> same(4, Vec3f(0.1f, 0.2f, 0.3f));  // one keypoint, four orientations
  EXPECT_FALSE(EstimateRigid(same, same).has_value());
}

// A cluster as mean shift hands it over: half the matches right (noisy), half wrong with
// scene positions scattered at random over and around the object.
struct Cluster {
  std::vector<Vec3f> model, scene;
  std::vector<bool> inlier;
};
Cluster HalfOutliers(const Eigen::Isometry3d& T, int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  Cluster c;
  const auto good = BoxKeypoints(n / 2, rng);
  std::normal_distribution<float> noise(0.f, 0.0015f);
  for (const auto& p : good) {
    c.model.push_back(p);
    c.scene.push_back((T * p.cast<double>()).cast<float>() +
                      Vec3f(noise(rng), noise(rng), noise(rng)));
    c.inlier.push_back(true);
  }
  const auto wrong_model = BoxKeypoints(n - n / 2, rng);
  std::uniform_real_distribution<float> u(-0.12f, 0.12f);
  for (const auto& p : wrong_model) {
    c.model.push_back(p);
    c.scene.push_back(T.translation().cast<float>() + Vec3f(u(rng), u(rng), u(rng)));
    c.inlier.push_back(false);
  }
  // Interleave so that order carries no information.
  std::vector<int> perm(c.model.size());
  for (size_t i = 0; i < perm.size(); ++i) perm[i] = static_cast<int>(i);
  std::shuffle(perm.begin(), perm.end(), rng);
  Cluster s;
  for (int i : perm) {
    s.model.push_back(c.model[i]);
    s.scene.push_back(c.scene[i]);
    s.inlier.push_back(c.inlier[i]);
  }
  return s;
}

TEST(SorsacTest, RecoversThePoseWithHalfTheMatchesWrong) {
  const Eigen::Isometry3d T = SomePose(0.7, {0.3, 1, -0.2}, {0.05, 0.02, 0.75});
  SorsacOptions o;  // epsilon 1 cm, tau 0.8, drop 2
  int total_iterations = 0;
  for (uint64_t seed = 1; seed <= 10; ++seed) {
    const Cluster c = HalfOutliers(T, 80, seed);
    const PoseFit fit = FitPose(c.model, c.scene, o, PoseSampler::kSorsac, seed);
    ASSERT_TRUE(fit.found) << "seed " << seed;
    EXPECT_LT(AngleDeg(fit.pose, T), 1.5) << "seed " << seed;
    EXPECT_LT((fit.pose.translation() - T.translation()).norm(), 0.003) << "seed " << seed;
    int right = 0, wrong = 0;
    for (int i : fit.inliers) (c.inlier[i] ? right : wrong)++;
    EXPECT_GE(right, 38) << "seed " << seed;  // of 40 true inliers; re-admission brings them back
    EXPECT_LE(wrong, 2) << "seed " << seed;   // a random scene point can land within epsilon
    EXPECT_LT(fit.mean_residual_m, o.epsilon_m);
    EXPECT_GE(fit.iterations, 1);
    EXPECT_LE(fit.iterations, (80 - 4) / 2 + 1);
    total_iterations += fit.iterations;
  }
  std::printf("SORSAC: %.1f iterations per 80-match cluster with 50 %% outliers\n",
              total_iterations / 10.0);
}

TEST(SorsacTest, RansacBaselineSharesTheTestAndBudget) {
  const Eigen::Isometry3d T = SomePose(-1.2, {1, 0.2, 0.1}, {-0.1, 0.0, 0.9});
  SorsacOptions o;
  int found = 0, total_iterations = 0;
  for (uint64_t seed = 1; seed <= 10; ++seed) {
    const Cluster c = HalfOutliers(T, 80, seed + 100);
    const PoseFit fit = FitPose(c.model, c.scene, o, PoseSampler::kRansac, seed);
    EXPECT_LE(fit.iterations, (80 - 4) / 2 + 1);  // SORSAC's worst case is RANSAC's budget
    total_iterations += fit.iterations;
    if (!fit.found) continue;
    ++found;
    EXPECT_LT((fit.pose.translation() - T.translation()).norm(), 0.003);
  }
  // P(4 inliers in one uniform sample) = 1/16, so 39 samples succeed with p = 0.92.
  EXPECT_GE(found, 8);
  std::printf("RANSAC: %.1f iterations per cluster, %d / 10 found\n", total_iterations / 10.0,
              found);
  // Same seed, same answer.
  const Cluster c = HalfOutliers(T, 80, 7);
  const PoseFit a = FitPose(c.model, c.scene, o, PoseSampler::kRansac, 5);
  const PoseFit b = FitPose(c.model, c.scene, o, PoseSampler::kRansac, 5);
  EXPECT_EQ(a.iterations, b.iterations);
  EXPECT_EQ(a.inliers, b.inliers);
}

TEST(SorsacTest, GivesUpOnClustersWithoutAConsistentPose) {
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<float> u(-0.1f, 0.1f);
  std::vector<Vec3f> model, scene;
  for (int i = 0; i < 60; ++i) {
    model.push_back(Vec3f(u(rng), u(rng), u(rng)));
    scene.push_back(Vec3f(u(rng), u(rng), 1.0f + u(rng)));
  }
  SorsacOptions o;
  const PoseFit fit = FitPose(model, scene, o, PoseSampler::kSorsac, 1);
  EXPECT_FALSE(fit.found);
  EXPECT_GT(fit.iterations, 5);  // it dropped matches pairwise until d_tau stopped it
  EXPECT_FALSE(FitPose({model.begin(), model.begin() + 3}, {scene.begin(), scene.begin() + 3}, o,
                       PoseSampler::kSorsac, 1)
                   .found);  // fewer than 4 matches
  SorsacOptions bad;
  bad.tau = 1.5;
  EXPECT_FALSE(bad.Validate().ok());
  bad = SorsacOptions{};
  bad.min_inliers = 3;
  EXPECT_FALSE(bad.Validate().ok());
}

TEST(MeanShiftTest, SeparatesTwoInstancesOfOneObject) {
  std::mt19937_64 rng(11);
  std::normal_distribution<float> blob(0.f, 0.02f);
  std::uniform_real_distribution<float> u(-0.4f, 0.4f);
  const Vec3f a(-0.15f, 0.0f, 0.8f), b(0.15f, 0.02f, 0.85f);  // two cartons 30 cm apart
  std::vector<Vec3f> p;
  for (int i = 0; i < 60; ++i) p.push_back(a + Vec3f(blob(rng), blob(rng), blob(rng)));
  for (int i = 0; i < 45; ++i) p.push_back(b + Vec3f(blob(rng), blob(rng), blob(rng)));
  for (int i = 0; i < 6; ++i) p.push_back(Vec3f(u(rng), u(rng), 1.2f + u(rng)));  // stray matches
  MeanShiftOptions o;
  const auto clusters = MeanShiftClusters(p, o);
  ASSERT_EQ(clusters.size(), 2u);
  ASSERT_EQ(clusters[0].size(), 60u);  // largest first
  ASSERT_EQ(clusters[1].size(), 45u);
  for (int i : clusters[0]) EXPECT_LT(i, 60);
  for (int i : clusters[1]) EXPECT_TRUE(i >= 60 && i < 105);
  // A bandwidth wider than their distance joins them.
  o.bandwidth_m = 0.4;
  EXPECT_EQ(MeanShiftClusters(p, o).size(), 1u);
  o.bandwidth_m = 0;
  EXPECT_FALSE(o.Validate().ok());
}

// Known answer for matching: a scene made of object 1's own descriptors (slightly perturbed),
// each present twice in the model as copies of one physical point (two views) and once more as
// a distinct point far away. Copies do not veto each other, the distinct twin does, and
// object 2 (unrelated descriptors) gets no match; one index and per-object indices agree.
TEST(TexturedMatchTest, RatioTestWithinEachObjectOnOneIndexAndOnPerObjectIndices) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<float> u(0.f, 100.f);
  auto random_desc = [&](std::vector<float>* d) {
    for (int k = 0; k < Features3d::kDim; ++k) d->push_back(u(rng));
  };
  std::vector<TexturedObjectModel> objs(2);
  objs[0].id = 1, objs[1].id = 2;
  Features3d scene;
  for (int i = 0; i < 60; ++i) {
    std::vector<float> d;
    random_desc(&d);
    const Vec3f p(0.001f * i, 0.f, 0.f);
    for (int copy = 0; copy < 2; ++copy) {  // two views of the point, 0.5 mm apart
      objs[0].features.points.push_back(p + Vec3f(0.f, 0.0005f * copy, 0.f));
      objs[0].features.descriptors.insert(objs[0].features.descriptors.end(), d.begin(), d.end());
    }
    if (i >= 40) {  // a distinct twin 5 cm away with the same appearance: ambiguous
      objs[0].features.points.push_back(p + Vec3f(0.f, 0.f, 0.05f));
      objs[0].features.descriptors.insert(objs[0].features.descriptors.end(), d.begin(), d.end());
    }
    scene.points.push_back(p);
    scene.pixels.emplace_back(float(i), 0.f);
    for (float v : d) scene.descriptors.push_back(v + 0.5f * (u(rng) / 100.f - 0.5f));
  }
  for (int i = 0; i < 100; ++i) {
    objs[1].features.points.emplace_back(0.f, 0.001f * i, 0.f);
    random_desc(&objs[1].features.descriptors);
  }
  for (auto& o : objs)
    for (const auto& p : o.features.points) o.extent.Extend(p);
  for (bool one : {true, false}) {
    MatchOptions mo;
    mo.one_index = one;
    auto tm = TexturedModel::Build(objs, mo);
    ASSERT_TRUE(tm.ok()) << tm.status();
    const auto m = tm->Match({0, 1}, scene, mo, 2);
    ASSERT_EQ(m.size(), 2u);
    ASSERT_EQ(m[0].size(), 40u) << "one index " << one;  // features 0..39; 40..59 ambiguous
    for (size_t k = 0; k < m[0].size(); ++k) {
      EXPECT_EQ(m[0][k].first, int(k));
      const Vec3f& at = objs[0].features.points[m[0][k].second];
      EXPECT_LT((at - scene.points[k]).norm(), 0.001f);
    }
    EXPECT_TRUE(m[1].empty()) << "one index " << one;
  }
  MatchOptions bad;
  bad.shared_neighbours = 1;
  EXPECT_EQ(bad.Validate().code(), absl::StatusCode::kInvalidArgument);
  bad.shared_neighbours = 257;
  EXPECT_EQ(bad.Validate().code(), absl::StatusCode::kInvalidArgument);
  bad = MatchOptions{};
  bad.shared_checks = 0;
  EXPECT_EQ(bad.Validate().code(), absl::StatusCode::kInvalidArgument);
}

// Hypotheses for pose combination on a two-object model.
TexturedModel TwoObjectModel() {
  std::mt19937_64 rng(2);
  std::vector<TexturedObjectModel> objs;
  for (int id : {1, 2}) {
    TexturedObjectModel m;
    m.id = id;
    m.features.points = BoxKeypoints(200, rng);
    m.features.descriptors.assign(200 * Features3d::kDim, 0.f);
    for (size_t i = 0; i < m.features.descriptors.size(); ++i)
      m.features.descriptors[i] = float(rng() % 100);
    m.extent.min = Vec3f(-0.06f, -0.04f, -0.025f);
    m.extent.max = Vec3f(0.06f, 0.04f, 0.025f);
    objs.push_back(std::move(m));
  }
  auto tm = TexturedModel::Build(std::move(objs), MatchOptions{});
  EXPECT_TRUE(tm.ok()) << tm.status();
  return std::move(*tm);
}

TEST(PoseCombinationTest, MergesSplitInstancesAndSuppressesOverlaps) {
  const TexturedModel tm = TwoObjectModel();
  const TexturedOptions o;
  const Eigen::Isometry3d A = SomePose(0.3, {0, 0, 1}, {0, 0, 0.8});
  auto hyp = [&](int id, const Eigen::Isometry3d& T, int from, int n) {
    TexturedHypothesis h;
    h.object_id = id;
    h.pose = T;
    h.inliers = n;
    h.matches = n;
    HypothesisPoints p;
    const auto& pts = tm.Find(id)->features.points;
    for (int i = from; i < from + n; ++i) {
      p.model.push_back(pts[i]);
      p.scene.push_back((T * pts[i].cast<double>()).cast<float>());
    }
    return std::make_pair(h, p);
  };
  {  // one carton split into two clusters (left and right halves of its matches): one detection
    auto [h1, p1] = hyp(1, A, 0, 30);
    auto [h2, p2] = hyp(1, A * SomePose(0.01, {0, 0, 1}, {0.001, 0, 0}), 30, 20);
    const auto out = CombineHypotheses({h1, h2}, {p1, p2}, tm, o);
    ASSERT_EQ(out.size(), 1u);
    EXPECT_EQ(out[0].inliers, 50);  // re-estimated on the union
    EXPECT_LT((out[0].pose.translation() - A.translation()).norm(), 0.002);
  }
  {  // two cartons side by side (15 cm apart): both stay
    auto [h1, p1] = hyp(1, A, 0, 30);
    auto [h2, p2] = hyp(1, SomePose(0.3, {0, 0, 1}, {0.15, 0, 0.8}), 30, 20);
    EXPECT_EQ(CombineHypotheses({h1, h2}, {p1, p2}, tm, o).size(), 2u);
  }
  {  // two objects claimed in the same place: the one with more inliers wins
    auto [h1, p1] = hyp(1, A, 0, 12);
    auto [h2, p2] = hyp(2, A * SomePose(1.2, {1, 0, 0}, {0.01, 0.0, 0.0}), 0, 25);
    const auto out = CombineHypotheses({h1, h2}, {p1, p2}, tm, o);
    ASSERT_EQ(out.size(), 1u);
    EXPECT_EQ(out[0].object_id, 2);
  }
}

}  // namespace
}  // namespace scenepose
