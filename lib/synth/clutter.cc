#include "synth/clutter.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "synth/mesh_builder.h"
#include "synth/procedural_objects.h"
#include "synth/textures.h"

namespace scenepose {
namespace {

using Rng = std::mt19937_64;

float Uniform(Rng& rng, float lo, float hi) {
  return std::uniform_real_distribution<float>(lo, hi)(rng);
}

Rgb8 RandomColor(Rng& rng, int lo = 0, int hi = 255) {
  std::uniform_int_distribution<int> c(lo, hi);
  return Rgb8{static_cast<uint8_t>(c(rng)), static_cast<uint8_t>(c(rng)),
              static_cast<uint8_t>(c(rng))};
}

Rgb8 Grey(int g) {
  return Rgb8{static_cast<uint8_t>(g), static_cast<uint8_t>(g), static_cast<uint8_t>(g)};
}

Mesh Slab(float sx, float sy, float sz, float x, float y, float z_top, Rgb8 c) {
  return MakeBox({sx, sy, sz}, At(x, y, z_top - sz / 2), c);
}

/// A cable: a tube of radius r along a wavy curve in the xy plane.
Mesh Cable(Rng& rng) {
  const float r = Uniform(rng, 0.0025f, 0.005f), length = Uniform(rng, 0.25f, 0.45f);
  const Rgb8 c =
      rng() % 2 ? Grey(static_cast<int>(Uniform(rng, 20, 60))) : RandomColor(rng, 60, 240);
  const int n = 10;
  const float a1 = Uniform(rng, 0.5f, 2.0f), a2 = Uniform(rng, 0.0f, 6.28f),
              amp = Uniform(rng, 0.02f, 0.07f);
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i <= n; ++i) {
    const float t = static_cast<float>(i) / n;
    pts.emplace_back(length * (t - 0.5f), amp * std::sin(a1 * 6.28f * t + a2), 0.0f);
  }
  Mesh m;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3f d = pts[i + 1] - pts[i];
    m.Append(
        MakeCylinder(r, d.norm() + r, Along(d.normalized(), 0.5f * (pts[i] + pts[i + 1])), c, 8));
  }
  return m;
}

/// A laptop, lid open 95-125 degrees: base, keyboard, hinge line, lid.
Mesh Laptop(Rng& rng) {
  const float w = Uniform(rng, 0.28f, 0.34f), d = Uniform(rng, 0.2f, 0.24f), t = 0.018f;
  const Rgb8 body = rng() % 2 ? Grey(static_cast<int>(Uniform(rng, 160, 200)))
                              : Grey(static_cast<int>(Uniform(rng, 35, 60)));
  Mesh m = MakeBox({w, d, t}, At(0, 0, t / 2), body);
  m.Append(MakeBox({w * 0.85f, d * 0.45f, 0.002f}, At(0, 0.02f, t + 0.001f), Grey(25)));  // keys
  const float open = Uniform(rng, 95.0f, 125.0f) * static_cast<float>(M_PI) / 180.0f;
  Eigen::Isometry3f lid = At(0, d / 2, t);
  lid.rotate(Eigen::AngleAxisf(-(static_cast<float>(M_PI) - open), Eigen::Vector3f::UnitX()));
  lid.translate(Eigen::Vector3f(0, -d / 2, 0.004f));
  m.Append(MakeBox({w, d, 0.008f}, lid, body));
  return m;
}

Mesh Mug(Rng& rng) {
  const float r = Uniform(rng, 0.035f, 0.045f), h = Uniform(rng, 0.08f, 0.11f);
  const Rgb8 c = RandomColor(rng);
  Mesh m = MakeCylinder(r, h, At(0, 0, 0), c);
  m.Append(MakeBox({0.012f, 0.03f, h * 0.6f}, At(r + 0.008f, 0, 0), c));
  m.Append(MakeCylinder(r * 0.85f, 0.004f, At(0, 0, h / 2 - 0.001f), Grey(40)));  // the dark inside
  return m;
}

Mesh Bowl(Rng& rng) {
  const float r = Uniform(rng, 0.06f, 0.09f), flat = Uniform(rng, 0.45f, 0.6f);
  Mesh m = MakeSphere(r, At(0, 0, 0), RandomColor(rng, 80, 250), 20);  // an upturned bowl, squashed
  for (auto& v : m.vertices) v.z() *= flat;
  for (auto& n : m.normals) n = Eigen::Vector3f(n.x() * flat, n.y() * flat, n.z()).normalized();
  return m;
}

Mesh Bottle(Rng& rng) {
  const float r = Uniform(rng, 0.025f, 0.04f), h = Uniform(rng, 0.14f, 0.24f);
  const Rgb8 c = RandomColor(rng);
  Mesh m = MakeCylinder(r, h, At(0, 0, 0), c);
  m.Append(MakeCylinder(r * 0.4f, 0.05f, At(0, 0, h / 2 + 0.025f), c));
  m.Append(MakeCylinder(r * 0.45f, 0.015f, At(0, 0, h / 2 + 0.055f), RandomColor(rng)));
  return m;
}

/// A bench press / vice of bare metal: base plate, column, arm, handle.
Mesh Press(Rng& rng) {
  const Rgb8 steel = Grey(static_cast<int>(Uniform(rng, 110, 170)));
  const float s = Uniform(rng, 0.8f, 1.3f);
  Mesh m = MakeBox({0.16f * s, 0.12f * s, 0.02f * s}, At(0, 0, 0.01f * s), steel);
  m.Append(MakeCylinder(0.02f * s, 0.2f * s, At(-0.05f * s, 0, 0.12f * s), steel));
  m.Append(MakeBox({0.14f * s, 0.05f * s, 0.05f * s}, At(0.0f, 0, 0.19f * s), steel));
  m.Append(MakeCylinder(0.006f * s, 0.14f * s,
                        Along(Eigen::Vector3f::UnitY(), {0.05f * s, 0, 0.2f * s}), Grey(40)));
  return m;
}

Mesh Books(Rng& rng) {
  Mesh m;
  float z = 0.0f;
  const int n = 2 + static_cast<int>(rng() % 3);
  for (int i = 0; i < n; ++i) {
    const float t = Uniform(rng, 0.015f, 0.04f);
    m.Append(MakeTexturedBox({Uniform(rng, 0.14f, 0.22f), Uniform(rng, 0.18f, 0.28f), t},
                             At(Uniform(rng, -0.01f, 0.01f), 0, z + t / 2), rng(), 0.004f));
    z += t;
  }
  return m;
}

}  // namespace

Environment MakeClutteredDesk(uint64_t seed) {
  Rng rng(seed);
  Environment e;
  e.name = "cluttered_desk";
  Mesh& m = e.background;
  // The desk's top is a printed cloth (a label texture at 8 mm), its body plain.
  m = MakeTexturedBox({1.4f, 0.8f, 0.004f}, At(0, 0, -0.002f), seed * 7 + 1, 0.008f);
  m.Append(Slab(1.4f, 0.8f, 0.03f, 0, 0, -0.004f, RandomColor(rng, 90, 200)));
  m.Append(Slab(1.8f, 0.02f, 1.75f, 0, 0.42f, 1.0f, RandomColor(rng, 170, 235)));  // wall
  m.Append(Slab(4.0f, 4.0f, 0.02f, 0, -1.4f, -0.75f, RandomColor(rng, 60, 140)));  // floor
  m.Append(MakeTexturedBox({0.4f, 0.004f, 0.3f}, At(0.3f, 0.408f, 0.6f), seed * 7 + 2,
                           0.006f));  // poster
  const float mon = Uniform(rng, -0.25f, 0.05f);
  m.Append(Slab(0.55f, 0.04f, 0.32f, mon, 0.34f, 0.45f, Grey(28)));  // monitor
  m.Append(Slab(0.06f, 0.06f, 0.13f, mon, 0.34f, 0.13f, Grey(40)));
  m.Append(Slab(0.44f, 0.14f, 0.025f, mon + 0.05f, 0.2f, 0.025f, Grey(50)));  // keyboard
  // A shelf unit on the floor beside the desk, with unknown things on its boards.
  const float side = rng() % 2 ? 1.0f : -1.0f, sx = side * 0.88f;
  const Rgb8 wood = RandomColor(rng, 120, 200);
  for (float z : {-0.2f, 0.14f, 0.48f})
    m.Append(Slab(0.3f, 0.35f, 0.02f, sx, 0.18f, z + 0.02f, wood));
  for (float dx : {-0.15f, 0.15f}) m.Append(Slab(0.02f, 0.35f, 1.27f, sx + dx, 0.18f, 0.52f, wood));
  std::vector<const Mesh*> none;
  for (float z : {0.16f, 0.5f}) {
    float x = sx - 0.12f;
    while (x < sx + 0.1f) {
      UnknownObject u = MakeUnknownObject(none, rng());
      const Box3 b = BoundingBox(u.mesh.vertices);
      const Eigen::Vector3f ext = b.Extent();
      if (ext.x() > 0.14f || ext.z() > 0.26f || ext.y() > 0.3f) continue;  // too big for the board
      Mesh placed = u.mesh;
      placed.Transform(At(x + ext.x() / 2, 0.18f + Uniform(rng, -0.05f, 0.05f), z - b.min.z()));
      m.Append(placed);
      x += ext.x() + 0.01f;
    }
  }
  e.area_min = {-0.35, -0.32};
  e.area_max = {0.35, 0.1};
  e.azimuth_centre_deg = -90.0;
  e.azimuth_span_deg = 140.0;
  e.min_elevation_deg = 30.0;
  e.max_elevation_deg = 70.0;
  e.min_distance_m = 0.6;
  e.max_distance_m = 1.2;
  return e;
}

UnknownObject MakeUnknownObject(const std::vector<const Mesh*>& others, uint64_t seed) {
  Rng rng(seed);
  UnknownObject u;
  // Kinds, with their share of draws: whole objects of other sets weigh most when given.
  const int pick = static_cast<int>(rng() % 100);
  const bool other = !others.empty() && pick < 30;
  const int k = other ? -1 : static_cast<int>(rng() % 100);
  if (other) {
    u.kind = "other";
    u.mesh = *others[rng() % others.size()];
  } else if (k < 18) {
    u.kind = "box";
    u.mesh = MakeTexturedBox(
        {Uniform(rng, 0.05f, 0.22f), Uniform(rng, 0.05f, 0.18f), Uniform(rng, 0.03f, 0.15f)},
        At(0, 0, 0), rng(), 0.004f);
  } else if (k < 33) {
    u.kind = "mug";
    u.mesh = Mug(rng);
  } else if (k < 46) {
    u.kind = "bottle";
    u.mesh = Bottle(rng);
    u.shiny = rng() % 3 == 0;
  } else if (k < 60) {
    u.kind = "cable";
    u.mesh = Cable(rng);
  } else if (k < 68) {
    u.kind = "bowl";
    u.mesh = Bowl(rng);
  } else if (k < 76) {
    u.kind = "books";
    u.mesh = Books(rng);
  } else if (k < 82) {
    u.kind = "laptop";
    u.mesh = Laptop(rng);
    u.shiny = true;
  } else if (k < 88) {
    u.kind = "press";
    u.mesh = Press(rng);
    u.shiny = true;
  } else {
    u.kind = "primitive";
    u.mesh = MakeDistractor(rng());
  }
  CentreOnBoundingBox(&u.mesh);
  return u;
}

std::vector<Mesh> UnknownProceduralObjects(const std::vector<SynthObject>& known,
                                           double tolerance) {
  auto sorted_extent = [](const std::vector<Vec3f>& pts) {
    Eigen::Vector3f e = BoundingBox(pts).Extent();
    std::sort(e.data(), e.data() + 3);
    return e;
  };
  std::vector<Eigen::Vector3f> known_extents;
  for (const auto& k : known) known_extents.push_back(sorted_extent(k.surface.points));
  std::vector<Mesh> out;
  auto all = ProceduralObjects("all");
  if (!all.ok()) return out;
  for (auto& p : *all) {
    bool excluded = false;
    for (const auto& k : known) excluded |= k.name == p.name;
    const Eigen::Vector3f e = sorted_extent(p.mesh.vertices);
    for (const auto& ke : known_extents) {
      excluded |= ((e - ke).cwiseAbs().array() <= tolerance * ke.array()).all();
    }
    if (!excluded) out.push_back(std::move(p.mesh));
  }
  return out;
}

}  // namespace scenepose
