// ObjRecRANSAC, our implementation of Papazov & Burschka, "An Efficient RANSAC for 3D Object
// Recognition in Noisy and Occluded Scenes" (ACCV 2010): RANSAC over scene oriented point
// pairs at the pair width, hypotheses from aligning the pairs' local frames with matching
// model pairs, acceptance in the camera's perspective projection, and conflict-graph
// filtering of overlapping hypotheses. Seeded, thread-safe, parallel in hypothesis testing.
#pragma once

#include <memory>

#include "registration/acceptance.h"
#include "registration/model_library.h"
#include "registration/recognizer.h"

namespace scenepose {

struct ObjRecRansacOptions {
  /// Descriptor angles of matched scene and model pairs differ by at most this, radians.
  double angle_tolerance_rad = 0.2094;  // 12 degrees
  /// Smallest expected object as a fraction of the scene points, in (0, 1]. With
  /// success_probability this sets the number of RANSAC samples (Papazov Sec. 3.2):
  /// N = ln(1 - P_s) / ln(1 - P_pair), P_pair = relative_object_size * 0.5 (chance that the
  /// second point of a pair lands on the same object).
  double relative_object_size = 0.03;
  double success_probability = 0.99;  ///< P_s, in (0, 1)
  int min_samples = 300;              ///< floor on N per object, >= 1
  int max_samples = 20000;            ///< cap on N per object, >= min_samples
  /// At most this many model pairs turn into hypotheses per scene pair (a seeded choice).
  int max_hypotheses_per_sample = 400;
  /// The same on a whole scene (RecognitionRequest::whole_scene; ours): a scene pair there
  /// matches ~240 model pairs, and keeping 150 of them cut baseline B's recognition by a third
  /// at the same F on ln66 (seeds 66 and 1515, 24 frames each); inside midlevel's class
  /// regions 150 cost 0.7-1.5 F, so regions keep max_hypotheses_per_sample.
  int whole_scene_max_hypotheses_per_sample = 150;
  /// Model points tested before a hypothesis gets the full test (early rejection), >= 1.
  int quick_test_points = 40;
  /// Minimum score in the quick test, in [0, 1].
  double quick_min_score = 0.3;
  /// Model points of the full acceptance test (a spread-out prefix of the test points);
  /// refined survivors are scored on all test points, >= quick_test_points.
  int acceptance_test_points = 250;
  AcceptanceOptions acceptance;
  /// Two hypotheses conflict when this share of the smaller one's matched pixel blocks is
  /// also claimed by the other, in [0, 1].
  double max_overlap_fraction = 0.25;
  int conflict_block_px = 4;  ///< pixel block edge of the conflict test, >= 1
  int max_refined = 30;       ///< per object: most hypotheses refined (ICP), >= 1
  /// The same when verification follows (RecognitionRequest::keep_overlapping): then only
  /// duplicates (same pose within 1 cm, 10 degrees) are passed over, not overlapping
  /// hypotheses, so more distinct ones need refining, >= 1.
  int max_refined_verified = 60;
  /// On a whole scene (RecognitionRequest::whole_scene), pass over a hypothesis within 1 cm
  /// and 10 degrees of the unrefined pose of a heavier one already refined, so the budgets
  /// above go to distinct poses (ours, not the paper's). Measured on ln66: baseline B F +3.6
  /// and +1.7 on two seeds; inside midlevel's class regions, where the heaviest hypotheses
  /// are mostly one instance, it cost 0-1.4 F, so region runs leave it off.
  bool cluster_before_refinement = true;
  /// With verification to follow, on a whole scene, a refined hypothesis of a symmetric
  /// object is also passed over as a duplicate when it and a kept one each claim this share
  /// of the other's matched pixel blocks, their model centroids within 1 cm (ours): its
  /// equivalent poses differ by far more than 10 degrees and would each be refined, rendered
  /// and verified. Baseline B on ln66: F +1.1, +7.8, +5.5 on seeds 66, 1515, 1519, 79 -> 37
  /// candidates per frame; inside midlevel's class regions GB was unchanged and GO lost
  /// 1.6 F on seed 1515, so region runs leave it off. 0 = off, in [0, 1].
  double duplicate_block_share = 0.8;
  int icp_iterations = 10;  ///< projective ICP steps per refined hypothesis, >= 0
  /// With verification to follow, inside class regions, hand it the union of the published
  /// selection (conflicts suppressed, max_refined) and the duplicate-only one
  /// (max_refined_verified), so that it never sees less than ObjRecRANSAC's own output (ours;
  /// issue 12 found the duplicate-only budget spent on overlapping fits of LN-66's truss
  /// parts). ln66 fresh seed 2626, 60 frames, GS + global: R 0.553 -> 0.771 (P 1.000 ->
  /// 0.994; none: 0.806). On whole scenes it gave R 0.709 -> 0.716 for 44 % more registration
  /// time, so whole scenes keep the duplicate-only selection.
  bool with_published_selection = true;

  absl::Status Validate() const;
};

class ObjRecRansac final : public Recognizer {
 public:
  ObjRecRansac(std::shared_ptr<const ModelLibrary> library, ObjRecRansacOptions options);

  absl::StatusOr<RecognitionResult> Recognize(const RecognitionScene& scene,
                                              const RecognitionRequest& request) const override;
  /// The acceptance test's score (matched / expected-visible points) at `pose`, as a
  /// candidate's raw score.
  absl::StatusOr<double> RawScore(const RecognitionScene& scene,
                                  int object_id,
                                  const Eigen::Isometry3d& pose) const override;
  std::string name() const override { return "orr"; }

  const ModelLibrary& library() const { return *library_; }
  const ObjRecRansacOptions& options() const { return options_; }

  /// RANSAC samples for a scene of `scene_points` points (the formula above, clamped).
  int SampleCount(size_t scene_points) const;

 private:
  std::shared_ptr<const ModelLibrary> library_;
  ObjRecRansacOptions options_;
};

}  // namespace scenepose
