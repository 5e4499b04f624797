#include "pipeline/registration_strategy.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "model/model_bundle.h"
#include "pipeline/pipeline.h"

namespace scenepose {

absl::StatusOr<RegistrationStrategy> ParseRegistrationStrategy(const std::string& name) {
  if (name == "B" || name.empty()) return RegistrationStrategy::kBatch;
  if (name == "GB") return RegistrationStrategy::kGreedyBatch;
  if (name == "GO") return RegistrationStrategy::kGreedyOne;
  return absl::InvalidArgumentError("unknown registration strategy '" + name + "'; expected B, GB or GO");
}

std::string StrategyName(RegistrationStrategy s) {
  switch (s) {
    case RegistrationStrategy::kGreedyBatch: return "GB";
    case RegistrationStrategy::kGreedyOne: return "GO";
    default: return "B";
  }
}

absl::StatusOr<std::vector<uint8_t>> ExplainedPixels(const ModelBundle& bundle, const std::vector<Detection>& detections,
                                                     const Intrinsics& k, const DepthImage& depth, double t_d_m) {
  SP_ASSIGN_OR_RETURN(LabelImage labels, LabelsFromDetections(bundle, detections, k, depth, t_d_m));
  std::vector<uint8_t> out(labels.size(), 0);
  for (size_t i = 0; i < labels.size(); ++i) out[i] = labels.data[i] != 0;
  return out;
}

absl::StatusOr<RecognitionResult> RunRegistration(const Recognizer& recognizer, const ModelBundle& bundle,
                                                  const RecognitionScene& scene, const RecognitionRequest& request,
                                                  RegistrationStrategy strategy, const StrategyOptions& o) {
  if (!(o.t_d_m > 0) || o.max_rounds < 1) return absl::InvalidArgumentError("strategy: need t_d_m > 0 and max_rounds >= 1");
  if (strategy == RegistrationStrategy::kBatch) return recognizer.Recognize(scene, request);
  RecognitionResult all;
  std::vector<uint8_t> explained(scene.depth->size(), 0);
  RecognitionRequest req = request;
  req.already_explained = &explained;
  for (int round = 0; round < o.max_rounds; ++round) {
    req.seed = request.seed + static_cast<uint64_t>(round) * 0x9e3779b9ull;
    SP_ASSIGN_OR_RETURN(RecognitionResult r, recognizer.Recognize(scene, req));
    all.stats.samples += r.stats.samples;
    all.stats.hypotheses += r.stats.hypotheses;
    all.stats.accepted += r.stats.accepted;
    all.stats.ms += r.stats.ms;
    if (r.detections.empty()) break;  // nothing new: the greedy loop stops
    if (strategy == RegistrationStrategy::kGreedyOne) r.detections.resize(1);  // best-scored first
    SP_ASSIGN_OR_RETURN(auto now, ExplainedPixels(bundle, r.detections, *scene.intrinsics, *scene.depth, o.t_d_m));
    for (size_t i = 0; i < explained.size(); ++i) explained[i] |= now[i];
    for (auto& d : r.detections) all.detections.push_back(std::move(d));
  }
  std::stable_sort(all.detections.begin(), all.detections.end(),
                   [](const Detection& a, const Detection& b) { return a.score > b.score; });
  return all;
}

}  // namespace scenepose
