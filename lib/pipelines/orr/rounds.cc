#include "pipelines/orr/rounds.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "model/model_bundle.h"
#include "pipeline/stages.h"

namespace scenepose {

absl::StatusOr<RegistrationStrategy> ParseRegistrationStrategy(const std::string& name) {
  if (name == "B" || name.empty()) return RegistrationStrategy::kBatch;
  if (name == "GB") return RegistrationStrategy::kGreedyBatch;
  if (name == "GO") return RegistrationStrategy::kGreedyOne;
  return absl::InvalidArgumentError("unknown registration strategy '" + name +
                                    "'; expected B, GB or GO");
}

std::string StrategyName(RegistrationStrategy s) {
  switch (s) {
    case RegistrationStrategy::kGreedyBatch:
      return "GB";
    case RegistrationStrategy::kGreedyOne:
      return "GO";
    default:
      return "B";
  }
}

absl::StatusOr<std::vector<uint8_t>> ExplainedPixels(const ModelBundle& bundle,
                                                     const std::vector<Detection>& detections,
                                                     const Intrinsics& k,
                                                     const DepthImage& depth,
                                                     double t_d_m) {
  SP_ASSIGN_OR_RETURN(LabelImage labels, LabelsFromDetections(bundle, detections, k, depth, t_d_m));
  std::vector<uint8_t> out(labels.size(), 0);
  for (size_t i = 0; i < labels.size(); ++i) out[i] = labels.data[i] != 0;
  return out;
}

absl::StatusOr<RecognitionResult> RunRegistration(const Recognizer& recognizer,
                                                  const ModelBundle& bundle,
                                                  const RecognitionScene& scene,
                                                  const RecognitionRequest& request,
                                                  RegistrationStrategy strategy,
                                                  const StrategyOptions& o) {
  if (!(o.t_d_m > 0) || o.max_rounds < 1 ||
      !(o.max_explained_fraction >= 0 && o.max_explained_fraction <= 1)) {
    return absl::InvalidArgumentError(
        "strategy: need t_d_m > 0, max_rounds >= 1, max_explained_fraction in [0, 1]");
  }
  if (strategy == RegistrationStrategy::kBatch) return recognizer.Recognize(scene, request);
  RecognitionResult all;
  std::vector<uint8_t> explained(scene.depth->size(), 0);
  RecognitionRequest req = request;
  req.already_explained = &explained;
  // The pixels a detection explains and whether it is new: most of them not explained so far.
  auto is_new = [&](const Detection& d, std::vector<uint8_t>* px) -> absl::StatusOr<bool> {
    SP_ASSIGN_OR_RETURN(*px,
                        ExplainedPixels(bundle, {d}, *scene.intrinsics, *scene.depth, o.t_d_m));
    size_t mine = 0, before = 0;
    for (size_t i = 0; i < px->size(); ++i) {
      if (!(*px)[i]) continue;
      ++mine;
      before += explained[i] != 0;
    }
    return mine > 0 && before <= o.max_explained_fraction * mine;
  };
  auto run = [&](int round) -> absl::StatusOr<RecognitionResult> {
    if (request.cancelled && request.cancelled())
      return absl::CancelledError("stopped between registration rounds");
    req.seed = request.seed + static_cast<uint64_t>(round) * 0x9e3779b9ull;
    SP_ASSIGN_OR_RETURN(RecognitionResult r, recognizer.Recognize(scene, req));
    all.stats.samples += r.stats.samples;
    all.stats.hypotheses += r.stats.hypotheses;
    all.stats.accepted += r.stats.accepted;
    all.stats.ms += r.stats.ms;
    ++all.stats.rounds;
    return r;
  };
  if (strategy == RegistrationStrategy::kGreedyOne && o.go_reuse_detections) {
    // GO over the last run's list; a fresh run only when the list has nothing new left, and
    // the end when a fresh run has nothing new either.
    std::vector<Detection> list;
    size_t next = 0;
    bool fresh = false;
    int runs = 0;
    std::vector<uint8_t> px;
    while (static_cast<int>(all.detections.size()) < o.max_rounds) {
      if (next == list.size()) {
        if (fresh || runs == o.max_rounds) break;
        SP_ASSIGN_OR_RETURN(RecognitionResult r, run(runs++));
        list = std::move(r.detections);
        next = 0;
        fresh = true;
        continue;
      }
      Detection& d = list[next++];
      SP_ASSIGN_OR_RETURN(const bool fresh_detection, is_new(d, &px));
      if (!fresh_detection) continue;  // explained only grows: it is never new again
      for (size_t i = 0; i < explained.size(); ++i) explained[i] |= px[i];
      all.detections.push_back(std::move(d));
      fresh = false;
    }
  } else {
    for (int round = 0; round < o.max_rounds; ++round) {
      SP_ASSIGN_OR_RETURN(RecognitionResult r, run(round));
      // "Until no more instances are detected" (Sec. 3.2): a detection is new when most of the
      // pixels it explains were not explained before; a round without one ends the loop.
      std::vector<Detection> found;
      std::vector<uint8_t> now(explained.size(), 0);  // the union of the new detections' pixels
      std::vector<uint8_t> px;
      for (auto& d : r.detections) {  // best-scored first
        SP_ASSIGN_OR_RETURN(const bool fresh_detection, is_new(d, &px));
        if (!fresh_detection) continue;
        for (size_t i = 0; i < px.size(); ++i) now[i] |= px[i];
        found.push_back(std::move(d));
        if (strategy == RegistrationStrategy::kGreedyOne) break;  // GO keeps the best new one
      }
      if (found.empty()) break;
      for (size_t i = 0; i < explained.size(); ++i) explained[i] |= now[i];
      for (auto& d : found) all.detections.push_back(std::move(d));
    }
  }
  std::stable_sort(all.detections.begin(), all.detections.end(),
                   [](const Detection& a, const Detection& b) { return a.score > b.score; });
  return all;
}

namespace {

class StrategyRounds final : public RoundStrategy {
 public:
  StrategyRounds(RegistrationStrategy s, const StrategyOptions& o) : strategy_(s), options_(o) {}
  std::string name() const override { return StrategyName(strategy_); }
  absl::StatusOr<RecognitionResult> Run(const Recognizer& recognizer,
                                        const ModelBundle& bundle,
                                        const RecognitionScene& scene,
                                        const RecognitionRequest& request) const override {
    return RunRegistration(recognizer, bundle, scene, request, strategy_, options_);
  }

 private:
  RegistrationStrategy strategy_;
  StrategyOptions options_;
};

}  // namespace

std::unique_ptr<const RoundStrategy> MakeRounds(RegistrationStrategy strategy,
                                                const StrategyOptions& options) {
  return std::make_unique<StrategyRounds>(strategy, options);
}

}  // namespace scenepose
