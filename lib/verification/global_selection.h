// Global hypothesis selection after Aldoma, Tombari, Di Stefano and Vincze, "A Global
// Hypotheses Verification Method for 3D Object Recognition" (ECCV 2012): choose the set of
// hypotheses that together explain the scene best. Over the observed pixels, the cost of a
// set rewards each member's explained pixels (its inliers, each worth the member's weight:
// 1 in Aldoma's cost, the calibrated candidate probability here when there is one), and
// penalises pixels explained by more than one member (duplicity), the members' free-space
// violations (outliers) and the clutter around them (smooth surface next to a member that
// nobody explains: a model fitted to part of a bigger unknown thing):
//   G(A) = sum_{i in A} (w_i |E_i| - lambda_o |O_i|) - lambda_d sum_p max(0, c_A(p) - 1)
//          - lambda_c |{p in the clutter of A : c_A(p) = 0}|. Optimised by greedy addition, then
//          single removals and
// swaps until no move helps (Aldoma use simulated annealing; this local search is
// deterministic and, for the tens of hypotheses of a frame, fast).
#pragma once

#include <vector>

#include "absl/status/status.h"
#include "verification/hypothesis_evidence.h"

namespace scenepose {

struct SelectionOptions {
  double outlier_weight = 3.0;  ///< per violation pixel (Aldoma's lambda for outliers), >= 0
  double clutter_weight = 0.5;  ///< per clutter pixel (lambda_c), >= 0
  /// Per extra explanation of a pixel: 1 to count each pixel once (Aldoma's explained term
  /// counts scene points, not model points) plus Aldoma's duplicity penalty lambda_d = 1, >= 0.
  double duplicity_weight = 2.0;
  int max_moves = 1000;  ///< bound on local-search moves, >= 1

  absl::Status Validate() const;
};

struct SelectionResult {
  std::vector<int> kept;  ///< indices into the hypotheses, ascending
  double cost = 0.0;      ///< the objective of the kept set, higher is better
  int moves = 0;
};

/// `image_pixels` is the frame's pixel count (the range of the evidence's indices).
SelectionResult SelectHypotheses(const std::vector<const HypothesisEvidence*>& hypotheses,
                                 size_t image_pixels,
                                 const SelectionOptions& options);

}  // namespace scenepose
