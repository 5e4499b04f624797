// Pipeline `hierarchical` (ICRA'16, Li, Bohren, Carlson, Hager): per-environment foreground /
// background SVMs on a shallow region hierarchy with LAB-pooled features, multi-class SVMs on
// a deep hierarchy of the foreground with LAB, SIFT and FPFH pooling
// (lib/segmentation/hierarchical.h), then ObjRecRANSAC per class (pair length 0.07 m) and the
// non-maximum suppression of Eq. 6 (nms.h); verification and the calibrated score after it as
// in every pipeline.
#pragma once

#include <memory>
#include <string>

#include "pipeline/pipeline_kind.h"
#include "pipelines/hierarchical/nms.h"
#include "pipelines/orr/orr.h"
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

/// Both stages of the segmentation in one environment, as the stage driver runs them. With
/// `foreground_only` it hands on the first stage's foreground instead of the object labels
/// (Table III's "foreground seg + ORR"; the object stage still runs and counts).
class HierarchicalSegmenter final : public SegmentStage {
 public:
  HierarchicalSegmenter(const HierarchicalModel& model,
                        std::string environment,
                        bool foreground_only)
      : model_(model), environment_(std::move(environment)), foreground_only_(foreground_only) {}
  absl::StatusOr<Segmentation> Segment(const Frame& frame,
                                       const PreparedScene& scene,
                                       int threads,
                                       ScratchBudget* budget) const override;

 private:
  const HierarchicalModel& model_;
  std::string environment_;
  bool foreground_only_;
};

/// The non-maximum suppression of Eq. 6 on the registration's candidates.
class NmsRefine final : public RefineStage {
 public:
  NmsRefine(const ModelBundle& bundle, NmsOptions options)
      : bundle_(bundle), options_(std::move(options)) {}
  absl::Status Refine(const Frame& frame,
                      const PreparedScene& scene,
                      const LabelImage* regions,
                      std::vector<Detection>* candidates,
                      std::vector<StageTime>* timings) const override;

 private:
  const ModelBundle& bundle_;
  NmsOptions options_;
};

const PipelineKind* HierarchicalKind();

class HierarchicalPipeline : public OrrPipeline {
 public:
  HierarchicalPipeline(HierarchicalSettings settings,
                       HierarchicalModel model,
                       std::shared_ptr<const OrrBackend> backend)
      : OrrPipeline(std::move(backend)), settings_(std::move(settings)), model_(std::move(model)) {}
  absl::StatusOr<PipelineResult> Run(const ModelBundle& bundle,
                                     const Frame& frame,
                                     const PipelineRequest& request) const override;
  const PipelineKind& kind() const override { return *HierarchicalKind(); }
  SegmentationChoice default_segmentation() const override {
    return SegmentationChoice::kPredicted;
  }
  const HierarchicalSettings& settings() const { return settings_; }
  const HierarchicalModel& model() const { return model_; }

 private:
  HierarchicalSettings settings_;
  HierarchicalModel model_;
};

}  // namespace scenepose
