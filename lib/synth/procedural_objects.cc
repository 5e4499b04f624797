#include "synth/procedural_objects.h"

#include "synth/mesh_builder.h"

namespace scenepose {
namespace {
const Rgb8 kAnodised{120, 130, 150};
const Rgb8 kNodeGrey{150, 150, 140};
const Rgb8 kWood{170, 120, 70};
const Rgb8 kSteel{90, 95, 100};
const Rgb8 kDrillOrange{230, 120, 20};
const Rgb8 kBlack{35, 35, 35};
const Rgb8 kChuck{140, 140, 145};
}  // namespace

void CentreOnBoundingBox(Mesh* mesh) {
  const Box3 b = BoundingBox(mesh->vertices);
  const Eigen::Vector3f c = 0.5f * (b.min + b.max);
  for (auto& v : mesh->vertices) v -= c;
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
    // Ring frame: four bars between the rails; the x bars are solid, the y bars are thinner
    // so the part is not symmetric under a quarter turn.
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
  m.Append(MakeBox({boss, boss, h}, At(0, 0, c), kNodeGrey));
  m.Append(MakeBox({boss, boss, h}, At(0, 0, -c), kNodeGrey));
  m.Append(MakeBox({boss, h, boss}, At(0, c, 0), kNodeGrey));
  m.Append(MakeBox({boss, h, boss}, At(0, -c, 0), kNodeGrey));
  m.Append(MakeBox({h, boss, boss}, At(c, 0, 0), kNodeGrey));
  m.Append(MakeBox({h, boss, boss}, At(-c, 0, 0), kNodeGrey));
  CentreOnBoundingBox(&m);
  return m;
}

Mesh MakeHammer() {
  const float handle_len = 0.27f, handle_r = 0.013f;
  Mesh m = MakeCylinder(handle_r, handle_len, Along(Eigen::Vector3f::UnitX(), {0, 0, 0}), kWood);
  const float hx = handle_len / 2 + 0.012f;
  m.Append(MakeBox({0.032f, 0.11f, 0.028f}, At(hx, 0.01f, 0), kSteel));
  // Striking face (round) on one side, claw-like wedge on the other.
  m.Append(MakeCylinder(0.017f, 0.02f, Along(Eigen::Vector3f::UnitY(), {hx, 0.07f, 0}), kSteel));
  Eigen::Isometry3f claw = At(hx, -0.055f, 0);
  claw.rotate(Eigen::AngleAxisf(0.35f, Eigen::Vector3f::UnitZ()));
  m.Append(MakeBox({0.02f, 0.03f, 0.024f}, claw, kSteel));
  CentreOnBoundingBox(&m);
  return m;
}

Mesh MakeDrill() {
  Mesh m = MakeCylinder(0.032f, 0.15f, Along(Eigen::Vector3f::UnitX(), {0, 0, 0}), kDrillOrange);
  m.Append(MakeCylinder(0.014f, 0.045f, Along(Eigen::Vector3f::UnitX(), {0.0975f, 0, 0}), kChuck));
  m.Append(MakeCylinder(0.006f, 0.03f, Along(Eigen::Vector3f::UnitX(), {0.135f, 0, 0}), kSteel));
  Eigen::Isometry3f grip = At(-0.035f, 0, -0.075f);
  grip.rotate(Eigen::AngleAxisf(-0.25f, Eigen::Vector3f::UnitY()));
  m.Append(MakeBox({0.035f, 0.03f, 0.10f}, grip, kBlack));
  m.Append(MakeBox({0.075f, 0.06f, 0.035f}, At(-0.045f, 0, -0.14f), kBlack));
  CentreOnBoundingBox(&m);
  return m;
}

std::vector<ProceduralObject> ProceduralObjectSet() {
  std::vector<ProceduralObject> out;
  out.push_back({1, "link", MakeLink(), false});
  out.push_back({2, "node", MakeNode(), true});
  out.push_back({3, "hammer", MakeHammer(), false});
  out.push_back({4, "drill", MakeDrill(), false});
  return out;
}

}  // namespace scenepose
