// Hypothesis verification: the smallest case of the score that cannot tell right from wrong
// (a pose sunk into a wall scores 1.0 in ObjRecRANSAC's acceptance), each feature on a known
// answer, the global selection, PCL's verifiers on the same candidates, and the calibration.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "registration/acceptance.h"
#include "render/rasterizer.h"
#include "render/virtual_scan.h"
#include "synth/mesh_builder.h"
#include "verification/calibration.h"
#include "verification/verifier.h"

namespace scenepose {
namespace {

Eigen::Isometry3d At3(double x, double y, double z) {
  return Eigen::Isometry3d(Eigen::Translation3d(x, y, z));
}

/// A 10 cm cube with a differently coloured face per side, and its verification object.
struct Cube {
  Mesh mesh;
  OrientedPoints surface;
  VerificationObject object;
  Cube() {
    const Rgb8 colors[6] = {{200, 40, 40},  {40, 200, 40},  {40, 40, 200},
                            {200, 200, 40}, {200, 40, 200}, {40, 200, 200}};
    for (int a = 0; a < 3; ++a)
      for (int s = -1; s <= 1; s += 2) {
        Eigen::Vector3f c = Eigen::Vector3f::Zero(), size = Eigen::Vector3f::Constant(0.1f);
        c[a] = s * 0.0495f;
        size[a] = 0.001f;
        mesh.Append(MakeBox(size, At(c.x(), c.y(), c.z()), colors[a * 2 + (s > 0)]));
      }
    surface = *ScanMesh(mesh, VirtualScanOptions{});
    object = *BuildVerificationObject(1, "cube", surface, mesh, OrientedPoints{});
  }
};

const Cube& TheCube() {
  static const Cube* c = new Cube();
  return *c;
}

/// Depth (and colour) of `meshes` at their poses, as a frame.
Frame Scene(const std::vector<std::pair<const Mesh*, Eigen::Isometry3d>>& meshes) {
  std::vector<RenderObject> items;
  int id = 1;
  for (const auto& [m, T] : meshes) items.push_back({m, nullptr, T, id++});
  auto r = Render(items, Intrinsics::Default());
  EXPECT_TRUE(r.ok()) << r.status();
  Frame f;
  f.intrinsics = Intrinsics::Default();
  f.depth = r->depth;
  f.color = r->color;
  return f;
}

const Mesh& Wall() {
  static const Mesh* w =
      new Mesh(MakeBox({3.0f, 3.0f, 0.01f}, At(0, 0, 0.005f), Rgb8{150, 150, 150}));
  return *w;
}

VerificationFeatures Features(const Frame& f, const Eigen::Isometry3d& pose) {
  auto scene = MakeObservedScene(f);
  EXPECT_TRUE(scene.ok()) << scene.status();
  auto ev = EvaluateHypothesis(*scene, TheCube().object, pose, EvidenceOptions{});
  EXPECT_TRUE(ev.ok()) << ev.status();
  return ev->features;
}

// The smallest case of issue 12's first question: a pose mostly inside an observed surface.
// A wall at 1 m; the cube turned 35 degrees and sunk into the wall so that only its nearest
// edge pokes out, 8 mm. ObjRecRANSAC's acceptance counts the model points facing the camera;
// those more than the tolerance behind the measured surface leave `expected` (they might be
// occluded), so the score is matched / expected = 1.0 with 9 % of the model on the wall - as
// high as a cube really standing there, and over min_visible_fraction (0.08), so it is
// accepted. Verification tells them apart.
TEST(VerificationTest, APoseSunkIntoAWallScoresOneInTheAcceptanceButNotInVerification) {
  const Cube& cube = TheCube();
  const Frame wall = Scene({{&Wall(), At3(0, 0, 1.0)}});
  Eigen::Isometry3d sunk = Eigen::Isometry3d::Identity();
  sunk.rotate(Eigen::AngleAxisd(35.0 * M_PI / 180.0, Eigen::Vector3d::UnitY()));
  double nearest = 1e9;
  for (const auto& p : cube.object.points.points)
    nearest = std::min(nearest, (sunk.linear() * p.cast<double>()).z());
  sunk.translation() =
      Eigen::Vector3d(0, 0, 1.0 - 0.008 - nearest);  // the corner 8 mm before the wall
  const std::vector<uint8_t> all(wall.depth.size(), 1);
  const OrientedPoints& test_points = cube.object.points;
  const SceneView view(wall.intrinsics, wall.depth, all, nullptr, 0.01);
  const PoseEvaluation e = view.Evaluate(test_points, test_points.size(), sunk.cast<float>());
  EXPECT_NEAR(e.score(), 1.0, 1e-9)
      << "matched " << e.matched << " of " << e.expected << " expected";
  EXPECT_GT(e.visible_fraction(), 0.08);
  EXPECT_LT(e.visible_fraction(), 0.12);
  EXPECT_GT(e.occluded, 2 * e.matched)
      << "most of the facing model is 'behind the surface' and does not count";
  EXPECT_EQ(e.penalty, 0);
  EXPECT_TRUE(e.Accepted(AcceptanceOptions{}));
  // The same cube really standing 10 cm in front of the wall.
  const Frame real = Scene({{&Wall(), At3(0, 0, 1.0)}, {&cube.mesh, At3(0, 0, 0.85)}});
  const VerificationFeatures in_wall = Features(wall, sunk),
                             standing = Features(real, At3(0, 0, 0.85));
  // Rendered with self-occlusion and compared pixel by pixel, the sunk cube is mostly hidden
  // by the wall it is in, and what shows does not look like it: its faces meet the flat wall
  // at 35 and 55 degrees (normals disagree), where its visible strip ends the wall just goes
  // on (no depth edge, no separate occluder), the smooth wall around and over it is clutter
  // nobody explains, and its colours are not the wall's grey. The standing cube is the
  // opposite on every count.
  EXPECT_GT(in_wall.occluded_fraction, 0.6);
  EXPECT_LT(standing.occluded_fraction, 0.02);
  EXPECT_GT(standing.inlier_fraction, 0.9);
  EXPECT_LT(in_wall.normal_agreement, 0.3);
  EXPECT_GT(standing.normal_agreement, 0.95);
  EXPECT_LT(in_wall.edge_support, 0.05);
  EXPECT_GT(standing.edge_support, 0.95);
  EXPECT_GT(in_wall.clutter_fraction, 0.5);
  EXPECT_LT(standing.clutter_fraction, 0.02);
  EXPECT_LT(in_wall.color_agreement, 0.2);
  EXPECT_GT(standing.color_agreement, 0.9);
}

TEST(VerificationTest, FreeSpaceViolationsContradictAndOcclusionDoesNot) {
  const Cube& cube = TheCube();
  // Nothing but the wall: a cube hypothesised 20 cm in front of it would have been seen.
  const Frame wall = Scene({{&Wall(), At3(0, 0, 1.0)}});
  const VerificationFeatures floating = Features(wall, At3(0, 0, 0.8));
  EXPECT_GT(floating.violation_fraction, 0.95);
  EXPECT_EQ(floating.inlier_px, 0);
  // The true cube with a plate in front of its left half: occluded, not contradicted.
  const Mesh plate = MakeBox({0.1f, 0.3f, 0.005f}, At(0, 0, 0), Rgb8{90, 90, 90});
  const Frame hidden = Scene(
      {{&Wall(), At3(0, 0, 1.0)}, {&cube.mesh, At3(0, 0, 0.85)}, {&plate, At3(-0.05, 0, 0.7)}});
  const VerificationFeatures half = Features(hidden, At3(0, 0, 0.85));
  EXPECT_NEAR(half.occluded_fraction, 0.5, 0.15);
  EXPECT_LT(half.violation_fraction, 0.02);
  EXPECT_NEAR(half.visible_fraction, 0.5, 0.15);
  EXPECT_GT(half.normal_agreement, 0.95);
  // The verifier drops the floating cube and keeps the half-hidden one.
  Detection a, b;
  a.object_id = b.object_id = 1;
  a.pose = At3(0, 0, 0.8);
  b.pose = At3(0, 0, 0.85);
  a.raw_score = b.raw_score = 1.0;
  for (const Frame* f : {&wall, &hidden}) {
    VerificationInput in;
    in.frame = f;
    in.objects = {{1, &cube.object}};
    auto out = VerifyCandidates(in, {a, b}, VerificationMode::kGlobal, VerifierOptions{});
    ASSERT_TRUE(out.ok()) << out.status();
    if (f == &wall) {
      EXPECT_TRUE(out->detections.empty());
      EXPECT_EQ(out->contradicted, 2);  // the floating cube, and the other has no support
    } else {
      ASSERT_EQ(out->detections.size(), 1u);
      EXPECT_NEAR(out->detections[0].pose.translation().z(), 0.85, 1e-9);
    }
  }
}

TEST(VerificationTest, ColourAgreementIsRobustToGainAndWhiteBalanceNotToOtherColours) {
  const Cube& cube = TheCube();
  Eigen::Isometry3d pose = At3(0, 0, 0.8);
  pose.rotate(Eigen::AngleAxisd(0.5, Eigen::Vector3d(1, 1, 0).normalized()));
  Frame f = Scene({{&Wall(), At3(0, 0, 1.0)}, {&cube.mesh, pose}});
  // A darker, bluish camera: a gain per channel.
  for (Rgb8& c : f.color.data) {
    c = Rgb8{static_cast<uint8_t>(c.r * 0.6), static_cast<uint8_t>(c.g * 0.8),
             static_cast<uint8_t>(std::min(255.0, c.b * 1.2))};
  }
  EXPECT_GT(Features(f, pose).color_agreement, 0.9);
  // The same shape with its colours swapped between channels is another object.
  for (Rgb8& c : f.color.data) c = Rgb8{c.g, c.b, c.r};
  EXPECT_LT(Features(f, pose).color_agreement, 0.4);
}

TEST(VerificationTest, GlobalSelectionKeepsOneOfTwoOverlappingHypotheses) {
  const Cube& cube = TheCube();
  const Frame f = Scene({{&Wall(), At3(0, 0, 1.0)}, {&cube.mesh, At3(0, 0, 0.85)}});
  Detection right, shifted, sunk;
  right.object_id = shifted.object_id = sunk.object_id = 1;
  right.pose = At3(0, 0, 0.85);
  shifted.pose = At3(0.02, 0, 0.85);  // overlaps the right one, explains less
  sunk.pose = At3(0.3, 0.2, 1.05);    // in the wall beside it
  right.raw_score = shifted.raw_score = sunk.raw_score = 1.0;
  VerificationInput in;
  in.frame = &f;
  in.objects = {{1, &cube.object}};
  in.keep_candidates = true;
  VerifierOptions o;
  o.selection.clutter_weight = 2.0;
  auto out = VerifyCandidates(in, {shifted, sunk, right}, VerificationMode::kGlobal, o);
  ASSERT_TRUE(out.ok()) << out.status();
  ASSERT_EQ(out->detections.size(), 1u);
  EXPECT_NEAR(out->detections[0].pose.translation().x(), 0.0, 1e-9);
  ASSERT_EQ(out->all.size(), 3u);
  int kept = 0;
  for (const auto& v : out->verdicts) kept += v == "kept";
  EXPECT_EQ(kept, 1);
  // Local verification keeps every candidate the data does not contradict.
  auto local = VerifyCandidates(in, {shifted, sunk, right}, VerificationMode::kLocal, o);
  EXPECT_EQ(local->detections.size(), 3u);
  // PCL's Papazov verifier on the same candidates keeps the right cube over the shifted copy
  // (its conflict graph), and the one in the wall too (explained points and outliers alone
  // cannot see it), the same in every run now that the visible parts are ours.
  for (int run = 0; run < 3; ++run) {
    auto papazov = VerifyCandidates(in, {shifted, sunk, right}, VerificationMode::kPclPapazov, o);
    ASSERT_TRUE(papazov.ok()) << papazov.status();
    ASSERT_EQ(papazov->detections.size(), 2u);
    std::vector<double> xs;
    for (const auto& d : papazov->detections) xs.push_back(d.pose.translation().x());
    std::sort(xs.begin(), xs.end());
    EXPECT_NEAR(xs[0], 0.0, 1e-9);
    EXPECT_NEAR(xs[1], 0.3, 1e-9);
  }
  // PCL 1.13's GO (Aldoma's own implementation) keeps nothing, not even the right cube alone:
  // hv_go.hpp addModel keeps only the model points whose normal is not finite (its NaN check
  // is inverted), so no model explains anything. This asserts 1.13's behaviour, so it fails
  // once PCL is fixed.
  auto go = VerifyCandidates(in, {right}, VerificationMode::kPclGo, o);
  ASSERT_TRUE(go.ok()) << go.status();
  EXPECT_TRUE(go->detections.empty());
  // Unknown objects and bad modes are refused.
  Detection other = right;
  other.object_id = 7;
  EXPECT_EQ(VerifyCandidates(in, {other}, VerificationMode::kGlobal, o).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseVerificationMode("greedy").status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(CalibrationTest, LogisticRegressionRecoversKnownProbabilitiesAndRoundTrips) {
  // Correct with probability sigma(3 x0 - 2 x1 + 0.5) over random features.
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const std::vector<std::string> names = {"x0", "x1"};
  std::vector<CalibrationSample> samples;
  auto truth = [](double a, double b) { return 1.0 / (1.0 + std::exp(-(3 * a - 2 * b + 0.5))); };
  for (int i = 0; i < 4000; ++i) {
    const double a = g(rng), b = g(rng);
    samples.push_back({{a, b}, u(rng) < truth(a, b)});
  }
  auto m = LogisticModel::Fit(samples, names);
  ASSERT_TRUE(m.ok()) << m.status();
  for (auto [a, b] : std::vector<std::pair<double, double>>{{0, 0}, {1, 0}, {-1, 1}, {0.3, -0.5}}) {
    EXPECT_NEAR(m->Probability({a, b}), truth(a, b), 0.05) << a << ", " << b;
  }
  auto back = LogisticModel::FromJson(m->ToJson(), names);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_DOUBLE_EQ(back->Probability({0.3, -0.5}), m->Probability({0.3, -0.5}));
  EXPECT_EQ(LogisticModel::FromJson(m->ToJson(), {"x0", "other"}).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(LogisticModel::FromJson("{\"model\": \"logistic\"}", names).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(LogisticModel::FromJson("not json", names).status().code(),
            absl::StatusCode::kInvalidArgument);
  // One class only: hard labels cannot fit it; Platt's targets give (n + 1) / (n + 2).
  std::vector<CalibrationSample> one_class = {{{0, 0}, true}, {{1, 1}, true}, {{-1, 0.5}, true}};
  CalibrationOptions hard;
  hard.platt_targets = false;
  EXPECT_EQ(LogisticModel::Fit(one_class, names, hard).status().code(),
            absl::StatusCode::kInvalidArgument);
  auto cautious = LogisticModel::Fit(one_class, names);
  ASSERT_TRUE(cautious.ok()) << cautious.status();
  EXPECT_NEAR(cautious->Probability({0.5, 0.5}), 4.0 / 5.0, 0.05);
  EXPECT_EQ(LogisticModel::Fit({}, names).status().code(), absl::StatusCode::kInvalidArgument);
  // Its probabilities are calibrated on fresh samples: small expected calibration error,
  // unlike scores that are all 0.95.
  std::vector<std::pair<double, bool>> fitted, overconfident;
  for (int i = 0; i < 4000; ++i) {
    const double a = g(rng), b = g(rng);
    const bool ok = u(rng) < truth(a, b);
    fitted.emplace_back(m->Probability({a, b}), ok);
    overconfident.emplace_back(0.95, ok);
  }
  EXPECT_LT(Reliability(fitted).ece, 0.03);
  EXPECT_GT(Reliability(overconfident).ece, 0.3);
  const ColorImage diagram = DrawReliabilityDiagram(Reliability(fitted), "test");
  EXPECT_EQ(diagram.width, 520);
  EXPECT_EQ(diagram.height, 590);
}

}  // namespace
}  // namespace scenepose
