// The round strategies of the ObjRecRANSAC pipelines (ISRR'15 Sec. 3.2): how a recogniser is
// run over one region. B, the recogniser once; GB (greedy batch, Eq. 7), repeated on the points
// the detections so far do not explain until a round finds nothing new, the union of all
// rounds; GO (greedy one), like GB but each round keeps only its best-scored detection. Any
// Recognizer (ours, PCL's port, point pairs, their union) runs under any of them.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "registration/recognizer.h"

namespace scenepose {

class ModelBundle;

enum class RegistrationStrategy { kBatch, kGreedyBatch, kGreedyOne };
/// "B", "GB" or "GO" (case-sensitive, as in the paper's tables).
absl::StatusOr<RegistrationStrategy> ParseRegistrationStrategy(const std::string& name);
std::string StrategyName(RegistrationStrategy s);

struct StrategyOptions {
  /// A pixel is explained when its measured depth is within T_d of a detected model's
  /// rendered surface: T_d in Eq. (7) of ISRR'15, metres, > 0.
  double t_d_m = 0.01;
  int max_rounds = 12;  ///< safety bound on GB / GO rounds, >= 1
  /// A round's detection counts as new when at most this fraction of the pixels it explains
  /// were explained by earlier rounds, in [0, 1]; a round with nothing new stops GB / GO.
  double max_explained_fraction = 0.5;
  /// GO only (ours, not the paper's): take the next detection from the last ObjRecRANSAC run's
  /// list (best-scored first, skipping those whose pixels are mostly explained by now) and run
  /// ObjRecRANSAC again only when that list holds nothing new. The paper re-runs it after each
  /// detection; false does so.
  bool go_reuse_detections = false;
};

/// Pixels (linear indices into a depth-sized mask) that `detections` explain.
absl::StatusOr<std::vector<uint8_t>> ExplainedPixels(const ModelBundle& bundle,
                                                     const std::vector<Detection>& detections,
                                                     const Intrinsics& k,
                                                     const DepthImage& depth,
                                                     double t_d_m);

/// Runs `recognizer` on `scene` with `strategy`; stats add up over rounds.
absl::StatusOr<RecognitionResult> RunRegistration(const Recognizer& recognizer,
                                                  const ModelBundle& bundle,
                                                  const RecognitionScene& scene,
                                                  const RecognitionRequest& request,
                                                  RegistrationStrategy strategy,
                                                  const StrategyOptions& options);

/// A round strategy as the ObjRecRANSAC pipelines pass it to their recognition stage.
class RoundStrategy {
 public:
  virtual ~RoundStrategy() = default;
  virtual std::string name() const = 0;  ///< "B", "GB" or "GO"
  virtual absl::StatusOr<RecognitionResult> Run(const Recognizer& recognizer,
                                                const ModelBundle& bundle,
                                                const RecognitionScene& scene,
                                                const RecognitionRequest& request) const = 0;
};

/// B, GB or GO with `options` (RunRegistration).
std::unique_ptr<const RoundStrategy> MakeRounds(RegistrationStrategy strategy,
                                                const StrategyOptions& options);

}  // namespace scenepose
