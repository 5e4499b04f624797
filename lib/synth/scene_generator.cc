#include "synth/scene_generator.h"

#include <cmath>
#include <random>
#include <set>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "render/rasterizer.h"
#include "render/virtual_scan.h"
#include "synth/mesh_builder.h"

namespace scenepose {
namespace {

constexpr int kTableInstance = 1 << 20;

/// The 6 orientations that put one of the object's axes straight down.
Eigen::Matrix3d RestingOrientation(int k) {
  switch (k) {
    case 0: return Eigen::Matrix3d::Identity();
    case 1: return Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
    case 2: return Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
    case 3: return Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
    case 4: return Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
    default: return Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
  }
}

class Footprints {
 public:
  explicit Footprints(double cell) : inv_(1.0 / cell) {}
  /// Cells under the points (dilated by one cell so objects do not touch-intersect).
  std::set<std::pair<int, int>> Cells(const std::vector<Eigen::Vector3d>& pts) const {
    std::set<std::pair<int, int>> out;
    for (const auto& p : pts) {
      const int x = static_cast<int>(std::floor(p.x() * inv_)), y = static_cast<int>(std::floor(p.y() * inv_));
      for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy) out.insert({x + dx, y + dy});
    }
    return out;
  }
  bool Free(const std::set<std::pair<int, int>>& c) const {
    for (const auto& k : c)
      if (taken_.count(k)) return false;
    return true;
  }
  void Take(const std::set<std::pair<int, int>>& c) { taken_.insert(c.begin(), c.end()); }

 private:
  double inv_;
  std::set<std::pair<int, int>> taken_;
};

}  // namespace

absl::Status SceneGeneratorOptions::Validate() const {
  if (min_objects < 1 || max_objects < min_objects)
    return absl::InvalidArgumentError("scene: need 1 <= min_objects <= max_objects");
  if (frames < 1) return absl::InvalidArgumentError("scene: frames must be >= 1");
  if (!(min_camera_distance_m > 0.1 && max_camera_distance_m >= min_camera_distance_m))
    return absl::InvalidArgumentError("scene: need 0.1 < min_camera_distance <= max_camera_distance");
  if (!(min_elevation_deg > 0 && max_elevation_deg <= 90 && min_elevation_deg <= max_elevation_deg))
    return absl::InvalidArgumentError("scene: elevations must satisfy 0 < min <= max <= 90 degrees");
  if (!(footprint_cell_m > 0)) return absl::InvalidArgumentError("scene: footprint_cell_m must be > 0");
  if (sensor.depth_noise_at_1m < 0 || sensor.depth_quantum_m < 0)
    return absl::InvalidArgumentError("scene: sensor noise and quantum must be >= 0");
  return intrinsics.Validate();
}

absl::StatusOr<SceneSpec> GenerateScene(const std::vector<SynthObject>& objects,
                                        const SceneGeneratorOptions& o) {
  SP_RETURN_IF_ERROR(o.Validate());
  if (objects.empty()) return absl::InvalidArgumentError("scene: no objects to place");
  for (const auto& obj : objects) {
    if (obj.surface.empty()) {
      return absl::InvalidArgumentError(absl::StrCat("scene: object ", obj.id, " has no surface points"));
    }
  }
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  SceneSpec s;
  s.table = MakeBox(Eigen::Vector3f(static_cast<float>(o.table_size_m.x()), static_cast<float>(o.table_size_m.y()), 0.03f),
                    At(0, 0, -0.015f), Rgb8{150, 125, 95});
  const int target = o.min_objects + static_cast<int>(rng() % (o.max_objects - o.min_objects + 1));
  Footprints fp(o.footprint_cell_m);
  std::vector<int> pool(objects.size());
  for (size_t i = 0; i < pool.size(); ++i) pool[i] = static_cast<int>(i);
  std::shuffle(pool.begin(), pool.end(), rng);
  for (int n = 0, attempts = 0; n < target && attempts < 400; ++attempts) {
    const int idx = o.allow_repeats ? static_cast<int>(rng() % objects.size())
                                    : pool[n % pool.size()];
    if (!o.allow_repeats && n >= static_cast<int>(pool.size())) break;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::AngleAxisd(2 * M_PI * uni(rng), Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                 RestingOrientation(static_cast<int>(rng() % 6));
    T.translation() = Eigen::Vector3d((uni(rng) - 0.5) * o.placement_area_m.x(),
                                      (uni(rng) - 0.5) * o.placement_area_m.y(), 0.0);
    std::vector<Eigen::Vector3d> pts;
    double zmin = std::numeric_limits<double>::max();
    for (const auto& p : objects[idx].surface.points) {
      pts.push_back(T * p.cast<double>());
      zmin = std::min(zmin, pts.back().z());
    }
    T.translation().z() -= zmin;  // rest on the table top
    const auto cells = fp.Cells(pts);
    if (!fp.Free(cells)) continue;
    fp.Take(cells);
    s.objects.push_back({idx, objects[idx].id, T});
    ++n;
  }
  if (s.objects.empty()) return absl::InternalError("scene: could not place any object");
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const auto& p : s.objects) centre += p.object_to_world.translation();
  centre /= static_cast<double>(s.objects.size());
  centre.z() = 0.03;
  const double az0 = 2 * M_PI * uni(rng);
  for (int f = 0; f < o.frames; ++f) {
    // A hand-held sweep: azimuth advances around the scene with jitter in height and range.
    const double az = az0 + f * (2 * M_PI / std::max(3, o.frames + 1)) + 0.3 * (uni(rng) - 0.5);
    const double el = (o.min_elevation_deg + (o.max_elevation_deg - o.min_elevation_deg) * uni(rng)) * M_PI / 180.0;
    const double r = o.min_camera_distance_m + (o.max_camera_distance_m - o.min_camera_distance_m) * uni(rng);
    const Eigen::Vector3d eye = centre + r * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    const Eigen::Vector3d look = centre + Eigen::Vector3d(0.04 * (uni(rng) - 0.5), 0.04 * (uni(rng) - 0.5), 0.0);
    s.camera_to_world.push_back(LookAt(eye, look, Eigen::Vector3d::UnitZ()));
  }
  return s;
}

absl::StatusOr<RenderedFrame> RenderSceneFrame(const std::vector<SynthObject>& objects,
                                               const SceneSpec& s, int frame_index,
                                               const SceneGeneratorOptions& o) {
  if (frame_index < 0 || frame_index >= static_cast<int>(s.camera_to_world.size())) {
    return absl::OutOfRangeError(absl::StrCat("scene has no frame ", frame_index));
  }
  const Eigen::Isometry3d world_to_cam = s.camera_to_world[frame_index].inverse();
  std::vector<RenderObject> items;
  RenderObject table;
  table.mesh = &s.table;
  table.pose = world_to_cam;
  table.instance_id = kTableInstance;
  items.push_back(table);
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
  RenderedFrame out;
  out.frame.intrinsics = o.intrinsics;
  out.frame.color = std::move(full.color);
  out.labels = LabelImage(o.intrinsics.width, o.intrinsics.height);
  std::vector<int> visible(s.objects.size() + 1, 0);
  for (size_t p = 0; p < full.instance.size(); ++p) {
    const int inst = full.instance.data[p];
    if (inst >= 1 && inst <= static_cast<int>(s.objects.size())) {
      out.labels.data[p] = s.objects[inst - 1].object_id;
      ++visible[inst];
    }
  }
  for (size_t i = 0; i < s.objects.size(); ++i) {
    // Visible fraction = visible pixels / pixels of the object rendered alone (BOP).
    SP_ASSIGN_OR_RETURN(RenderResult alone, Render({items[i + 1]}, o.intrinsics));
    int all = 0;
    for (int v : alone.instance.data) all += v != 0;
    if (all == 0) continue;  // outside the view: not listed, as in BOP
    GtInstance g;
    g.object_id = s.objects[i].object_id;
    g.pose = items[i + 1].pose;
    g.visib_fract = static_cast<double>(visible[i + 1]) / all;
    out.gt.push_back(g);
  }
  // Sensor: Gaussian noise growing with range squared, quantisation, range limit.
  std::mt19937_64 rng(o.seed * 1000003ull + static_cast<uint64_t>(frame_index) * 7919ull + 17ull);
  std::normal_distribution<float> gauss(0.0f, 1.0f);
  out.frame.depth = std::move(full.depth);
  for (float& z : out.frame.depth.data) {
    if (!(z > 0.0f)) continue;
    if (o.sensor.depth_noise_at_1m > 0) z += static_cast<float>(o.sensor.depth_noise_at_1m) * z * z * gauss(rng);
    if (o.sensor.depth_quantum_m > 0) {
      const double q = o.sensor.depth_quantum_m;
      z = static_cast<float>(std::round(z / q) * q);
    }
    if (z > o.sensor.max_range_m || z <= 0.0f) z = 0.0f;
  }
  return out;
}

}  // namespace scenepose
