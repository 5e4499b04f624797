// Pipeline `midlevel` (ISRR'15 in full): CSHOT codes pooled over LAB colour regions on
// integral images, a linear SVM labels sliding windows (lib/segmentation/midlevel.h), then
// the baseline's ObjRecRANSAC per predicted class region with B, GB or GO. It shares the
// `baseline` pipeline's preprocessing and registration (its settings and recognisers).
#pragma once

#include <memory>
#include <string>

#include "pipeline/pipeline_kind.h"
#include "pipelines/orr/orr.h"
#include "segmentation/midlevel.h"

namespace scenepose {

struct MidlevelSettings {
  MidlevelOptions segmentation;
  /// Strategy when the request names none: B, GB or GO (ISRR'15 Sec. 3.2).
  RegistrationStrategy default_registration = RegistrationStrategy::kGreedyOne;
  /// Each class region is grown by this many pixels (within the explainable pixels) before
  /// registration, so that a part's border that windows gave to its neighbour still reaches
  /// its own class. 0 = the paper (registration on exactly the points labelled c). [0, 200].
  int region_dilation_px = 0;
  /// The recogniser per class region when the request names none (the baseline's models):
  /// orr (ISRR'15's), ppf or union. A manifest without the key (written before ppf) keeps orr.
  RecognizerChoice recognizer = RecognizerChoice::kOrr;
  std::string color_codebook = "midlevel/codebook_color.bin";  ///< relative to the bundle
  std::string shape_codebook = "midlevel/codebook_shape.bin";  ///< relative to the bundle
  std::string svm = "midlevel/svm.bin";                        ///< relative to the bundle

  absl::Status Validate() const;
};

/// The sliding-window segmentation as the stage driver runs it.
class MidlevelSegmenter final : public SegmentStage {
 public:
  explicit MidlevelSegmenter(const MidlevelModel& model) : model_(model) {}
  absl::StatusOr<Segmentation> Segment(const Frame& frame,
                                       const PreparedScene& scene,
                                       int threads,
                                       ScratchBudget* budget) const override;

 private:
  const MidlevelModel& model_;
};

const PipelineKind* MidlevelKind();

class MidlevelPipeline : public OrrPipeline {
 public:
  MidlevelPipeline(MidlevelSettings settings,
                   MidlevelModel model,
                   std::shared_ptr<const OrrBackend> backend)
      : OrrPipeline(std::move(backend)), settings_(std::move(settings)), model_(std::move(model)) {}
  absl::StatusOr<PipelineResult> Run(const ModelBundle& bundle,
                                     const Frame& frame,
                                     const PipelineRequest& request) const override;
  const PipelineKind& kind() const override { return *MidlevelKind(); }
  SegmentationChoice default_segmentation() const override {
    return SegmentationChoice::kPredicted;
  }
  const MidlevelSettings& settings() const { return settings_; }
  const MidlevelModel& model() const { return model_; }

 private:
  MidlevelSettings settings_;
  MidlevelModel model_;
};

}  // namespace scenepose
