// Fitting a bundle's score calibration (verification/calibration.h) when it is trained:
// rendered validation frames of the bundle's own objects among unknown clutter (the synth
// presets, a seed of their own), every pipeline of the bundle run on them, each candidate
// labelled correct or wrong by the seeds' criterion (ISRR'15 Eq. 8) against the rendered
// ground truth; the candidate model is fitted on every candidate, the final one on the
// detections the global selection keeps with it.
//
// A pipeline that recognises objects by their appearance (PipelineKind::calibrates_on_decoys)
// also gets frames holding decoys (synth/decoys.h: boxes printed with other objects' pictures,
// cards printed with crops of the object's own) with its objects leaning off the poses its
// views saw: without them its validation candidates can all be correct, and a score fitted on
// those is the prior. Each fit is then checked on held-out frames of seeds of their own, and a
// fit that saw fewer than `min_negatives` wrong candidates of some object is not used: that
// pipeline keeps its raw scores, and the training says so.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json_fwd.hpp>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "model/model_bundle.h"
#include "verification/calibration.h"

namespace scenepose {

struct CalibrationTrainOptions {
  /// Scene presets the validation frames come from (synth/scene_generator.h), each with
  /// `scenes` scenes of `frames` camera poses. The default mixes the hard case (clutter) and
  /// a plain table, so the score means the same on both.
  std::vector<std::string> presets{"clutter", "table"};
  int scenes = 8;        ///< per preset, >= 1
  int frames = 2;        ///< per scene, >= 1
  uint64_t seed = 9173;  ///< of the validation scenes (not a benchmark seed)
  /// Per preset, scenes with decoys for the pipelines that calibrate on them, >= 0; each
  /// holds `decoys_per_scene` of the objects' decoys (in turn: each decoy is in as many
  /// scenes as the next) and the objects lean by up to `decoy_tilt_deg`.
  int decoy_scenes = 16;
  int decoys_per_scene = 8;
  double decoy_tilt_deg = 30.0;
  /// Per preset, held-out scenes (and as many decoy scenes where those are used) of seeds
  /// of their own, never fitted on: the fit's check. 0: no check.
  int holdout_scenes = 4;
  /// A calibration is used only when its fit frames held at least this many wrong
  /// candidates of every object (a score fitted without wrong answers of an object cannot
  /// tell its right answers from its wrong ones); else the pipeline keeps its raw scores.
  int min_negatives = 3;
  /// Render every preset's validation frames through the structured-light Kinect v1 model
  /// (SensorOptions::KinectV1, the clutter preset's), the sensor real frames come from; false:
  /// each preset's own sensor.
  bool kinect_sensor = true;
  /// When set, every validation candidate's features and label are written here (CSV).
  std::string samples_csv;
  /// The candidate model: the robust features, monotone in each, a ridge of 1 on the
  /// standardised weights (collinear features drifted to large opposite weights with 0.01).
  CalibrationOptions fit = RobustFit();
  static CalibrationOptions RobustFit();
  int threads = 2;  ///< >= 1

  absl::Status Validate() const;
};

/// How a calibration's final scores did on frames: its kept detections, their ECE, and
/// precision among those scoring >= 0.5.
struct CalibrationCheck {
  int frames = 0, kept = 0, correct_kept = 0;
  double ece = 0.0;
  int at_half = 0, correct_at_half = 0;  ///< kept detections scoring >= 0.5, and correct ones
};

struct PipelineCalibration {
  /// The manifest's key: the pipeline's name (its ObjRecRANSAC candidates) or
  /// "PIPELINE/RECOGNIZER" (ModelBundle::CalibrationKey).
  std::string pipeline;
  /// False: too few wrong candidates of some object (`raw_because` says which); the pipeline
  /// keeps its raw scores and `calibration` is not to be used.
  bool calibrated = true;
  std::string raw_because;
  ScoreCalibration calibration{LogisticModel(), LogisticModel()};
  int frames = 0, decoy_frames = 0, candidates = 0, correct_candidates = 0, kept = 0,
      correct_kept = 0;
  /// Wrong candidates per object id in the fit frames, every object of the bundle (0 for one
  /// that none was mistaken for).
  std::map<int, int> negatives;
  double ece = 0.0;  ///< of the final scores on the validation frames (in-sample), lower is better
  /// On the held-out frames (frames 0: none were asked for).
  CalibrationCheck holdout;
};

/// Calibrates every pipeline of `bundle` (which must already hold everything but its
/// calibration), each of its recognisers (but PCL's) on its own. `progress` (optional) gets a
/// line per step.
absl::StatusOr<std::vector<PipelineCalibration>> TrainCalibration(
    const std::shared_ptr<const ModelBundle>& bundle,
    const CalibrationTrainOptions& options,
    const std::function<void(const std::string&)>& progress = {});

}  // namespace scenepose
