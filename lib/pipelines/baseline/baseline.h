// Pipeline `baseline` (ISRR'15 Table 1 NS+B): no segmenter; ObjRecRANSAC over the points left
// after support-plane removal, or per class region of a ground-truth label image (GS rows),
// with strategy B, GB or GO. Its settings (OrrSettings) are the preprocessing and
// registration that `midlevel` shares.
#pragma once

#include <memory>

#include "pipeline/pipeline_kind.h"
#include "pipelines/orr/orr.h"

namespace scenepose {

const PipelineKind* BaselineKind();

class BaselinePipeline : public OrrPipeline {
 public:
  BaselinePipeline(OrrSettings settings, std::shared_ptr<const OrrBackend> backend)
      : OrrPipeline(std::move(backend)), settings_(std::move(settings)) {}
  absl::StatusOr<PipelineResult> Run(const ModelBundle& bundle,
                                     const Frame& frame,
                                     const PipelineRequest& request) const override;
  const PipelineKind& kind() const override { return *BaselineKind(); }
  const OrrSettings& settings() const { return settings_; }

 private:
  OrrSettings settings_;
};

}  // namespace scenepose
