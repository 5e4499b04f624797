// Pipeline `textured` (ICARCV'14): SIFT matched to 3-D keypoint models, mean shift over the
// matches, SORSAC per cluster (lib/textured). No segmenter and no ObjRecRANSAC.
#pragma once

#include <string>

#include "pipeline/pipeline_kind.h"
#include "textured/textured.h"

namespace scenepose {

struct TexturedSettings {
  TexturedOptions options;
  /// Pose estimation per cluster when the request names none: SORSAC (Alg. 1) or RANSAC (the
  /// paper's comparison: uniform samples, same inlier test and budget).
  PoseSampler default_registration = PoseSampler::kSorsac;
  std::string features = "textured/features.bin";  ///< relative to the bundle
  /// Pixels whose measured depth is within this of a detection's rendered surface are
  /// labelled with its object id, metres, > 0.
  double label_tolerance_m = 0.01;

  absl::Status Validate() const;
};

/// "SORSAC" or "RANSAC"; INVALID_ARGUMENT otherwise.
absl::StatusOr<PoseSampler> ParsePoseSampler(const std::string& name);
std::string PoseSamplerName(PoseSampler s);

const PipelineKind* TexturedKind();

class TexturedPipeline : public LoadedPipeline {
 public:
  TexturedPipeline(TexturedSettings settings, TexturedModel model, PoseSampler default_sampler)
      : settings_(std::move(settings)),
        model_(std::move(model)),
        default_sampler_(default_sampler) {}
  absl::StatusOr<PipelineResult> Run(const ModelBundle& bundle,
                                     const Frame& frame,
                                     const PipelineRequest& request) const override;
  const PipelineKind& kind() const override { return *TexturedKind(); }
  /// No preprocessing of the driver's: RunTextured finds its own support plane.
  StageSettings stages() const override {
    return {std::nullopt, {settings_.label_tolerance_m, settings_.options.plane}};
  }
  const TexturedSettings& settings() const { return settings_; }
  const TexturedModel& model() const { return model_; }

  /// Working memory per pixel (grey image, SIFT's Gaussian and DoG pyramids of floats, the
  /// support plane's cloud), bytes. Measured: about 520 MB for a 1920 x 1080 frame (250 B / px).
  static constexpr size_t kTexturedBytesPerPixel = 256;

 private:
  TexturedSettings settings_;
  TexturedModel model_;
  PoseSampler default_sampler_;
};

}  // namespace scenepose
