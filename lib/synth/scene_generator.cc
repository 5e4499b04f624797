#include "synth/scene_generator.h"

#include <array>
#include <cmath>
#include <map>
#include <optional>
#include <random>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "render/rasterizer.h"
#include "render/virtual_scan.h"
#include "synth/clutter.h"

namespace scenepose {
Eigen::Matrix3d RestingOrientation(int k) {
  switch (k) {
    case 0:
      return Eigen::Matrix3d::Identity();
    case 1:
      return Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
    case 2:
      return Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
    case 3:
      return Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
    case 4:
      return Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
    default:
      return Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
  }
}

std::vector<int> StableOrientations(const OrientedPoints& surface) {
  std::array<double, 6> height{};
  for (int k = 0; k < 6; ++k) {
    const Eigen::Matrix3d R = RestingOrientation(k);
    double lo = 1e9, hi = -1e9;
    for (const auto& p : surface.points) {
      const double z = (R * p.cast<double>()).z();
      lo = std::min(lo, z);
      hi = std::max(hi, z);
    }
    height[k] = hi - lo;
  }
  const double lowest = *std::min_element(height.begin(), height.end());
  std::vector<int> out;
  for (int k = 0; k < 6; ++k)
    if (height[k] <= 1.6 * lowest) out.push_back(k);
  return out;
}

namespace {

constexpr int kBackgroundInstance = 1 << 20;
constexpr int kDistractorBase = 1 << 16;

/// Drop placement on a height map of everything placed so far: an object comes to rest on
/// the highest point under its footprint, so it never interpenetrates what lies below.
class HeightMap {
 public:
  HeightMap(double cell, double margin)
      : inv_(1.0 / cell), dilate_(static_cast<int>(std::ceil(margin / cell))) {}

  using Cells = std::map<std::pair<int, int>, double>;  // cell -> lowest object z above it
  Cells Footprint(const std::vector<Eigen::Vector3d>& pts) const {
    Cells out;
    for (const auto& p : pts) {
      const int x = static_cast<int>(std::floor(p.x() * inv_)),
                y = static_cast<int>(std::floor(p.y() * inv_));
      for (int dx = -dilate_; dx <= dilate_; ++dx)
        for (int dy = -dilate_; dy <= dilate_; ++dy) {
          auto [it, inserted] = out.emplace(std::make_pair(x + dx, y + dy), p.z());
          if (!inserted) it->second = std::min(it->second, p.z());
        }
    }
    return out;
  }
  /// Height the object must be lifted by so that it rests on the map, and the share of its
  /// footprint in contact (within `contact` of touching).
  std::pair<double, double> Rest(const Cells& fp, double contact) const {
    double lift = 0.0;
    for (const auto& [c, zlow] : fp) lift = std::max(lift, Top(c) - zlow);
    int touching = 0;
    for (const auto& [c, zlow] : fp) touching += (zlow + lift) - Top(c) < contact;
    return {lift, fp.empty() ? 0.0 : static_cast<double>(touching) / fp.size()};
  }
  bool Free(const Cells& fp) const {
    for (const auto& [c, z] : fp)
      if (top_.count(c)) return false;
    return true;
  }
  void Add(const std::vector<Eigen::Vector3d>& pts) {
    for (const auto& p : pts) {
      auto key = std::make_pair(static_cast<int>(std::floor(p.x() * inv_)),
                                static_cast<int>(std::floor(p.y() * inv_)));
      auto [it, inserted] = top_.emplace(key, p.z());
      if (!inserted) it->second = std::max(it->second, p.z());
    }
  }

 private:
  double Top(const std::pair<int, int>& c) const {
    auto it = top_.find(c);
    return it == top_.end() ? 0.0 : it->second;
  }
  double inv_;
  int dilate_;
  std::map<std::pair<int, int>, double> top_;
};

struct Placer {
  const SceneGeneratorOptions& o;
  const Environment& env;
  std::mt19937_64& rng;
  HeightMap map;

  /// Tries to place `surface` (object frame); on success returns object-to-world. With
  /// `max_tilt_deg` > 0 it leans by up to that much off its resting orientation (about a
  /// horizontal axis), resting on whatever it touches first.
  std::optional<Eigen::Isometry3d> Place(const OrientedPoints& surface,
                                         bool allow_stacking,
                                         double max_tilt_deg = 0.0) {
    std::uniform_real_distribution<double> uni(0.0, 1.0);
    const Eigen::Vector2d c = 0.5 * (env.area_min + env.area_max);
    const Eigen::Vector2d half = 0.5 * o.area_scale * (env.area_max - env.area_min);
    const std::vector<int> stable = StableOrientations(surface);
    // Stacking asks that a share of the footprint touch what it rests on. A partial scan (a
    // real object's model seen from one side, as import-pcd makes) has no flat underside: if
    // none of its resting orientations passes that on the bare table, it is placed only where
    // the table beneath it is free (it rests on the table, nothing under it).
    const bool stackable = allow_stacking && SupportsItselfOnATable(surface, stable);
    for (int attempt = 0; attempt < 60; ++attempt) {
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.linear() =
          Eigen::AngleAxisd(2 * M_PI * uni(rng), Eigen::Vector3d::UnitZ()).toRotationMatrix() *
          RestingOrientation(stable[rng() % stable.size()]);
      if (max_tilt_deg > 0) {
        const double axis = 2 * M_PI * uni(rng), tilt = max_tilt_deg * M_PI / 180.0 * uni(rng);
        T.linear() = Eigen::AngleAxisd(tilt, Eigen::Vector3d(std::cos(axis), std::sin(axis), 0))
                         .toRotationMatrix() *
                     T.linear();
      }
      std::vector<Eigen::Vector3d> pts;
      pts.reserve(surface.size());
      double zmin = 1e9;
      Eigen::Vector2d lo(1e9, 1e9), hi(-1e9, -1e9);
      for (const auto& p : surface.points) {
        pts.push_back(T.linear() * p.cast<double>());
        zmin = std::min(zmin, pts.back().z());
        lo = lo.cwiseMin(pts.back().head<2>());
        hi = hi.cwiseMax(pts.back().head<2>());
      }
      // A centre such that the whole footprint stays inside the area.
      const Eigen::Vector2d room = half - 0.5 * (hi - lo);
      if ((room.array() < 0).any()) continue;
      const Eigen::Vector2d mid = 0.5 * (lo + hi);
      const Eigen::Vector2d at =
          c + Eigen::Vector2d((2 * uni(rng) - 1) * room.x(), (2 * uni(rng) - 1) * room.y()) - mid;
      for (auto& p : pts) p += Eigen::Vector3d(at.x(), at.y(), -zmin);
      const auto fp = map.Footprint(pts);
      double lift = 0.0;
      if (stackable) {
        const auto [l, support] = map.Rest(fp, 0.006);
        if (support < o.min_support_fraction && max_tilt_deg <= 0) continue;
        lift = l;
      } else if (!map.Free(fp)) {
        continue;
      }
      double top = 0.0;
      for (auto& p : pts) {
        p.z() += lift;
        top = std::max(top, p.z());
      }
      if (env.max_height_m > 0 && top > env.max_height_m) continue;
      map.Add(pts);
      T.translation() = Eigen::Vector3d(at.x(), at.y(), lift - zmin);
      return T;
    }
    return std::nullopt;
  }

  bool SupportsItselfOnATable(const OrientedPoints& surface, const std::vector<int>& stable) const {
    for (int k : stable) {
      std::vector<Eigen::Vector3d> pts;
      pts.reserve(surface.size());
      double zmin = 1e9;
      for (const auto& p : surface.points) {
        pts.push_back(RestingOrientation(k) * p.cast<double>());
        zmin = std::min(zmin, pts.back().z());
      }
      for (auto& p : pts) p.z() -= zmin;
      const HeightMap bare(o.footprint_cell_m, o.footprint_margin_m);
      if (bare.Rest(bare.Footprint(pts), 0.006).second >= o.min_support_fraction) return true;
    }
    return false;
  }
};

/// The camera poses of one scene (CameraTrajectory): arc advances the azimuth by a fixed step
/// while elevation and distance drift smoothly inside the environment's ranges; orbit covers
/// the whole azimuth span at the middle elevation and distance; random draws each frame
/// anywhere in the ranges. All add the hand-held jitter.
std::vector<Eigen::Isometry3d> CameraSweep(const Environment& env,
                                           const Eigen::Vector3d& target,
                                           const SceneGeneratorOptions& o,
                                           std::mt19937_64& rng) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> jitter(0.0, 1.0);
  const double deg = M_PI / 180.0;
  const double span = env.azimuth_span_deg;
  const bool orbit = o.trajectory == CameraTrajectory::kOrbit;
  const double total =
      orbit ? span : std::min(span, o.sweep_deg_per_frame * std::max(0, o.frames - 1));
  const double start = env.azimuth_centre_deg - span / 2 + (span - total) * uni(rng);
  double el0 = uni(rng), el1 = uni(rng), d0 = uni(rng), d1 = uni(rng);
  if (orbit) el0 = el1 = d0 = d1 = 0.5;
  std::vector<Eigen::Isometry3d> out;
  for (int f = 0; f < o.frames; ++f) {
    double t = o.frames > 1 ? static_cast<double>(f) / (o.frames - 1) : 0.5;
    double az_t = t, el_t = el0 + (el1 - el0) * t, d_t = d0 + (d1 - d0) * t;
    if (o.trajectory == CameraTrajectory::kRandom) {
      az_t = uni(rng);
      el_t = uni(rng);
      d_t = uni(rng);
    }
    const double az = (start + total * az_t + o.jitter_deg * jitter(rng)) * deg;
    const double el =
        (env.min_elevation_deg + (env.max_elevation_deg - env.min_elevation_deg) * el_t +
         o.jitter_deg * 0.5 * jitter(rng)) *
        deg;
    const double r = env.min_distance_m + (env.max_distance_m - env.min_distance_m) * d_t;
    const Eigen::Vector3d eye =
        target +
        r * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    // The look-at point wanders 2 cm at the default 4 degrees of jitter, in proportion
    // otherwise (jitter 0 is a camera on a tripod).
    const Eigen::Vector3d look =
        target + 0.02 * (o.jitter_deg / 4.0) * Eigen::Vector3d(jitter(rng), jitter(rng), 0.0);
    Eigen::Isometry3d cam = LookAt(eye, look, Eigen::Vector3d::UnitZ());
    // A little roll, as a hand-held sensor has.
    cam.rotate(Eigen::AngleAxisd(o.jitter_deg * 0.5 * deg * jitter(rng), Eigen::Vector3d::UnitZ()));
    out.push_back(cam);
  }
  return out;
}

/// The pose a frame reports: `truth` moved by a translation of RMS length `noise_m` and a
/// rotation of RMS angle `noise_deg` (about the camera's centre), seeded per frame.
Eigen::Isometry3d ReportedCameraPose(const Eigen::Isometry3d& truth,
                                     const SceneGeneratorOptions& o,
                                     int frame_index) {
  if (o.camera_pose_noise_m <= 0.0 && o.camera_pose_noise_deg <= 0.0) return truth;
  std::mt19937_64 rng(o.seed * 2654435761ull + static_cast<uint64_t>(frame_index) * 40503ull +
                      5ull);
  std::normal_distribution<double> n(0.0, 1.0 / std::sqrt(3.0));
  const Eigen::Vector3d dt(n(rng), n(rng), n(rng));
  const Eigen::Vector3d dr(n(rng), n(rng), n(rng));
  const Eigen::Vector3d w = dr * o.camera_pose_noise_deg * M_PI / 180.0;
  Eigen::Isometry3d reported = truth;
  if (w.norm() > 0.0)
    reported.linear() =
        Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix() * truth.linear();
  reported.translation() += dt * o.camera_pose_noise_m;
  return reported;
}

/// Whether the segment a -> b passes through a triangle of `mesh` (Moller-Trumbore), ignoring
/// hits within `end_margin` of b (the support surface the segment ends on).
bool SegmentHitsMesh(const Mesh& mesh,
                     const Eigen::Vector3d& a,
                     const Eigen::Vector3d& b,
                     double end_margin) {
  const Eigen::Vector3d dir = b - a;
  const double len = dir.norm();
  if (len <= end_margin) return false;
  const double t_max = 1.0 - end_margin / len;
  for (const auto& tri : mesh.triangles) {
    const Eigen::Vector3d v0 = mesh.vertices[tri[0]].cast<double>();
    const Eigen::Vector3d e1 = mesh.vertices[tri[1]].cast<double>() - v0;
    const Eigen::Vector3d e2 = mesh.vertices[tri[2]].cast<double>() - v0;
    const Eigen::Vector3d p = dir.cross(e2);
    const double det = e1.dot(p);
    if (std::abs(det) < 1e-12) continue;
    const Eigen::Vector3d s = a - v0;
    const double u = s.dot(p) / det;
    if (u < 0.0 || u > 1.0) continue;
    const Eigen::Vector3d q = s.cross(e1);
    const double v = dir.dot(q) / det;
    if (v < 0.0 || u + v > 1.0) continue;
    const double t = e2.dot(q) / det;
    if (t > 0.0 && t < t_max) return true;
  }
  return false;
}

}  // namespace

absl::StatusOr<CameraTrajectory> ParseCameraTrajectory(const std::string& name) {
  if (name == "arc") return CameraTrajectory::kArc;
  if (name == "orbit") return CameraTrajectory::kOrbit;
  if (name == "random") return CameraTrajectory::kRandom;
  return absl::InvalidArgumentError("unknown trajectory '" + name +
                                    "'; expected arc, orbit or random");
}

absl::StatusOr<ScenePreset> ParseScenePreset(const std::string& name) {
  if (name == "table") return ScenePreset::kTable;
  if (name == "ln66") return ScenePreset::kLn66;
  if (name == "jhuscene") return ScenePreset::kJhuScene;
  if (name == "textured") return ScenePreset::kTextured;
  if (name == "clutter") return ScenePreset::kClutter;
  return absl::InvalidArgumentError("unknown preset '" + name +
                                    "'; expected table, ln66, jhuscene, textured or clutter");
}

std::string PresetName(ScenePreset p) {
  switch (p) {
    case ScenePreset::kLn66:
      return "ln66";
    case ScenePreset::kJhuScene:
      return "jhuscene";
    case ScenePreset::kTextured:
      return "textured";
    case ScenePreset::kClutter:
      return "clutter";
    default:
      return "table";
  }
}

SceneGeneratorOptions SceneGeneratorOptions::ForPreset(ScenePreset p) {
  SceneGeneratorOptions o;
  o.preset = p;
  switch (p) {
    case ScenePreset::kTable:
      o.environment = "table";
      o.area_scale = 0.75;
      break;
    case ScenePreset::kLn66:  // ISRR'15: 4-10 parts, touching and stacked, background removed
      o.environment = "table";
      o.min_objects = 4;
      o.max_objects = 10;
      o.stack = true;
      o.footprint_margin_m = 0.0;
      o.area_scale = 0.55;
      o.remove_background = true;
      break;
    case ScenePreset::kJhuScene:  // ICRA'16: >= 3 tools in clutter, five environments
      o.min_objects = 3;
      o.max_objects = 5;
      o.allow_repeats = false;
      o.min_distractors = 2;
      o.max_distractors = 6;
      break;
    case ScenePreset::kTextured:  // ICARCV'14: >= 4 textured objects on a plane, some occluded
      o.environment = "table";
      o.min_objects = 4;
      o.max_objects = 6;
      o.allow_repeats = false;
      o.area_scale = 0.9;
      o.min_distractors = 0;
      o.max_distractors = 2;
      break;
    case ScenePreset::kClutter:  // real cluttered desks: dense, touching, among unknown things
      o.environment = "cluttered_desk";
      o.min_objects = 5;
      o.max_objects = 8;
      o.allow_repeats = false;
      o.unknown_per_object = true;
      o.min_distractors = 2;
      o.max_distractors = 6;
      o.stack = true;
      o.footprint_margin_m = 0.0;
      o.min_support_fraction = 0.3;
      o.sweep_deg_per_frame = 20.0;
      o.sensor = SensorOptions::KinectV1();
      break;
  }
  return o;
}

absl::StatusOr<ClutterMesh> MakeClutterMesh(Mesh mesh) {
  SP_ASSIGN_OR_RETURN(OrientedPoints surface, ScanMesh(mesh, kClutterScan));
  return ClutterMesh{std::move(mesh), std::move(surface)};
}

absl::Status SceneGeneratorOptions::Validate() const {
  if (min_objects < 0 || max_objects < min_objects)
    return absl::InvalidArgumentError("scene: need 0 <= min_objects <= max_objects");
  if (min_distractors < 0 || max_distractors < min_distractors)
    return absl::InvalidArgumentError("scene: need 0 <= min_distractors <= max_distractors");
  if (frames < 1) return absl::InvalidArgumentError("scene: frames must be >= 1");
  if (!(camera_pose_noise_m >= 0.0) || !(camera_pose_noise_deg >= 0.0) ||
      camera_pose_noise_m > 1.0 || camera_pose_noise_deg > 45.0)
    return absl::InvalidArgumentError(
        "scene: camera pose noise must be in [0, 1] m and [0, 45] degrees");
  if (!(footprint_cell_m > 0) || footprint_margin_m < 0)
    return absl::InvalidArgumentError("scene: footprint_cell_m must be > 0 and the margin >= 0");
  if (!(area_scale > 0 && area_scale <= 1))
    return absl::InvalidArgumentError("scene: area_scale must be in (0, 1]");
  if (decoys_per_scene < 0 || !(max_tilt_deg >= 0 && max_tilt_deg <= 90))
    return absl::InvalidArgumentError(
        "scene: need decoys_per_scene >= 0 and max_tilt_deg in [0, 90]");
  if (!(min_support_fraction > 0 && min_support_fraction <= 1))
    return absl::InvalidArgumentError("scene: min_support_fraction must be in (0, 1]");
  SP_RETURN_IF_ERROR(sensor.Validate());
  return intrinsics.Validate();
}

absl::StatusOr<SceneSpec> GenerateScene(const std::vector<SynthObject>& objects,
                                        const SceneGeneratorOptions& o) {
  SP_RETURN_IF_ERROR(o.Validate());
  if (objects.empty() && o.max_objects > 0)
    return absl::InvalidArgumentError("scene: no objects to place");
  for (const auto& obj : objects) {
    if (obj.surface.empty())
      return absl::InvalidArgumentError(
          absl::StrCat("scene: object ", obj.id, " has no surface points"));
  }
  std::mt19937_64 rng(o.seed);
  SceneSpec s;
  SP_ASSIGN_OR_RETURN(
      s.environment,
      MakeEnvironment(o.environment.empty() ? "table" : o.environment, o.seed * 31 + 7));
  Placer placer{o, s.environment, rng, HeightMap(o.footprint_cell_m, o.footprint_margin_m)};
  const int target = o.min_objects + static_cast<int>(rng() % (o.max_objects - o.min_objects + 1));
  std::vector<int> pool(objects.size());
  for (size_t i = 0; i < pool.size(); ++i) pool[i] = static_cast<int>(i);
  std::shuffle(pool.begin(), pool.end(), rng);
  // Unknown objects of the clutter preset: half beneath and among the known ones, half on top.
  std::vector<Mesh> others_store;
  std::vector<const Mesh*> others;
  int unknown_total = 0, unknown_before = 0;
  if (o.unknown_per_object) {
    others_store = UnknownProceduralObjects(objects);
    for (const Mesh& m : others_store) others.push_back(&m);
    unknown_total = target + o.min_distractors +
                    static_cast<int>(rng() % (o.max_distractors - o.min_distractors + 1));
    unknown_before = unknown_total / 2;
  }
  auto place_unknown = [&](int i) -> absl::Status {
    UnknownObject u = MakeUnknownObject(others, o.seed * 977 + static_cast<uint64_t>(i));
    auto scan = ScanMesh(u.mesh, kClutterScan);
    if (!scan.ok()) return scan.status();
    if (auto T = placer.Place(*scan, o.stack))
      s.distractors.push_back({std::move(u.mesh), *T, u.shiny, u.kind});
    return absl::OkStatus();
  };
  for (int i = 0; i < unknown_before; ++i) SP_RETURN_IF_ERROR(place_unknown(i));
  for (int n = 0, attempts = 0; n < target && attempts < 4 * target + 8; ++attempts) {
    if (!o.allow_repeats && n >= static_cast<int>(pool.size())) break;
    const int idx = o.allow_repeats ? static_cast<int>(rng() % objects.size()) : pool[n];
    auto T = placer.Place(objects[idx].surface, o.stack, o.max_tilt_deg);
    if (!T) {
      // That object found no room: without repeats, try the others first.
      if (!o.allow_repeats) std::rotate(pool.begin() + n, pool.begin() + n + 1, pool.end());
      continue;
    }
    s.objects.push_back({idx, objects[idx].id, *T});
    ++n;
  }
  if (s.objects.empty() && target > 0)
    return absl::InternalError("scene: could not place any object");
  // Decoys (look-alikes of the objects, none of them) among and on the objects.
  if (o.decoys_per_scene > 0 && !o.decoys.empty()) {
    std::vector<size_t> order(o.decoys.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::shuffle(order.begin(), order.end(), rng);
    order.resize(std::min(order.size(), static_cast<size_t>(o.decoys_per_scene)));
    for (size_t i : order) {
      if (auto T = placer.Place(o.decoys[i].surface, o.stack))
        s.distractors.push_back({o.decoys[i].mesh, *T, false, "decoy"});
    }
  }
  for (int i = unknown_before; i < unknown_total; ++i) SP_RETURN_IF_ERROR(place_unknown(i));
  const int distractors =
      o.unknown_per_object
          ? 0
          : o.min_distractors +
                static_cast<int>(rng() % (o.max_distractors - o.min_distractors + 1));
  for (int i = 0; i < distractors; ++i) {
    PlacedMesh d;
    d.mesh = MakeDistractor(o.seed * 977 + i);
    auto scan = ScanMesh(d.mesh, kClutterScan);
    if (!scan.ok()) return scan.status();
    if (auto T = placer.Place(*scan, o.stack)) {
      d.to_world = *T;
      d.kind = "primitive";
      s.distractors.push_back(std::move(d));
    }
  }
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const auto& p : s.objects) centre += p.object_to_world.translation();
  if (!s.objects.empty()) {
    centre /= static_cast<double>(s.objects.size());
  } else {
    centre.head<2>() = 0.5 * (s.environment.area_min + s.environment.area_max);
  }
  centre.z() = 0.03;
  // A sweep that passes behind a post or a wall (robot_platform's uprights, inside_box's
  // rims) would render frames that show nothing but it, closer than the sensor's range:
  // draw the sweep again until every camera sees the objects' centre.
  constexpr int kSweepAttempts = 32;
  for (int attempt = 0;; ++attempt) {
    s.camera_to_world = CameraSweep(s.environment, centre, o, rng);
    bool clear = true;
    for (const auto& cam : s.camera_to_world)
      clear = clear && !SegmentHitsMesh(s.environment.background, cam.translation(), centre, 0.04);
    if (clear) break;
    if (attempt + 1 == kSweepAttempts) {
      return absl::InternalError(absl::StrCat("scene: no camera sweep of ", s.environment.name,
                                              " sees the objects in ", kSweepAttempts,
                                              " attempts"));
    }
  }
  return s;
}

absl::StatusOr<RenderedFrame> RenderSceneFrame(const std::vector<SynthObject>& objects,
                                               const SceneSpec& s,
                                               int frame_index,
                                               const SceneGeneratorOptions& o) {
  if (frame_index < 0 || frame_index >= static_cast<int>(s.camera_to_world.size())) {
    return absl::OutOfRangeError(absl::StrCat("scene has no frame ", frame_index));
  }
  const Eigen::Isometry3d world_to_cam = s.camera_to_world[frame_index].inverse();
  std::vector<RenderObject> items;
  if (!s.environment.background.triangles.empty()) {  // empty: an object alone (sensor views)
    items.push_back({&s.environment.background, nullptr, world_to_cam, kBackgroundInstance});
  }
  for (size_t i = 0; i < s.distractors.size(); ++i) {
    items.push_back({&s.distractors[i].mesh, nullptr, world_to_cam * s.distractors[i].to_world,
                     kDistractorBase + static_cast<int>(i)});
  }
  const size_t first_object = items.size();
  for (size_t i = 0; i < s.objects.size(); ++i) {
    const SynthObject& obj = objects[s.objects[i].object_index];
    RenderObject r;
    if (!obj.mesh.triangles.empty()) {
      r.mesh = &obj.mesh;
    } else {
      r.points = &obj.points;
    }
    r.pose = world_to_cam * s.objects[i].object_to_world;
    r.instance_id = static_cast<int>(i) + 1;
    items.push_back(r);
  }
  SP_ASSIGN_OR_RETURN(RenderResult full, Render(items, o.intrinsics));
  // Shiny distractors lose depth in blobs.
  Image<uint8_t> shiny;
  for (size_t i = 0; i < s.distractors.size(); ++i) {
    if (!s.distractors[i].shiny) continue;
    if (shiny.empty()) shiny = Image<uint8_t>(o.intrinsics.width, o.intrinsics.height, 0);
    for (size_t p = 0; p < full.instance.size(); ++p)
      shiny.data[p] |= full.instance.data[p] == kDistractorBase + static_cast<int>(i);
  }
  RenderedFrame out;
  out.true_camera_to_world = s.camera_to_world[frame_index];
  SP_ASSIGN_OR_RETURN(
      out.frame,
      SimulateSensor(full, o.intrinsics, o.sensor,
                     o.seed * 1000003ull + static_cast<uint64_t>(frame_index) * 7919ull + 17ull,
                     shiny.empty() ? nullptr : &shiny));
  out.frame.camera_to_world = ReportedCameraPose(out.true_camera_to_world, o, frame_index);
  const int n = static_cast<int>(s.objects.size());
  auto is_object = [n](int inst) { return inst >= 1 && inst <= n; };
  out.labels = LabelImage(o.intrinsics.width, o.intrinsics.height);
  for (size_t p = 0; p < full.instance.size(); ++p) {
    const int inst = full.instance.data[p];
    if (is_object(inst)) out.labels.data[p] = s.objects[inst - 1].object_id;
    if (o.remove_background && !is_object(inst)) {
      out.frame.depth.data[p] = 0.0f;
      out.frame.color.data[p] = Rgb8{0, 0, 0};
    }
  }
  auto extend = [](PixelBox* b, int u, int v) {
    *b = b->empty() ? PixelBox{u, v, u, v}
                    : PixelBox{std::min(b->x_min, u), std::min(b->y_min, v), std::max(b->x_max, u),
                               std::max(b->y_max, v)};
  };
  for (int i = 0; i < n; ++i) {
    // BOP: visible fraction = visible pixels / pixels of the object rendered alone.
    SP_ASSIGN_OR_RETURN(RenderResult alone, Render({items[first_object + i]}, o.intrinsics));
    GtInfo info;
    Image<uint8_t> mask(o.intrinsics.width, o.intrinsics.height, 0);
    for (int v = 0; v < o.intrinsics.height; ++v) {
      for (int u = 0; u < o.intrinsics.width; ++u) {
        const size_t p = static_cast<size_t>(v) * o.intrinsics.width + u;
        if (alone.instance.data[p] == 0) continue;
        ++info.px_count_all;
        extend(&info.bbox_obj, u, v);
        info.px_count_valid += out.frame.depth.data[p] > 0.0f;
        if (full.instance.data[p] == i + 1) {
          ++info.px_count_visib;
          extend(&info.bbox_visib, u, v);
          mask.data[p] = 255;
        }
      }
    }
    if (info.px_count_all == 0) continue;  // outside the view: not listed, as in BOP
    GtInstance g;
    g.object_id = s.objects[i].object_id;
    g.pose = items[first_object + i].pose;
    g.visib_fract = static_cast<double>(info.px_count_visib) / info.px_count_all;
    out.gt.push_back(g);
    out.gt_info.push_back(info);
    out.mask_visib.push_back(std::move(mask));
  }
  return out;
}

}  // namespace scenepose
