// Stages every pipeline shares after its own: hypothesis verification with the calibrated
// score, the request's score threshold and instance limits, and the label image of the
// detections. A pipeline calls them in this order (pipelines/*/ show how).
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/detection.h"
#include "core/frame.h"
#include "pipeline/pipeline.h"

namespace scenepose {

/// The request's verification, or the bundle's default.
absl::StatusOr<VerificationMode> VerificationModeOf(const ModelBundle& bundle,
                                                    const PipelineRequest& request);

/// Hypothesis verification of `pipeline`'s candidates (every pipeline, the same way):
/// `explainable` = the pixels objects could explain. Fills out->verification, candidates,
/// verdicts, contradicted, calibrated and the "verify" timing.
absl::Status VerifyStage(const ModelBundle& bundle,
                         const std::string& pipeline,
                         VerificationMode mode,
                         const Frame& frame,
                         std::vector<uint8_t> explainable,
                         const PipelineRequest& request,
                         std::vector<Detection>* detections,
                         PipelineResult* out);

/// The detections a request keeps (highest score first): above its score threshold, at most
/// its instance limit per object, with the bundle's object names.
std::vector<Detection> KeepDetections(std::vector<Detection> detections,
                                      const PipelineRequest& request,
                                      const ModelBundle& bundle);

/// Where the label image of a run comes from.
enum class LabelSource {
  kDetections,    ///< rendered from the kept detections (LabelsFromDetections)
  kSegmentation,  ///< the segmenter's, already in out->labels (dropped unless asked for)
};

/// After verification: out->detections = the ones the request keeps, and when it asks for
/// labels, the label image (`source`; from the detections with tail.label_tolerance_m).
absl::Status KeepStage(const ModelBundle& bundle,
                       const Frame& frame,
                       const PipelineRequest& request,
                       const RunTail& tail,
                       LabelSource source,
                       std::vector<Detection> verified,
                       PipelineResult* out);

/// The end of every run: VerifyStage, then KeepStage.
absl::Status FinishStages(const ModelBundle& bundle,
                          const std::string& pipeline,
                          VerificationMode mode,
                          const Frame& frame,
                          std::vector<uint8_t> explainable,
                          const PipelineRequest& request,
                          const RunTail& tail,
                          LabelSource source,
                          std::vector<Detection> candidates,
                          PipelineResult* out);

/// Pixels where a detection's model, rendered at its pose, lies within `tolerance_m` of the
/// measured depth get the detection's object id (higher-scored detections first).
absl::StatusOr<LabelImage> LabelsFromDetections(const ModelBundle& bundle,
                                                const std::vector<Detection>& detections,
                                                const Intrinsics& k,
                                                const DepthImage& depth,
                                                double tolerance_m);

/// Box dilation of a w x h mask by r pixels (2-D prefix sums: O(pixels) for any r).
std::vector<uint8_t> DilateMask(const std::vector<uint8_t>& mask, int w, int h, int r);

/// CANCELLED ("stopped WHERE") when the request's cancellation check says so.
absl::Status CheckCancelled(const PipelineRequest& request, const char* where);

}  // namespace scenepose
