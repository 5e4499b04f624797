#include "eval/segmentation_score.h"

namespace scenepose {

void SegmentationCounts::Add(const SegmentationCounts& o) {
  foreground.tp += o.foreground.tp;
  foreground.predictions += o.foreground.predictions;
  foreground.gt += o.foreground.gt;
  points += o.points;
  correct += o.correct;
  for (const auto& [c, pr] : o.per_class) {
    auto& mine = per_class[c];
    mine.tp += pr.tp;
    mine.predictions += pr.predictions;
    mine.gt += pr.gt;
  }
}

SegmentationCounts ScoreSegmentation(const LabelImage& predicted,
                                     const LabelImage& truth,
                                     const DepthImage& depth) {
  SegmentationCounts s;
  if (predicted.size() != truth.size() || truth.size() != depth.size()) return s;
  for (size_t i = 0; i < truth.size(); ++i) {
    if (!(depth.data[i] > 0.0f)) continue;
    const int p = predicted.data[i], t = truth.data[i];
    ++s.points;
    s.correct += p == t;
    if (p != 0) {
      ++s.foreground.predictions;
      ++s.per_class[p].predictions;
    }
    if (t != 0) {
      ++s.foreground.gt;
      ++s.per_class[t].gt;
    }
    if (p != 0 && t != 0) ++s.foreground.tp;
    if (p != 0 && p == t) ++s.per_class[p].tp;
  }
  return s;
}

}  // namespace scenepose
