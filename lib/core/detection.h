// What recognition returns for one object instance.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Geometry>

namespace scenepose {

struct PixelBox {
  int x_min = 0, y_min = 0, x_max = -1, y_max = -1;  ///< inclusive; empty when x_max < x_min
  bool empty() const { return x_max < x_min || y_max < y_min; }
};

struct Detection {
  int object_id = 0;
  std::string object_name;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  ///< object-to-camera, metres
  /// Match confidence in [0, 1], higher is better: of the model points the camera could see
  /// at this pose (facing it, in the image, not behind a measured surface), the fraction with
  /// measured depth within the registration tolerance.
  double score = 0.0;
  double fit_error_m = 0.0;       ///< RMS residual of matched points, metres, lower is better
  double visible_fraction = 0.0;  ///< matched model points / all model points, in [0, 1]
  /// Correspondence-based pipelines (textured): matches consistent with the pose, and their
  /// share of the matches of the hypothesis' cluster(s); 0 for the others.
  int inliers = 0;
  double inlier_fraction = 0.0;
  PixelBox box;                   ///< box of the matched pixels
  std::vector<int> pixels;        ///< linear indices of the pixels this detection explains
};

}  // namespace scenepose
