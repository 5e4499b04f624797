// Synthetic cluttered scenes like the papers' datasets: objects dropped onto a support (and,
// for LN-66, onto each other) without interpenetration, distractor clutter, background
// geometry, a hand-held camera sweep, and a Kinect-like sensor. Deterministic for a seed.
//
// Presets: `table` (the demo: a few objects on a table), `ln66` (links and nodes densely
// packed, touching and stacked, background removed; ISRR'15), `jhuscene` (at least 3 hand
// tools in one of five environments with clutter; ICRA'16), `textured` (at least 4 textured
// objects on a table, some occluded; ICARCV'14), `clutter` (the known objects, dense and
// touching, among at least as many unknown ones on a printed desk by a wall and a shelf,
// seen 0.6-1.2 m away by a structured-light Kinect v1: how real cluttered desks fail).
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/detection.h"
#include "core/frame.h"
#include "core/geometry_types.h"
#include "io/bop_dataset.h"
#include "render/virtual_scan.h"
#include "synth/environments.h"
#include "synth/sensor_model.h"

namespace scenepose {

/// An object the generator can place: a mesh, or (point models) oriented points drawn as
/// splats. `surface` (object frame, metres) is used for footprints and resting heights.
struct SynthObject {
  int id = 0;
  std::string name;
  Mesh mesh;
  OrientedPoints points;  ///< used when mesh has no triangles
  OrientedPoints surface;
  std::vector<Eigen::Isometry3d> symmetries;  ///< carried into models_info.json
  std::optional<Eigen::Vector3d> symmetry_axis;
};

/// The coarse scan of a piece of clutter (unknown objects, decoys, distractors) that gives the
/// placer its footprint and height.
inline constexpr VirtualScanOptions kClutterScan{16, 0.006, 3.0, 1.5};

/// A mesh placed as clutter, with its kClutterScan surface, scanned once for every scene that
/// places it.
struct ClutterMesh {
  Mesh mesh;
  OrientedPoints surface;
};
absl::StatusOr<ClutterMesh> MakeClutterMesh(Mesh mesh);

enum class ScenePreset { kTable, kLn66, kJhuScene, kTextured, kClutter };
absl::StatusOr<ScenePreset> ParseScenePreset(const std::string& name);
std::string PresetName(ScenePreset p);

/// How the camera moves through a scene's frames, inside the environment's azimuth,
/// elevation and distance ranges: `arc` (a hand-held sweep, sweep_deg_per_frame apart, while
/// elevation and distance drift), `orbit` (the whole azimuth span in equal steps at one
/// elevation and distance, a robot head panning) or `random` (each frame anywhere in the
/// ranges, a wrist camera between grasps). Every trajectory adds the hand-held jitter.
enum class CameraTrajectory { kArc, kOrbit, kRandom };
absl::StatusOr<CameraTrajectory> ParseCameraTrajectory(const std::string& name);

struct SceneGeneratorOptions {
  ScenePreset preset = ScenePreset::kTable;
  /// Environment name (see MakeEnvironment); "" = the preset's (jhuscene: chosen by the caller).
  std::string environment;
  int min_objects = 3;        ///< per scene, >= 0 (0 with max 0: an object-free scene)
  int max_objects = 5;        ///< per scene, >= min_objects
  bool allow_repeats = true;  ///< several instances of one object per scene
  /// Clutter that is none of the objects; with `unknown_per_object` this many come on top of
  /// one per placed object.
  int min_distractors = 0, max_distractors = 0;
  /// One unknown object per placed object besides the distractor count (the clutter preset:
  /// at least as many unknown objects as known ones), drawn by MakeUnknownObject from every
  /// kind and from the procedural objects that are not look-alikes of the known ones; half
  /// are placed before the known objects (beneath and among them), half after (on top).
  bool unknown_per_object = false;
  /// Look-alikes of the objects that are none of them (synth/decoys.h), placed as clutter
  /// after the objects: this many of them per scene, drawn without repeats.
  std::vector<ClutterMesh> decoys;
  int decoys_per_scene = 0;
  /// The objects lean up to this much off their resting orientations, degrees, in [0, 90]
  /// (poses between those training views of resting objects see).
  double max_tilt_deg = 0.0;
  /// Drop objects onto whatever lies below them (a height map), so they stack; otherwise
  /// each footprint must be free.
  bool stack = false;
  /// A stacked object must rest on at least this share of its footprint cells, in (0, 1].
  double min_support_fraction = 0.15;
  double footprint_margin_m = 0.004;  ///< gap kept around footprints, metres, >= 0
  double footprint_cell_m = 0.004;    ///< height-map cell, metres, > 0
  /// Placement area as a fraction of the environment's area (smaller packs denser), (0, 1].
  double area_scale = 1.0;
  bool remove_background = false;  ///< keep depth and colour of object pixels only (LN-66)
  int frames = 3;                  ///< camera poses per scene, >= 1
  /// Camera sweep: azimuth advance per frame, degrees, and jitter of the hand-held pose.
  double sweep_deg_per_frame = 25.0;
  double jitter_deg = 4.0;
  CameraTrajectory trajectory = CameraTrajectory::kArc;
  /// Error of the camera pose each frame reports (Frame::camera_to_world), as a robot's
  /// kinematics have: a translation of this RMS length, metres, and a rotation of this RMS
  /// angle, degrees, drawn per frame; the rendering uses the true pose. >= 0.
  double camera_pose_noise_m = 0.0, camera_pose_noise_deg = 0.0;
  Intrinsics intrinsics = Intrinsics::Default();
  SensorOptions sensor;
  uint64_t seed = 1;

  /// The preset's defaults (object counts, stacking, clutter, background, sensor).
  static SceneGeneratorOptions ForPreset(ScenePreset preset);
  absl::Status Validate() const;
};

struct PlacedObject {
  int object_index = 0;  ///< into the object list
  int object_id = 0;
  Eigen::Isometry3d object_to_world = Eigen::Isometry3d::Identity();
};

struct PlacedMesh {
  Mesh mesh;
  Eigen::Isometry3d to_world = Eigen::Isometry3d::Identity();
  bool shiny = false;  ///< loses depth in blobs (SensorOptions::specular_dropout)
  std::string kind;    ///< what it is (clutter.h's kinds, or "primitive")
};

struct SceneSpec {
  Environment environment;
  std::vector<PlacedObject> objects;
  std::vector<PlacedMesh> distractors;
  std::vector<Eigen::Isometry3d> camera_to_world;
};

/// BOP scene_gt_info entry of one instance.
struct GtInfo {
  int px_count_all = 0;    ///< pixels of the object rendered alone
  int px_count_valid = 0;  ///< of those, with a depth measurement
  int px_count_visib = 0;  ///< visible in the scene
  PixelBox bbox_obj, bbox_visib;
};

struct RenderedFrame {
  Frame frame;  ///< camera_to_world: the reported pose (with SceneGeneratorOptions' error)
  Eigen::Isometry3d true_camera_to_world = Eigen::Isometry3d::Identity();
  std::vector<GtInstance> gt;              ///< every placed object in view (visib_fract filled in)
  std::vector<GtInfo> gt_info;             ///< parallel to gt
  std::vector<Image<uint8_t>> mask_visib;  ///< parallel to gt: 255 where visible
  LabelImage labels;                       ///< object id per pixel, 0 = background / clutter
};

absl::StatusOr<SceneSpec> GenerateScene(const std::vector<SynthObject>& objects,
                                        const SceneGeneratorOptions& options);

/// Renders camera `frame_index` of `scene`. Sensor noise is seeded by options.seed and the index.
absl::StatusOr<RenderedFrame> RenderSceneFrame(const std::vector<SynthObject>& objects,
                                               const SceneSpec& scene,
                                               int frame_index,
                                               const SceneGeneratorOptions& options);

/// The 6 orientations that put one of the object's axes straight down (k in [0, 6)).
Eigen::Matrix3d RestingOrientation(int k);
/// Of the 6 axis-down orientations, those an object dropped on a table settles into: its
/// height at most 1.6 x the lowest (a link lies down, it does not stand on its end).
std::vector<int> StableOrientations(const OrientedPoints& surface);

}  // namespace scenepose
