// Synthetic cluttered scenes (first cut): objects dropped onto a table without
// interpenetration, seen by a hand-held camera from a few poses, rendered with a simple
// Kinect-like depth noise. Deterministic for a given seed.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "absl/status/statusor.h"
#include "core/frame.h"
#include "core/geometry_types.h"
#include "io/bop_dataset.h"

namespace scenepose {

/// An object the generator can place: a mesh, or (point models) oriented points drawn as
/// splats. `surface` (object frame, metres) is used for footprints and resting heights.
struct SynthObject {
  int id = 0;
  std::string name;
  Mesh mesh;
  OrientedPoints points;  ///< used when mesh has no triangles
  OrientedPoints surface;
};

struct SensorOptions {
  /// Std of Gaussian depth noise at 1 m, metres; grows with the square of range (Kinect).
  double depth_noise_at_1m = 0.0;
  /// Depth quantisation step, metres (0 = none); BOP files quantise to 1 mm anyway.
  double depth_quantum_m = 0.001;
  double max_range_m = 4.0;  ///< farther depth is dropped, metres
};

struct SceneGeneratorOptions {
  int min_objects = 3;        ///< per scene, >= 1
  int max_objects = 5;        ///< per scene, >= min_objects
  bool allow_repeats = true;  ///< several instances of one object per scene
  int frames = 3;             ///< camera poses per scene, >= 1
  Eigen::Vector2d table_size_m{1.0, 0.8};
  /// Objects are placed inside this central part of the table, metres.
  Eigen::Vector2d placement_area_m{0.45, 0.35};
  double footprint_cell_m = 0.004;  ///< occupancy grid of the non-overlap test, metres
  double min_camera_distance_m = 0.7, max_camera_distance_m = 1.0;
  double min_elevation_deg = 40.0, max_elevation_deg = 70.0;
  Intrinsics intrinsics = Intrinsics::Default();
  SensorOptions sensor;
  uint64_t seed = 1;

  absl::Status Validate() const;
};

struct PlacedObject {
  int object_index = 0;  ///< into the object list
  int object_id = 0;
  Eigen::Isometry3d object_to_world = Eigen::Isometry3d::Identity();
};

struct SceneSpec {
  std::vector<PlacedObject> objects;
  Mesh table;  ///< world frame, top face at z = 0, +z up
  std::vector<Eigen::Isometry3d> camera_to_world;
};

struct RenderedFrame {
  Frame frame;
  std::vector<GtInstance> gt;  ///< every placed object in view (visib_fract filled in)
  LabelImage labels;           ///< object id per pixel, 0 = table / background
};

absl::StatusOr<SceneSpec> GenerateScene(const std::vector<SynthObject>& objects,
                                        const SceneGeneratorOptions& options);

/// Renders camera `frame_index` of `scene`. Noise is seeded by options.seed and the index.
absl::StatusOr<RenderedFrame> RenderSceneFrame(const std::vector<SynthObject>& objects,
                                               const SceneSpec& scene, int frame_index,
                                               const SceneGeneratorOptions& options);

}  // namespace scenepose
