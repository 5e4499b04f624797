#include "pipelines/baseline/baseline.h"

#include <nlohmann/json.hpp>

#include "core/status_macros.h"
#include "pipeline/settings_kind.h"
#include "pipelines/orr/orr_visitors.h"

namespace scenepose {

absl::StatusOr<PipelineResult> BaselinePipeline::Run(const ModelBundle& bundle,
                                                     const Frame& frame,
                                                     const PipelineRequest& req) const {
  OrrRun run;
  run.pipeline = "baseline";
  run.segmentation = req.segmentation == SegmentationChoice::kDefault ? SegmentationChoice::kNone
                                                                      : req.segmentation;
  SP_ASSIGN_OR_RETURN(run.strategy,
                      StrategyOf(req.registration, RegistrationStrategy::kBatch, run.pipeline));
  return RunOrr(bundle, *backend_, run, frame, req);
}

namespace {

class Kind : public KindWithSettings<OrrSettings> {
 public:
  std::string name() const override { return "baseline"; }
  std::string summary() const override {
    return "ISRR'15 NS+B: ObjRecRANSAC over the scene left after support-plane removal (no "
           "segmentation)";
  }
  std::vector<std::string> registrations() const override { return OrrRegistrations(); }
  std::vector<SegmentationChoice> segmentations() const override {
    return {SegmentationChoice::kNone, SegmentationChoice::kGroundTruth};
  }
  std::vector<TrainFlag> train_flags() const override {
    return {{"--pair-width-fraction", "model_library.pair_width_fraction",
             "ObjRecRANSAC pair width / object diameter (ISRR'15: 0.6)"},
            {"--max-pair-width", "model_library.max_pair_width_m",
             "ObjRecRANSAC: longest pair width, m (0: none, ISRR'15; ICRA'16 uses 0.07 for hand "
             "tools)"}};
  }
  absl::StatusOr<nlohmann::json> Train(const TrainContext& ctx,
                                       const nlohmann::json& j) const override {
    // ObjRecRANSAC builds its pair tables from the objects' surfaces at load; the point-pair
    // models are trained here and stored.
    SP_ASSIGN_OR_RETURN(OrrSettings s, Parse(j));
    return TrainPpfModels(ctx, s.ppf);
  }
  absl::StatusOr<std::shared_ptr<const LoadedPipeline>> Load(
      const nlohmann::json& j,
      const ModelBundle& bundle,
      const LoadedPipelines&,
      const BundleLoadOptions& o) const override {
    SP_ASSIGN_OR_RETURN(OrrSettings s, Parse(WithPrePpfRecognizer(j)));
    SP_ASSIGN_OR_RETURN(std::shared_ptr<const OrrBackend> backend,
                        OrrBackend::Build(bundle, s, o.with_pcl_recognizer));
    return std::shared_ptr<const LoadedPipeline>(
        std::make_shared<BaselinePipeline>(std::move(s), std::move(backend)));
  }
};

}  // namespace

const PipelineKind* BaselineKind() {
  static const Kind kind;
  return &kind;
}

}  // namespace scenepose
