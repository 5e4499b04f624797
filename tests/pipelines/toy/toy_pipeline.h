// Pipeline `toy`: the plug-in test's pipeline (tests/pipelines/toy/toy_test.cc). It lives
// outside lib/, and the only line the build adds for it is its entry in a copy of
// lib/pipelines/registry.cc (tests/CMakeLists.txt): what the trainer, the bundle loader,
// Pipeline::Check, the server's vocabulary and the client's checks know of it, they learn
// through its PipelineKind.
//
// What it does is deliberately simple: it places each requested object, unrotated, where the
// centre of the scene's points left after preprocessing (CENTROID: their mean; MEDIAN: their
// per-axis median) lies, less the object's own surface centroid, which it "trains" into the
// bundle. The stage driver does the rest: preprocessing, verification, keep and labels.
#pragma once

#include <map>
#include <string>

#include "core/geometry_types.h"
#include "pipeline/pipeline_kind.h"

namespace scenepose {

enum class ToyCentre { kCentroid, kMedian };

struct ToySettings {
  ToyCentre default_registration = ToyCentre::kCentroid;
  /// Moves every pose this far along the camera's z axis, metres (the train flag's setting).
  double depth_offset_m = 0.0;
  double label_tolerance_m = 0.01;               ///< > 0
  std::string centroids = "toy/centroids.json";  ///< relative to the bundle

  absl::Status Validate() const;
};

absl::StatusOr<ToyCentre> ParseToyCentre(const std::string& name);
std::string ToyCentreName(ToyCentre c);

const PipelineKind* ToyKind();

}  // namespace scenepose
