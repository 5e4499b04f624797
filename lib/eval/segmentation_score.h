// Segmentation scores (ISRR'15 Sec. 4, ICRA'16 Table II): per-point precision and recall of a
// predicted label image against the ground-truth labels, per class and for the foreground
// (any object vs background). Points are the pixels with a depth measurement.
#pragma once

#include <cstdint>
#include <map>

#include "core/image.h"
#include "eval/pose_metric.h"

namespace scenepose {

struct SegmentationCounts {
  PrecisionRecall foreground;                ///< object (any) vs background
  std::map<int, PrecisionRecall> per_class;  ///< by object id
  int64_t points = 0;                        ///< pixels with depth
  int64_t correct = 0;  ///< of them, predicted label == true label (0 included)
  void Add(const SegmentationCounts& o);
};

/// Counts over pixels with depth > 0: a pixel predicted c and labelled c is a true positive
/// of class c; predictions count towards c's precision, ground truth towards its recall.
SegmentationCounts ScoreSegmentation(const LabelImage& predicted,
                                     const LabelImage& truth,
                                     const DepthImage& depth);

}  // namespace scenepose
