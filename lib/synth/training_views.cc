#include "synth/training_views.h"

#include <cmath>
#include <random>

#include "core/status_macros.h"
#include "render/virtual_scan.h"

namespace scenepose {
namespace {

Eigen::Isometry3d Camera(double az_deg, double el_deg, double dist, const Eigen::Vector3d& target) {
  const double az = az_deg * M_PI / 180, el = el_deg * M_PI / 180;
  const Eigen::Vector3d eye =
      target + dist * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az),
                                      std::sin(el));
  return LookAt(eye, target, Eigen::Vector3d::UnitZ());
}

// Views of a sensor-frame scan from around its recording direction (no table).
absl::StatusOr<std::vector<RenderedFrame>> RenderSensorConeViews(const SynthObject& object,
                                                                 const TrainingViewOptions& o) {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const auto& p : object.surface.points) centre += p.cast<double>();
  centre /= static_cast<double>(object.surface.size());
  const double dist = centre.norm();
  if (!(dist > 0.2))
    return absl::InvalidArgumentError(
        "views: sensor viewpoints need a model recorded > 0.2 m from its sensor");
  const Eigen::Vector3d axis = -centre / dist;  // from the object towards the sensor
  const Eigen::Vector3d side = axis.cross(Eigen::Vector3d::UnitY()).normalized();
  SceneGeneratorOptions so;
  so.intrinsics = o.intrinsics;
  so.sensor = o.sensor;
  so.seed = o.seed * 131 + static_cast<uint64_t>(object.id);
  SceneSpec s;
  s.environment.name = "none";
  s.objects.push_back({0, object.id, Eigen::Isometry3d::Identity()});
  for (int ring = 1; ring <= 3; ++ring) {
    const double tilt = o.cone_deg * ring / 3.0 * M_PI / 180.0;
    for (int a = 0; a < o.azimuths; ++a) {
      const double az = 2.0 * M_PI * a / o.azimuths;
      const Eigen::Vector3d dir =
          Eigen::AngleAxisd(az, axis) * (Eigen::AngleAxisd(tilt, side) * axis);
      s.camera_to_world.push_back(LookAt(centre + dist * dir, centre, -Eigen::Vector3d::UnitY()));
    }
  }
  so.frames = static_cast<int>(s.camera_to_world.size());
  std::vector<RenderedFrame> out;
  const std::vector<SynthObject> one{object};
  for (int f = 0; f < so.frames; ++f) {
    SP_ASSIGN_OR_RETURN(RenderedFrame rf, RenderSceneFrame(one, s, f, so));
    out.push_back(std::move(rf));
  }
  return out;
}

}  // namespace

absl::Status TrainingViewOptions::Validate() const {
  if (azimuths < 1 || random_views < 0 || background_views < 0 || background_unknown_objects < 0)
    return absl::InvalidArgumentError(
        "views: azimuths >= 1; random views, background views and their unknown objects >= 0");
  if (!(distance_m > 0.2)) return absl::InvalidArgumentError("views: distance_m must be > 0.2");
  if (viewpoints != "turntable" && viewpoints != "sensor") {
    return absl::InvalidArgumentError("views: viewpoints '" + viewpoints +
                                      "'; expected turntable or sensor");
  }
  if (!(cone_deg > 0 && cone_deg <= 80))
    return absl::InvalidArgumentError("views: cone_deg must be in (0, 80]");
  for (double e : elevations_deg)
    if (!(e > 0 && e < 90))
      return absl::InvalidArgumentError("views: elevations must be in (0, 90) degrees");
  SP_RETURN_IF_ERROR(sensor.Validate());
  return intrinsics.Validate();
}

absl::StatusOr<std::vector<RenderedFrame>> RenderTrainingViews(const SynthObject& object,
                                                               const TrainingViewOptions& o) {
  SP_RETURN_IF_ERROR(o.Validate());
  if (object.surface.empty())
    return absl::InvalidArgumentError("views: object has no surface points");
  if (o.viewpoints == "sensor") return RenderSensorConeViews(object, o);
  std::vector<int> orientations{0};
  if (o.all_resting_orientations) orientations = StableOrientations(object.surface);
  std::vector<RenderedFrame> out;
  const std::vector<SynthObject> one{object};
  for (int k : orientations) {
    SceneGeneratorOptions so;
    so.intrinsics = o.intrinsics;
    so.sensor = o.sensor;
    so.seed =
        o.seed * 131 + static_cast<uint64_t>(object.id) + 1000003ull * static_cast<uint64_t>(k);
    SceneSpec s;
    SP_ASSIGN_OR_RETURN(s.environment, MakeEnvironment("table", so.seed));
    // The object rests on the turntable in orientation k (k = 0: as modelled, z up), centred.
    const Eigen::Matrix3d R = RestingOrientation(k);
    double zmin = 1e9;
    for (const auto& p : object.surface.points) zmin = std::min(zmin, (R * p.cast<double>()).z());
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = R;
    T.translation().z() = -zmin;
    s.objects.push_back({0, object.id, T});
    const Eigen::Vector3d target(0, 0, -zmin);
    for (double el : o.elevations_deg)
      for (int a = 0; a < o.azimuths; ++a)
        s.camera_to_world.push_back(Camera(360.0 * a / o.azimuths, el, o.distance_m, target));
    std::mt19937_64 rng(so.seed);
    std::uniform_real_distribution<double> uni(0.0, 1.0);
    for (int r = 0; r < o.random_views; ++r) {
      const double el = o.min_random_elevation_deg +
                        (o.max_random_elevation_deg - o.min_random_elevation_deg) * uni(rng);
      s.camera_to_world.push_back(
          Camera(360.0 * uni(rng), el, o.distance_m * (0.85 + 0.3 * uni(rng)), target));
    }
    so.frames = static_cast<int>(s.camera_to_world.size());
    for (int f = 0; f < so.frames; ++f) {
      SP_ASSIGN_OR_RETURN(RenderedFrame rf, RenderSceneFrame(one, s, f, so));
      out.push_back(std::move(rf));
    }
  }
  return out;
}

absl::StatusOr<std::vector<RenderedFrame>> RenderBackgroundViews(
    const std::string& environment,
    const TrainingViewOptions& o,
    const std::vector<SynthObject>& known) {
  SP_RETURN_IF_ERROR(o.Validate());
  SceneGeneratorOptions so = SceneGeneratorOptions::ForPreset(ScenePreset::kJhuScene);
  so.environment = environment;
  so.min_objects = so.max_objects = 0;
  so.frames = std::max(1, o.background_views);
  so.sweep_deg_per_frame = 120.0 / so.frames;
  so.intrinsics = o.intrinsics;
  so.sensor = o.sensor;
  uint64_t h = 1469598103934665603ull;  // FNV-1a: the same seed on every platform
  for (char c : environment) h = (h ^ static_cast<uint8_t>(c)) * 1099511628211ull;
  so.seed = o.seed * 7 + h % 100000;
  if (o.background_unknown_objects > 0) {
    so.unknown_per_object = true;  // with no known object placed: the distractor count alone
    so.min_distractors = so.max_distractors = o.background_unknown_objects;
    so.stack = true;
    so.footprint_margin_m = 0.0;
  }
  // The known objects are passed so that none of them, nor a look-alike, is drawn as unknown.
  SP_ASSIGN_OR_RETURN(SceneSpec s, GenerateScene(known, so));
  std::vector<RenderedFrame> out;
  for (int f = 0; f < o.background_views; ++f) {
    SP_ASSIGN_OR_RETURN(RenderedFrame rf, RenderSceneFrame(known, s, f, so));
    out.push_back(std::move(rf));
  }
  return out;
}

}  // namespace scenepose
