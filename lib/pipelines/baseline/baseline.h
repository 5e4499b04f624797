// Pipeline `baseline` (ISRR'15 Table 1 NS+B): no segmenter; ObjRecRANSAC over the points left
// after support-plane removal, or per class region of a ground-truth label image (GS rows),
// with strategy B, GB or GO. Its settings (OrrSettings) are the preprocessing and
// registration that `midlevel` shares.
#pragma once

#include <memory>

#include "pipeline/orr_stages.h"
#include "pipeline/registry.h"

namespace scenepose {

class BaselinePipeline : public LoadedPipeline {
 public:
  BaselinePipeline(OrrSettings settings, std::shared_ptr<const OrrBackend> backend)
      : settings_(std::move(settings)), backend_(std::move(backend)) {}
  absl::StatusOr<PipelineResult> Run(const ModelBundle& bundle,
                                     const Frame& frame,
                                     const PipelineRequest& request) const override;
  std::vector<RecognizerChoice> recognizers() const override { return backend_->Available(); }
  RunTail tail() const override { return OrrTail(backend_->settings()); }
  const OrrSettings& settings() const { return settings_; }
  const std::shared_ptr<const OrrBackend>& backend() const { return backend_; }

 private:
  OrrSettings settings_;
  std::shared_ptr<const OrrBackend> backend_;
};

const PipelineKind* BaselineKind();

}  // namespace scenepose
