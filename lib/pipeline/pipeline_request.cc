// PipelineRequest's validation on its own, so the request decoding path
// (proto/wire/pipeline_codec.cc) can be built without the pipelines (the fuzz target links only
// that path).
#include <cmath>

#include "absl/strings/str_cat.h"
#include "pipeline/pipeline.h"

namespace scenepose {

absl::StatusOr<SegmentationChoice> ParseSegmentation(const std::string& name) {
  if (name.empty()) return SegmentationChoice::kDefault;
  if (name == "none") return SegmentationChoice::kNone;
  if (name == "groundtruth") return SegmentationChoice::kGroundTruth;
  if (name == "predicted") return SegmentationChoice::kPredicted;
  if (name == "foreground") return SegmentationChoice::kForeground;
  return absl::InvalidArgumentError("unknown segmentation '" + name +
                                    "'; expected none, groundtruth or predicted");
}

std::string SegmentationName(SegmentationChoice s) {
  switch (s) {
    case SegmentationChoice::kNone:
      return "none";
    case SegmentationChoice::kGroundTruth:
      return "groundtruth";
    case SegmentationChoice::kPredicted:
      return "predicted";
    case SegmentationChoice::kForeground:
      return "foreground";
    case SegmentationChoice::kDefault:
      break;
  }
  return "";
}

absl::StatusOr<RecognizerChoice> ParseRecognizer(const std::string& name) {
  if (name.empty()) return RecognizerChoice::kDefault;
  if (name == "orr") return RecognizerChoice::kOrr;
  if (name == "pcl") return RecognizerChoice::kPcl;
  if (name == "ppf") return RecognizerChoice::kPpf;
  if (name == "union") return RecognizerChoice::kUnion;
  return absl::InvalidArgumentError(
      "unknown recognizer '" + name +
      "'; expected orr (ObjRecRANSAC, ours), pcl (PCL 1.13's port), ppf (point-pair "
      "features) or union (orr and ppf)");
}

std::string RecognizerName(RecognizerChoice r) {
  switch (r) {
    case RecognizerChoice::kOrr:
      return "orr";
    case RecognizerChoice::kPcl:
      return "pcl";
    case RecognizerChoice::kPpf:
      return "ppf";
    case RecognizerChoice::kUnion:
      return "union";
    case RecognizerChoice::kDefault:
      break;
  }
  return "";
}

absl::Status PipelineRequest::Validate() const {
  if (!(score_threshold >= 0.0 && score_threshold <= 1.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("score_threshold ", score_threshold, "; expected [0, 1]"));
  }
  if (max_instances_per_object < 0)
    return absl::InvalidArgumentError("max_instances_per_object must be >= 0");
  for (const auto& [id, n] : instance_limits) {
    if (n < 0)
      return absl::InvalidArgumentError(
          absl::StrCat("instance limit of object ", id, " must be >= 0"));
  }
  if (threads < 1) return absl::InvalidArgumentError("threads must be >= 1");
  if (given_poses != nullptr) {
    for (const Detection& d : *given_poses) {
      const Eigen::Matrix3d R = d.pose.linear();
      // BOP's ground truth holds rotations to 8 digits and some are off by 1e-3 (LM-O's driller).
      if (!d.pose.matrix().allFinite() ||
          (R * R.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-2 ||
          R.determinant() < 0.0) {
        return absl::InvalidArgumentError(
            absl::StrCat("given pose of object ", d.object_id,
                         " is not a rotation and translation (finite, orthonormal, det 1)"));
      }
    }
  }
  if (region_dilation_px < -1 || region_dilation_px > 200)
    return absl::InvalidArgumentError(
        "region_dilation_px must be -1 (bundle default) or in [0, 200]");
  if (support_workspace) {
    if (!std::isfinite(support_workspace->margin_m) ||
        !std::isfinite(support_workspace->max_height_m)) {
      return absl::InvalidArgumentError(
          "support workspace: margin_m and max_height_m must be finite");
    }
    if (auto s = support_workspace->Validate(); !s.ok()) return s;
  }
  if (workspace) {
    if (!workspace->min.allFinite() || !workspace->max.allFinite() ||
        !(workspace->min.array() < workspace->max.array()).all()) {
      return absl::InvalidArgumentError("workspace: min must be below max on every axis (metres)");
    }
  }
  return absl::OkStatus();
}

}  // namespace scenepose
