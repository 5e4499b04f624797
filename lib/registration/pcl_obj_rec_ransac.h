// PCL 1.13's port of ObjRecRANSAC (pcl::recognition::ObjRecRANSAC) behind our Recognizer
// interface, as a comparison backend (`--recognizer pcl`). Known limits of the port, kept
// as they are: it seeds its sampling from the clock (the request seed is ignored, so runs
// differ), prints progress on stdout, runs on one thread and keeps scene state inside the
// object (calls on one instance are serialised here). Scores of its outputs are computed with
// our perspective acceptance test so both backends report the same quantity.
#pragma once

#include <memory>
#include <mutex>
#include <vector>

#include "absl/status/statusor.h"
#include "registration/acceptance.h"
#include "registration/model_library.h"
#include "registration/recognizer.h"

namespace scenepose {

struct PclObjRecRansacOptions {
  double pair_width_fraction = 0.6;           ///< of each object's diameter (ISRR'15 Sec. 2.1)
  double voxel_m = 0.004;                     ///< PCL's voxel_size, metres, > 0
  double visibility = 0.2;                    ///< PCL's visibility_ threshold, in (0, 1]
  double relative_object_size = 0.05;         ///< PCL's relative_obj_size_, in (0, 1]
  double relative_num_of_illegal_pts = 0.02;  ///< PCL's penalty threshold, in [0, 1]
  double intersection_fraction = 0.03;        ///< PCL's conflict-graph overlap, in [0, 1]
  double max_coplanarity_angle_deg = 3.0;     ///< PCL's coplanar-pair test, degrees
  double success_probability = 0.99;          ///< passed to recognize(), in (0, 1)
  AcceptanceOptions scoring;  ///< our acceptance test, used to score PCL's outputs only

  absl::Status Validate() const;
};

class PclObjRecRansac final : public Recognizer {
 public:
  static absl::StatusOr<std::unique_ptr<PclObjRecRansac>> Create(
      const std::vector<ModelInput>& models, const PclObjRecRansacOptions& options);
  ~PclObjRecRansac() override;

  absl::StatusOr<RecognitionResult> Recognize(const RecognitionScene& scene,
                                              const RecognitionRequest& request) const override;
  std::string name() const override { return "pcl"; }

 private:
  struct Impl;
  explicit PclObjRecRansac(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace scenepose
