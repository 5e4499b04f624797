// PipelineRequest's validation on its own, so the request decoding path (server/convert.cc)
// can be built without the pipelines (the fuzz target links only that path).
#include <cmath>

#include "absl/strings/str_cat.h"
#include "pipeline/pipeline.h"

namespace scenepose {

absl::Status PipelineRequest::Validate() const {
  if (!(score_threshold >= 0.0 && score_threshold <= 1.0)) {
    return absl::InvalidArgumentError(absl::StrCat("score_threshold ", score_threshold, "; expected [0, 1]"));
  }
  if (max_instances_per_object < 0) return absl::InvalidArgumentError("max_instances_per_object must be >= 0");
  for (const auto& [id, n] : instance_limits) {
    if (n < 0) return absl::InvalidArgumentError(absl::StrCat("instance limit of object ", id, " must be >= 0"));
  }
  if (threads < 1) return absl::InvalidArgumentError("threads must be >= 1");
  if (region_dilation_px < -1 || region_dilation_px > 200) return absl::InvalidArgumentError("region_dilation_px must be -1 (bundle default) or in [0, 200]");
  if (!verification.empty() && verification != "none" && verification != "local" && verification != "global" &&
      verification != "pcl-go" && verification != "pcl-papazov") {
    return absl::InvalidArgumentError("unknown verification '" + verification +
                                      "'; expected none, local, global, pcl-go or pcl-papazov");
  }
  if (support_workspace) {
    if (!std::isfinite(support_workspace->margin_m) || !std::isfinite(support_workspace->max_height_m)) {
      return absl::InvalidArgumentError("support workspace: margin_m and max_height_m must be finite");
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
