// Background geometry for synthetic scenes: the support the objects rest on and the
// surroundings the camera also sees (ICRA'16's five JHUScene environments plus a plain table),
// with where objects may be placed and where a hand-held camera may stand.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry_types.h"

namespace scenepose {

struct Environment {
  std::string name;
  Mesh background;  ///< world frame, +z up, support top at z = 0
  /// Objects are placed with their footprint inside [min, max] (world x, y), metres.
  Eigen::Vector2d area_min{-0.2, -0.15}, area_max{0.2, 0.15};
  /// Nothing may rise above this (shelf boards, box rims matter), metres; <= 0 = no limit.
  double max_height_m = 0.0;
  /// Camera placement: azimuth (deg, 0 = +x, around +z) and elevation ranges, distance.
  double azimuth_centre_deg = 0.0, azimuth_span_deg = 360.0;
  double min_elevation_deg = 35.0, max_elevation_deg = 70.0;
  double min_distance_m = 0.7, max_distance_m = 1.0;
};

/// "table", "office_desk", "lab_table", "robot_platform", "inside_box", "shelf" or
/// "cluttered_desk" (the clutter preset, synth/clutter.h).
/// Colours vary with `seed`.
absl::StatusOr<Environment> MakeEnvironment(const std::string& name, uint64_t seed);
/// The five JHUScene environments, in order.
const std::vector<std::string>& JhuSceneEnvironments();

/// A random distractor (box, cylinder, sphere or mug-like pair) that is none of the objects,
/// centred at its bounding box, metres.
Mesh MakeDistractor(uint64_t seed);

}  // namespace scenepose
