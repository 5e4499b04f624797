#include "synth/hand_tools.h"

#include "synth/mesh_builder.h"
#include "synth/procedural_objects.h"

namespace scenepose {
namespace {
const Rgb8 kWood{170, 120, 70};
const Rgb8 kSteel{90, 95, 100};
const Rgb8 kDrillOrange{230, 120, 20};
const Rgb8 kDrillBlue{30, 80, 170};
const Rgb8 kBlack{35, 35, 35};
const Rgb8 kChuck{140, 140, 145};
const Rgb8 kRubber{40, 40, 45};
const Rgb8 kRed{190, 30, 30};
const Rgb8 kYellow{230, 200, 30};
const Rgb8 kGreen{40, 140, 60};
const Eigen::Vector3f kX = Eigen::Vector3f::UnitX(), kY = Eigen::Vector3f::UnitY(),
                      kZ = Eigen::Vector3f::UnitZ();

Eigen::Isometry3f Turned(float x, float y, float z, float angle, const Eigen::Vector3f& axis) {
  Eigen::Isometry3f T = At(x, y, z);
  T.rotate(Eigen::AngleAxisf(angle, axis));
  return T;
}

Mesh Centred(Mesh m) {
  CentreOnBoundingBox(&m);
  return m;
}
}  // namespace

Mesh MakeHammer() {
  const float handle_len = 0.27f, hx = handle_len / 2 + 0.012f;
  Mesh m = MakeCylinder(0.013f, handle_len, Along(kX, {0, 0, 0}), kWood);
  m.Append(MakeBox({0.032f, 0.11f, 0.028f}, At(hx, 0.01f, 0), kSteel));
  m.Append(MakeCylinder(0.017f, 0.02f, Along(kY, {hx, 0.07f, 0}), kSteel));
  m.Append(MakeBox({0.02f, 0.03f, 0.024f}, Turned(hx, -0.055f, 0, 0.35f, kZ), kSteel));
  return Centred(m);
}

Mesh MakeDrill() {
  Mesh m = MakeCylinder(0.032f, 0.15f, Along(kX, {0, 0, 0}), kDrillOrange);
  m.Append(MakeCylinder(0.014f, 0.045f, Along(kX, {0.0975f, 0, 0}), kChuck));
  m.Append(MakeCylinder(0.006f, 0.03f, Along(kX, {0.135f, 0, 0}), kSteel));
  m.Append(MakeBox({0.035f, 0.03f, 0.10f}, Turned(-0.035f, 0, -0.075f, -0.25f, kY), kBlack));
  m.Append(MakeBox({0.075f, 0.06f, 0.035f}, At(-0.045f, 0, -0.14f), kBlack));
  return Centred(m);
}

Mesh MakeDrillB() {
  Mesh m = MakeCylinder(0.029f, 0.17f, Along(kX, {0, 0, 0}), kDrillBlue);
  m.Append(MakeCylinder(0.015f, 0.04f, Along(kX, {0.105f, 0, 0}), kChuck));
  m.Append(MakeCylinder(0.005f, 0.035f, Along(kX, {0.14f, 0, 0}), kSteel));
  m.Append(MakeBox({0.03f, 0.028f, 0.105f}, Turned(-0.03f, 0, -0.077f, -0.15f, kY), kBlack));
  m.Append(MakeBox({0.09f, 0.065f, 0.025f}, At(-0.035f, 0, -0.14f), kDrillBlue));
  return Centred(m);
}

Mesh MakeMallet() {
  const float handle_len = 0.26f, hx = handle_len / 2 + 0.02f;
  Mesh m = MakeCylinder(0.012f, handle_len, Along(kX, {0, 0, 0}), kWood);
  m.Append(MakeCylinder(0.03f, 0.1f, Along(kY, {hx, 0, 0}), kRubber));
  return Centred(m);
}

Mesh MakeScrewdriver() {
  Mesh m = MakeCylinder(0.015f, 0.1f, Along(kZ, {0, 0, 0}), kRed, 32);
  m.Append(MakeCylinder(0.012f, 0.02f, Along(kZ, {0, 0, 0.06f}), kBlack, 32));
  m.Append(MakeCylinder(0.0035f, 0.11f, Along(kZ, {0, 0, 0.125f}), kSteel, 16));
  return Centred(m);
}

Mesh MakeWrench() {
  Mesh m = MakeBox({0.16f, 0.018f, 0.006f}, At(0, 0, 0), kSteel);
  for (float s : {-1.f, 1.f}) {
    // Open jaws: two prongs at each end, the ends differing in size.
    const float x = s * 0.09f, gap = s > 0 ? 0.013f : 0.009f, prong = 0.008f;
    m.Append(MakeBox({0.028f, prong, 0.007f}, At(x, gap / 2 + prong / 2, 0), kSteel));
    m.Append(MakeBox({0.028f, prong, 0.007f}, At(x, -gap / 2 - prong / 2, 0), kSteel));
  }
  return Centred(m);
}

Mesh MakePliers() {
  Mesh m = MakeBox({0.05f, 0.022f, 0.012f}, At(0.07f, 0, 0), kSteel);  // jaw
  m.Append(MakeCylinder(0.009f, 0.016f, Along(kZ, {0.04f, 0, 0}), kSteel));
  m.Append(MakeBox({0.13f, 0.016f, 0.014f}, Turned(-0.025f, 0.018f, 0, 0.22f, kZ), kYellow));
  m.Append(MakeBox({0.13f, 0.016f, 0.014f}, Turned(-0.025f, -0.018f, 0, -0.22f, kZ), kYellow));
  return Centred(m);
}

Mesh MakeSander() {
  Mesh m = MakeBox({0.11f, 0.08f, 0.06f}, At(0, 0, 0.04f), kGreen);
  m.Append(MakeCylinder(0.06f, 0.014f, Along(kZ, {0, 0, 0.003f}), kBlack, 32));
  m.Append(MakeSphere(0.03f, At(0.01f, 0, 0.075f), kBlack));
  m.Append(MakeCylinder(0.012f, 0.05f, Along(kX, {-0.075f, 0, 0.05f}), kBlack));
  return Centred(m);
}

Mesh MakeClamp() {
  Mesh m = MakeBox({0.02f, 0.012f, 0.12f}, At(-0.05f, 0, 0), kRed);  // spine
  m.Append(MakeBox({0.07f, 0.012f, 0.018f}, At(-0.02f, 0, 0.055f), kRed));
  m.Append(MakeBox({0.07f, 0.012f, 0.018f}, At(-0.02f, 0, -0.055f), kRed));
  m.Append(MakeCylinder(0.005f, 0.11f, Along(kZ, {0.01f, 0, -0.01f}), kSteel));
  m.Append(MakeBox({0.05f, 0.01f, 0.01f}, At(0.01f, 0, -0.07f), kSteel));  // T handle
  return Centred(m);
}

Mesh MakeTapeMeasure() {
  Mesh m = MakeCylinder(0.034f, 0.038f, Along(kY, {0, 0, 0}), kYellow, 32);
  m.Append(MakeBox({0.06f, 0.036f, 0.04f}, At(0.025f, 0, -0.014f), kYellow));
  m.Append(MakeBox({0.012f, 0.02f, 0.006f}, At(0.058f, 0, -0.03f), kSteel));
  m.Append(MakeBox({0.03f, 0.004f, 0.05f}, At(0, -0.021f, 0), kBlack));  // belt clip
  return Centred(m);
}

}  // namespace scenepose
