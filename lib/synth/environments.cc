#include "synth/environments.h"

#include <random>

#include "synth/clutter.h"
#include "synth/mesh_builder.h"
#include "synth/procedural_objects.h"
#include "synth/textures.h"

namespace scenepose {
namespace {

Rgb8 Jitter(Rgb8 c, std::mt19937_64& rng) {
  std::uniform_int_distribution<int> d(-25, 25);
  auto j = [&](uint8_t x) { return static_cast<uint8_t>(std::clamp(x + d(rng), 0, 255)); };
  return Rgb8{j(c.r), j(c.g), j(c.b)};
}

Mesh Slab(float sx, float sy, float sz, float x, float y, float z_top, Rgb8 c) {
  return MakeBox({sx, sy, sz}, At(x, y, z_top - sz / 2), c);
}

}  // namespace

const std::vector<std::string>& JhuSceneEnvironments() {
  static const std::vector<std::string> kNames = {"office_desk", "lab_table", "robot_platform",
                                                  "inside_box", "shelf"};
  return kNames;
}

absl::StatusOr<Environment> MakeEnvironment(const std::string& name, uint64_t seed) {
  std::mt19937_64 rng(seed);
  Environment e;
  e.name = name;
  Mesh& m = e.background;
  if (name == "table") {
    m = Slab(1.0f, 0.8f, 0.03f, 0, 0, 0, Jitter({150, 125, 95}, rng));
    e.area_min = {-0.3, -0.22};
    e.area_max = {0.3, 0.22};
  } else if (name == "office_desk") {
    m = Slab(1.4f, 0.8f, 0.03f, 0, 0, 0, Jitter({190, 170, 140}, rng));
    m.Append(Slab(1.6f, 0.02f, 0.9f, 0, 0.42f, 0.9f, Jitter({200, 200, 190}, rng)));    // wall
    m.Append(Slab(0.5f, 0.04f, 0.3f, -0.1f, 0.33f, 0.42f, Jitter({30, 30, 35}, rng)));  // monitor
    m.Append(Slab(0.06f, 0.06f, 0.12f, -0.1f, 0.33f, 0.12f, Jitter({40, 40, 40}, rng)));
    m.Append(
        Slab(0.44f, 0.14f, 0.025f, -0.1f, 0.18f, 0.025f, Jitter({60, 60, 65}, rng)));  // keyboard
    m.Append(MakeTexturedBox({0.21f, 0.28f, 0.02f}, At(0.45f, 0.15f, 0.01f), seed + 7,
                             0.004f));  // paper pad
    e.area_min = {-0.3, -0.3};
    e.area_max = {0.3, 0.08};
    e.azimuth_centre_deg = -90.0;
    e.azimuth_span_deg = 120.0;
  } else if (name == "lab_table") {
    m = Slab(1.2f, 0.75f, 0.04f, 0, 0, 0, Jitter({60, 65, 70}, rng));  // black epoxy top
    m.Append(Slab(1.4f, 0.02f, 1.0f, 0, 0.39f, 1.0f, Jitter({220, 220, 215}, rng)));
    m.Append(
        Slab(0.3f, 0.25f, 0.02f, 0.45f, 0.25f, 0.4f, Jitter({150, 150, 155}, rng)));  // rack shelf
    for (float x : {0.31f, 0.59f})
      m.Append(Slab(0.02f, 0.25f, 0.4f, x, 0.25f, 0.4f, Jitter({150, 150, 155}, rng)));
    m.Append(MakeCylinder(0.04f, 0.15f, At(0.4f, 0.25f, 0.475f),
                          Jitter({200, 210, 230}, rng)));  // bottle
    m.Append(MakeBox({0.12f, 0.1f, 0.08f}, At(0.5f, 0.25f, 0.04f), Jitter({90, 120, 160}, rng)));
    e.area_min = {-0.35, -0.28};
    e.area_max = {0.25, 0.12};
    e.azimuth_centre_deg = -90.0;
    e.azimuth_span_deg = 160.0;
  } else if (name == "robot_platform") {
    m = Slab(0.9f, 0.9f, 0.05f, 0, 0, 0, Jitter({170, 170, 175}, rng));
    m.Append(
        MakeCylinder(0.09f, 0.2f, At(0.3f, 0.3f, 0.1f), Jitter({230, 120, 30}, rng)));  // arm base
    m.Append(MakeBox({0.08f, 0.08f, 0.35f}, At(0.3f, 0.3f, 0.375f), Jitter({230, 120, 30}, rng)));
    m.Append(MakeBox({0.3f, 0.07f, 0.07f}, At(0.17f, 0.3f, 0.55f), Jitter({230, 120, 30}, rng)));
    m.Append(
        Slab(0.9f, 0.02f, 0.03f, 0, -0.44f, 0.03f, Jitter({220, 200, 40}, rng)));  // safety rail
    e.area_min = {-0.3, -0.3};
    e.area_max = {0.15, 0.15};
  } else if (name == "inside_box") {
    m = Slab(1.0f, 0.8f, 0.03f, 0, 0, -0.01f, Jitter({140, 120, 90}, rng));  // table under the bin
    const Rgb8 bin = Jitter({40, 90, 170}, rng);
    m.Append(Slab(0.5f, 0.38f, 0.01f, 0, 0, 0, bin));
    const float wall = 0.15f;
    m.Append(Slab(0.52f, 0.012f, wall, 0, 0.195f, wall, bin));
    m.Append(Slab(0.52f, 0.012f, wall, 0, -0.195f, wall, bin));
    m.Append(Slab(0.012f, 0.4f, wall, 0.255f, 0, wall, bin));
    m.Append(Slab(0.012f, 0.4f, wall, -0.255f, 0, wall, bin));
    e.area_min = {-0.22, -0.16};
    e.area_max = {0.22, 0.16};
    e.min_elevation_deg = 60.0;
    e.max_elevation_deg = 80.0;
  } else if (name == "shelf") {
    const Rgb8 wood = Jitter({180, 150, 110}, rng);
    m = Slab(0.9f, 0.35f, 0.02f, 0, 0, 0, wood);            // the board objects stand on
    m.Append(Slab(0.9f, 0.35f, 0.02f, 0, 0, 0.42f, wood));  // board above
    m.Append(Slab(0.9f, 0.01f, 0.5f, 0, 0.18f, 0.44f, Jitter({120, 100, 80}, rng)));  // back panel
    for (float x : {-0.46f, 0.46f}) m.Append(Slab(0.02f, 0.35f, 0.5f, x, 0, 0.44f, wood));
    m.Append(Slab(0.9f, 0.35f, 0.02f, 0, 0, -0.40f, wood));  // board below
    m.Append(MakeTexturedBox({0.1f, 0.2f, 0.25f}, At(-0.35f, 0.05f, 0.126f), seed + 11,
                             0.004f));  // books
    m.Append(MakeTexturedBox({0.06f, 0.2f, 0.24f}, At(-0.27f, 0.05f, 0.121f), seed + 12, 0.004f));
    e.area_min = {-0.2, -0.12};
    e.area_max = {0.38, 0.1};
    e.max_height_m = 0.36;
    e.azimuth_centre_deg = -90.0;
    e.azimuth_span_deg = 70.0;
    e.min_elevation_deg = 15.0;
    e.max_elevation_deg = 35.0;
    e.min_distance_m = 0.7;
    e.max_distance_m = 0.95;
  } else if (name == "cluttered_desk") {
    return MakeClutteredDesk(seed);
  } else {
    return absl::InvalidArgumentError(
        "unknown environment '" + name +
        "'; expected table, office_desk, lab_table, robot_platform, inside_box, shelf or "
        "cluttered_desk");
  }
  return e;
}

Mesh MakeDistractor(uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const Rgb8 c{static_cast<uint8_t>(rng() % 256), static_cast<uint8_t>(rng() % 256),
               static_cast<uint8_t>(rng() % 256)};
  Mesh m;
  switch (rng() % 4) {
    case 0:
      m = MakeBox({0.03f + 0.1f * u(rng), 0.03f + 0.1f * u(rng), 0.02f + 0.08f * u(rng)},
                  At(0, 0, 0), c);
      break;
    case 1:
      m = MakeCylinder(0.015f + 0.04f * u(rng), 0.03f + 0.12f * u(rng), At(0, 0, 0), c);
      break;
    case 2:
      m = MakeSphere(0.02f + 0.03f * u(rng), At(0, 0, 0), c);
      break;
    default: {  // mug: cup and handle
      const float r = 0.035f + 0.01f * u(rng);
      m = MakeCylinder(r, 0.09f, At(0, 0, 0), c);
      m.Append(MakeBox({0.012f, 0.03f, 0.06f}, At(r + 0.01f, 0, 0), c));
    }
  }
  CentreOnBoundingBox(&m);
  return m;
}

}  // namespace scenepose
