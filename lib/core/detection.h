// What recognition returns for one object instance.
#pragma once

#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

namespace scenepose {

struct PixelBox {
  int x_min = 0, y_min = 0, x_max = -1, y_max = -1;  ///< inclusive; empty when x_max < x_min
  bool empty() const { return x_max < x_min || y_max < y_min; }
};

struct Detection {
  int object_id = 0;
  std::string object_name;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  ///< object-to-camera, metres
  /// Object-to-world (Frame::camera_to_world * pose) when the frame carried its camera's pose.
  std::optional<Eigen::Isometry3d> pose_in_world;
  /// After verification (lib/verification): the estimated probability that the detection is
  /// correct by the seeds' criterion, calibrated per bundle and pipeline, in [0, 1]. Without
  /// verification or without a calibrated bundle: the raw score.
  double score = 0.0;
  /// The recogniser's own score, in [0, 1], higher is better: ObjRecRANSAC's (and the ppf
  /// recogniser's view-dependent re-score) share of the model points the camera could see at
  /// this pose (facing it, in the image, not behind a measured surface) with measured depth
  /// within the tolerance; textured: see its pipeline.
  double raw_score = 0.0;
  double fit_error_m = 0.0;       ///< RMS residual of matched points, metres, lower is better
  double visible_fraction = 0.0;  ///< matched model points / all model points, in [0, 1]
  /// Correspondence-based pipelines (textured): matches consistent with the pose, and their
  /// share of the matches of the hypothesis' cluster(s); the ppf recogniser: its cluster's
  /// votes (inlier_fraction 0); 0 for the others.
  int inliers = 0;
  double inlier_fraction = 0.0;
  PixelBox box;             ///< box of the matched pixels
  std::vector<int> pixels;  ///< linear indices of the pixels this detection explains
  /// The calibrator's inputs (verification/calibration.h FeatureNames()), empty when the
  /// detection was not verified.
  std::vector<double> verification_features;
  /// The recogniser that proposed it ("orr", "pcl", "ppf"; empty for the textured
  /// pipeline): its calibration scores it.
  std::string recognizer;
  /// On a tracking stream (pipeline/tracking.h): the track this detection continues, the
  /// same across frames for one object instance, > 0; 0 when not tracked.
  uint64_t track_id = 0;
};

}  // namespace scenepose
