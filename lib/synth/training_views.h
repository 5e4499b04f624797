// Training views on a virtual turntable (the JHUIT-50 protocol the ISRR'15 / ICRA'16 learned
// stages train on): each object resting on a small table, seen from elevations 30, 45 and
// 60 degrees all around, plus random viewpoints; and object-free background views of the
// environments, so every learned pipeline has a background class.
#pragma once

#include <vector>

#include "absl/status/statusor.h"
#include "synth/scene_generator.h"

namespace scenepose {

struct TrainingViewOptions {
  std::vector<double> elevations_deg{30.0, 45.0, 60.0};  ///< turntable rings (JHUIT-50)
  int azimuths = 12;                                     ///< views per ring, >= 1
  int random_views = 12;  ///< extra views from random directions, >= 0
  double min_random_elevation_deg = 15.0, max_random_elevation_deg = 75.0;
  double distance_m = 0.8;    ///< camera distance from the object centre, metres
  int background_views = 12;  ///< per environment, >= 0
  /// Background views hold unknown objects of every kind (cables, mugs, boxes, whole objects
  /// of other sets, as in the clutter preset), this many per view: a learned background class
  /// must have seen unknown things to call them background. 0: the environment's own props
  /// and a few primitives only (the earlier views). >= 0.
  int background_unknown_objects = 6;
  /// false: the object rests as modelled (z up), the JHUIT-50 turntable. true: the whole set
  /// of rings and random views once per stable resting orientation (every face a dropped
  /// object can show; the textured pipeline's models need the faces the scenes show).
  bool all_resting_orientations = false;
  /// "turntable" (above) or "sensor": for a partial scan recorded by a sensor at the origin
  /// looking along +z (y down), e.g. a model cut from a Kinect frame: no table, the camera on
  /// rings of cone_deg / 3, 2 cone_deg / 3 and cone_deg around the recording direction (not
  /// on it), `azimuths` per ring, at the recording distance, so the object is seen only from
  /// sides the scan covers.
  std::string viewpoints = "turntable";
  double cone_deg = 24.0;  ///< "sensor": largest angle from the recording direction, (0, 80]
  Intrinsics intrinsics = Intrinsics::Default();
  SensorOptions sensor;
  uint64_t seed = 1;

  absl::Status Validate() const;
};

/// The views of one object: frame k has the object (id `object.id`) in gt[0] when visible.
/// With all_resting_orientations, the views of each stable orientation follow each other.
absl::StatusOr<std::vector<RenderedFrame>> RenderTrainingViews(const SynthObject& object,
                                                               const TrainingViewOptions& options);

/// Object-free views of environment `name` (with its clutter), all ground truth empty.
/// `known` are the objects being trained: no unknown object is one of them or looks like one.
absl::StatusOr<std::vector<RenderedFrame>> RenderBackgroundViews(
    const std::string& environment,
    const TrainingViewOptions& options,
    const std::vector<SynthObject>& known = {});

}  // namespace scenepose
