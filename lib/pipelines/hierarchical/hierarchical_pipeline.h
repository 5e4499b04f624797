// Pipeline `hierarchical` (ICRA'16, Li, Bohren, Carlson, Hager): per-environment foreground /
// background SVMs on a shallow region hierarchy with LAB-pooled features, multi-class SVMs on
// a deep hierarchy of the foreground with LAB, SIFT and FPFH pooling
// (lib/segmentation/hierarchical.h), then ObjRecRANSAC per class (pair length 0.07 m) and the
// non-maximum suppression of Eq. 6 (nms.h); verification and the calibrated score after it as
// in every pipeline.
#pragma once

#include <memory>
#include <string>

#include "pipeline/orr_stages.h"
#include "pipeline/registry.h"
#include "pipelines/hierarchical/nms.h"
#include "segmentation/hierarchical.h"

namespace scenepose {

struct HierarchicalSettings {
  HierarchicalOptions segmentation;
  /// Its own preprocessing and ObjRecRANSAC: pair length 0.07 m for every object (ICRA'16
  /// Sec. VI): pair_width_fraction 1 and max_pair_width_m 0.07.
  OrrSettings registration = DefaultRegistration();
  NmsOptions nms;
  /// Strategy when the request names none: B (ICRA'16 runs ObjRecRANSAC once per class), GB
  /// or GO.
  RegistrationStrategy default_registration = RegistrationStrategy::kBatch;
  /// The environment when the request names none; "" = the one whose background colours the
  /// frame matches best.
  std::string default_environment;
  std::string files = "hierarchical";  ///< folder of the trained artefacts, relative to the bundle

  static OrrSettings DefaultRegistration();
  absl::Status Validate() const;
};

class HierarchicalPipeline : public LoadedPipeline {
 public:
  HierarchicalPipeline(HierarchicalSettings settings,
                       HierarchicalModel model,
                       RegistrationStrategy strategy,
                       std::shared_ptr<const OrrBackend> backend)
      : settings_(std::move(settings)),
        model_(std::move(model)),
        strategy_(strategy),
        backend_(std::move(backend)) {}
  absl::StatusOr<PipelineResult> Run(const ModelBundle& bundle,
                                     const Frame& frame,
                                     const PipelineRequest& request) const override;
  std::vector<RecognizerChoice> recognizers() const override { return backend_->Available(); }
  RunTail tail() const override { return OrrTail(backend_->settings()); }
  SegmentationChoice default_segmentation() const override {
    return SegmentationChoice::kPredicted;
  }
  const HierarchicalSettings& settings() const { return settings_; }
  const HierarchicalModel& model() const { return model_; }

 private:
  HierarchicalSettings settings_;
  HierarchicalModel model_;
  RegistrationStrategy strategy_;
  std::shared_ptr<const OrrBackend> backend_;
};

const PipelineKind* HierarchicalKind();

}  // namespace scenepose
