// The registration interface: a Recognizer finds instances of known objects in a prepared
// scene. Implementations: ObjRecRansac (ours, Papazov & Burschka ACCV 2010) and
// PclObjRecRansac (PCL 1.13's port, a comparison backend).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/detection.h"
#include "core/geometry_types.h"
#include "core/image.h"
#include "core/intrinsics.h"

namespace scenepose {

class ScratchBudget;

/// What a recognizer sees of one frame. Pointers are borrowed for the call.
struct RecognitionScene {
  const Intrinsics* intrinsics = nullptr;
  /// The full measured depth, metres (0 = none): free space and occlusion are judged here.
  const DepthImage* depth = nullptr;
  /// Per pixel, 1 if its point may be explained by an object (inside the workspace, above
  /// the support plane, in the class region being searched); same size as depth.
  const std::vector<uint8_t>* explainable = nullptr;
  /// Oriented scene points to sample pairs from (downsampled, normals towards the camera).
  const OrientedPoints* points = nullptr;

  absl::Status Validate() const;
};

struct RecognitionRequest {
  std::vector<int> object_ids;  ///< objects to search for; empty = all
  uint64_t seed = 1;            ///< seed of every random choice
  int threads = 1;              ///< threads for this call, >= 1
  /// Pixels explained by earlier detections (GB / GO rounds); may be null.
  const std::vector<uint8_t>* already_explained = nullptr;
  /// Hypothesis verification follows: return the refined hypotheses of every object without
  /// the final conflict filtering across objects (the verifier chooses among them).
  bool keep_overlapping = false;
  /// The scene is the whole frame, not one segmented region: the recogniser's budget of
  /// refinements must then cover every object in view (see ObjRecRansacOptions::
  /// cluster_before_refinement).
  bool whole_scene = false;
  /// Polled while sampling (from any thread); true stops the call with CANCELLED. May be empty.
  std::function<bool()> cancelled;
  /// The request's working-memory budget (core/scratch_budget.h); a recogniser whose tables
  /// grow with the scene reserves them here first. May be null (unlimited). Used from the
  /// calling thread only.
  ScratchBudget* scratch = nullptr;
};

struct RecognitionStats {
  int64_t samples = 0;     ///< scene point pairs drawn
  int64_t hypotheses = 0;  ///< pose hypotheses tested
  int64_t accepted = 0;    ///< hypotheses passing the acceptance test
  int rounds = 0;          ///< GB / GO rounds run, the last one finding nothing new (B: 0)
  /// textured: of `hypotheses` (SORSAC / RANSAC 4-point poses), those spent on clusters that
  /// gave a pose; `accepted` counts those clusters.
  int64_t hypotheses_on_accepted = 0;
  double ms = 0.0;
};

struct RecognitionResult {
  std::vector<Detection> detections;  ///< highest score first
  RecognitionStats stats;
};

class Recognizer {
 public:
  virtual ~Recognizer() = default;
  /// Thread-safe: one recognizer serves every worker.
  virtual absl::StatusOr<RecognitionResult> Recognize(const RecognitionScene& scene,
                                                      const RecognitionRequest& request) const = 0;
  virtual std::string name() const = 0;
  /// The raw score this recogniser gives a candidate of `object_id` at `pose` (object-to-
  /// camera) in `scene`, as Detection::raw_score: what verification's calibration takes of a
  /// pose that came from elsewhere (ground truth, another system). UNIMPLEMENTED where the
  /// score is not a function of the pose alone; INVALID_ARGUMENT for an unknown object.
  virtual absl::StatusOr<double> RawScore(const RecognitionScene& scene,
                                          int object_id,
                                          const Eigen::Isometry3d& pose) const;
};

}  // namespace scenepose
