#include "synth/procedural_objects.h"

#include "synth/hand_tools.h"
#include "synth/household_objects.h"
#include "synth/mesh_builder.h"

namespace scenepose {
namespace {
const Rgb8 kAnodised{120, 130, 150};
const Rgb8 kNodeGrey{150, 150, 140};
constexpr int kFirstTextured = 13;
}  // namespace

void CentreOnBoundingBox(Mesh* mesh) {
  const Box3 b = BoundingBox(mesh->vertices);
  const Eigen::Vector3f c = 0.5f * (b.min + b.max);
  for (auto& v : mesh->vertices) v -= c;
}

std::vector<Eigen::Isometry3d> CubeSymmetries() {
  std::vector<Eigen::Isometry3d> out;
  const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (const auto& p : perms) {
    for (int signs = 0; signs < 8; ++signs) {
      Eigen::Matrix3d R = Eigen::Matrix3d::Zero();
      for (int r = 0; r < 3; ++r) R(r, p[r]) = (signs >> r) & 1 ? -1.0 : 1.0;
      if (R.determinant() < 0 || R.isIdentity()) continue;
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.linear() = R;
      out.push_back(T);
    }
  }
  return out;
}

Mesh MakeLink() {
  // Four corner rails along z, ring frames every 40 mm, end plates: LN-66's 'link'.
  const float L = 0.24f, W = 0.055f, rail = 0.008f, plate = 0.006f;
  Mesh m;
  const float o = W / 2 - rail / 2;
  for (float sx : {-1.f, 1.f})
    for (float sy : {-1.f, 1.f})
      m.Append(MakeBox({rail, rail, L - 2 * plate}, At(sx * o, sy * o, 0), kAnodised));
  for (float sz : {-1.f, 1.f})
    m.Append(MakeBox({W, W, plate}, At(0, 0, sz * (L / 2 - plate / 2)), kAnodised));
  const float inner = W - 2 * rail;
  for (int k = -2; k <= 2; ++k) {
    const float z = k * 0.04f;
    // Ring frame: the x bars are solid, the y bars thinner, so a quarter turn is not a symmetry.
    for (float s : {-1.f, 1.f}) {
      m.Append(MakeBox({inner, rail, rail}, At(0, s * o, z), kAnodised));
      m.Append(MakeBox({rail * 0.6f, inner, rail}, At(s * o, 0, z), kAnodised));
    }
  }
  // A diagonal brace on one face breaks the remaining symmetry.
  Eigen::Isometry3f brace = At(0, o, 0.02f);
  brace.rotate(Eigen::AngleAxisf(0.785f, Eigen::Vector3f::UnitY()));
  m.Append(MakeBox({rail * 0.8f, rail * 0.8f, 0.05f}, brace, kAnodised));
  CentreOnBoundingBox(&m);
  return m;
}

Mesh MakeNode() {
  const float core = 0.043f, boss = 0.024f, h = 0.006f;
  Mesh m = MakeBox({core, core, core}, At(0, 0, 0), kNodeGrey);
  const float c = core / 2 + h / 2;
  for (float s : {-1.f, 1.f}) {
    m.Append(MakeBox({boss, boss, h}, At(0, 0, s * c), kNodeGrey));
    m.Append(MakeBox({boss, h, boss}, At(0, s * c, 0), kNodeGrey));
    m.Append(MakeBox({h, boss, boss}, At(s * c, 0, 0), kNodeGrey));
  }
  CentreOnBoundingBox(&m);
  return m;
}

absl::StatusOr<std::vector<ProceduralObject>> ProceduralObjects(const std::string& set) {
  if (set == "demo") return ProceduralObjectSet();
  if (set == "desk") {
    // Eight objects of a desk, shape and texture both: four tools, two boxes, two cylinders.
    auto all = ProceduralObjects("all");
    if (!all.ok()) return all.status();
    std::vector<ProceduralObject> out;
    for (auto& o : *all)
      if (o.name == "hammer" || o.name == "drill" || o.name == "sander" ||
          o.name == "tape_measure" || o.name == "cereal_box" || o.name == "tea_box" ||
          o.name == "soup_can" || o.name == "chips_tube") {
        out.push_back(std::move(o));
      }
    return out;
  }
  if (set != "ln66" && set != "jhuscene" && set != "textured" && set != "all") {
    return absl::InvalidArgumentError("unknown object set '" + set +
                                      "'; expected ln66, jhuscene, textured, desk, all or demo");
  }
  std::vector<ProceduralObject> out;
  // Meshes are built only for the objects of the requested set.
  auto add = [&](int id, const char* name, const char* s, Mesh (*make)()) -> ProceduralObject* {
    if (set != "all" && set != s) return nullptr;
    out.push_back({id, name, s, make(), {}, std::nullopt});
    return &out.back();
  };
  add(1, "link", "ln66", MakeLink);
  if (auto* node = add(2, "node", "ln66", MakeNode)) node->symmetries = CubeSymmetries();
  add(3, "hammer", "jhuscene", MakeHammer);
  add(4, "drill", "jhuscene", MakeDrill);
  add(5, "mallet", "jhuscene", MakeMallet);
  add(6, "drill_b", "jhuscene", MakeDrillB);
  if (auto* s = add(7, "screwdriver", "jhuscene", MakeScrewdriver)) {
    s->symmetry_axis = Eigen::Vector3d::UnitZ();
  }
  add(8, "wrench", "jhuscene", MakeWrench);
  add(9, "pliers", "jhuscene", MakePliers);
  add(10, "sander", "jhuscene", MakeSander);
  add(11, "clamp", "jhuscene", MakeClamp);
  add(12, "tape_measure", "jhuscene", MakeTapeMeasure);
  if (set == "all" || set == "textured") {
    int id = kFirstTextured;
    for (auto& h : MakeHouseholdObjects())
      out.push_back({id++, h.name, "textured", std::move(h.mesh), {}, std::nullopt});
  }
  return out;
}

std::vector<ProceduralObject> ProceduralObjectSet() {
  std::vector<ProceduralObject> out;
  out.push_back({1, "link", "ln66", MakeLink(), {}, std::nullopt});
  out.push_back({2, "node", "ln66", MakeNode(), CubeSymmetries(), std::nullopt});
  out.push_back({3, "hammer", "jhuscene", MakeHammer(), {}, std::nullopt});
  out.push_back({4, "drill", "jhuscene", MakeDrill(), {}, std::nullopt});
  return out;
}

}  // namespace scenepose
