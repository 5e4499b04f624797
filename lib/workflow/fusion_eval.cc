#include "workflow/fusion_eval.h"

#include <algorithm>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/guard.h"
#include "core/status_macros.h"
#include "core/timing.h"

namespace scenepose {
namespace {

/// Median |t_est - t_gt| of the matched predictions (0 when none matched).
void AddTranslationErrors(const std::vector<Detection>& pred,
                          const std::vector<GtInstance>& gt,
                          const FrameMatch& m,
                          std::vector<double>* out) {
  for (size_t i = 0; i < pred.size(); ++i) {
    if (m.matched_gt[i] >= 0)
      out->push_back((pred[i].pose.translation() - gt[m.matched_gt[i]].pose.translation()).norm());
  }
}

}  // namespace

std::string FusionReport::ToJson() const {
  using nlohmann::json;
  json f = {{"views", views},
            {"precision", precision},
            {"recall", recall},
            {"translation_error_m", translation_error_m},
            {"gt_instances", gt_instances},
            {"predictions", predictions},
            {"tp", tp},
            {"single_view_precision", single_view_precision},
            {"single_view_recall", single_view_recall},
            {"single_view_translation_error_m", single_view_translation_error_m},
            {"operating_threshold", operating_threshold},
            {"sequences", sequences},
            {"frames", frames},
            {"fusion_ms_median", fusion_ms_median},
            {"fusion_ms_p90", fusion_ms_p90},
            {"pipeline_ms_median", pipeline_ms_median},
            {"removed_free_space", removed_free_space},
            {"removed_free_space_correct", removed_free_space_correct},
            {"ece", reliability.ece},
            {"scored_instances", reliability.detections}};
  return json({{"fusion", f}}).dump(2);
}

namespace {

// What EvaluateFusion accumulates over every sequence: per view count and single view.
struct FusionTotals {
  std::vector<PrecisionRecall> fused;
  std::vector<std::vector<double>> fused_err;
  PrecisionRecall single;
  std::vector<double> single_err, fusion_ms, pipeline_ms;
  std::vector<std::pair<double, bool>> scored;
};

// Checks the fusion options, the view counts and that the dataset has ground truth.
absl::Status CheckFusionEvaluation(const BopDataset& dataset, const FusionEvaluationOptions& fo) {
  SP_RETURN_IF_ERROR(fo.fusion.Validate());
  if (fo.views.empty()) return absl::InvalidArgumentError("fusion evaluation: no view counts");
  for (size_t i = 0; i < fo.views.size(); ++i) {
    if (fo.views[i] < 1 || (i > 0 && fo.views[i] <= fo.views[i - 1]))
      return absl::InvalidArgumentError(
          "fusion evaluation: view counts must be ascending and >= 1");
  }
  if (!dataset.has_ground_truth())
    return absl::InvalidArgumentError("fusion evaluation: the dataset has no ground truth");
  return absl::OkStatus();
}

// Scenes are the sequences, their frames in im_id order.
std::map<int, std::vector<BopFrameRef>> SequencesOf(const BopDataset& dataset) {
  std::map<int, std::vector<BopFrameRef>> sequences;
  for (const BopFrameRef& r : dataset.frames()) sequences[r.scene_id].push_back(r);
  for (auto& [id, refs] : sequences)
    std::sort(refs.begin(), refs.end(),
              [](const BopFrameRef& a, const BopFrameRef& b) { return a.im_id < b.im_id; });
  return sequences;
}

// The world's ground truth grows by what this view shows.
void GrowWorldGt(const BopFrame& f,
                 const std::vector<GtInstance>& gt,
                 std::vector<GtInstance>* world_gt) {
  for (const GtInstance& g : gt) {
    GtInstance w = g;
    w.pose = *f.true_camera_to_world * g.pose;
    const bool known = std::any_of(world_gt->begin(), world_gt->end(), [&](const GtInstance& x) {
      return x.object_id == w.object_id &&
             (x.pose.translation() - w.pose.translation()).norm() < 1e-3;
    });
    if (!known) world_gt->push_back(w);
  }
}

// Scores the scene's fused instances against the world's ground truth for view count `count`.
void ScoreFused(const SceneFusion& fusion,
                const std::vector<GtInstance>& world_gt,
                const std::map<int, std::vector<Vec3f>>& points,
                const EvaluationOptions& o,
                size_t count,
                bool last_count,
                FusionTotals* tot,
                FusionReport* rep) {
  std::vector<Detection> all, thr;
  for (const SceneInstance& s : fusion.instances()) {
    Detection d;
    d.object_id = s.object_id;
    d.pose = s.pose_in_world;
    d.score = s.probability;
    all.push_back(d);
    if (d.score >= o.operating_threshold) thr.push_back(d);
  }
  const FrameMatch m = MatchFrame(thr, world_gt, points, o.criterion);
  tot->fused[count].Add(m);
  AddTranslationErrors(thr, world_gt, m, &tot->fused_err[count]);
  const FrameMatch ma = MatchFrame(all, world_gt, points, o.criterion);
  for (size_t i = 0; i < all.size(); ++i) {
    rep->samples.push_back({fusion.instances()[i].features, ma.matched_gt[i] >= 0});
    if (last_count) tot->scored.push_back({all[i].score, ma.matched_gt[i] >= 0});
  }
}

// Counts the instances the fusion step removed that were right.
void CountRemovedCorrect(const FusionStats& st,
                         const std::vector<GtInstance>& world_gt,
                         const std::map<int, std::vector<Vec3f>>& points,
                         const EvaluationOptions& o,
                         FusionReport* rep) {
  for (const SceneInstance& x : st.removed) {  // was it right? (any ground truth it is correct for)
    const bool right = std::any_of(world_gt.begin(), world_gt.end(), [&](const GtInstance& g) {
      auto p = points.find(x.object_id);
      return g.object_id == x.object_id && p != points.end() &&
             PoseCorrect(x.pose_in_world, g.pose, p->second, o.criterion);
    });
    rep->removed_free_space_correct += right;
  }
}

// The report's figures from the totals.
void FinishFusionReport(const FusionTotals& tot, FusionReport* rep) {
  for (size_t i = 0; i < tot.fused.size(); ++i) {
    rep->precision.push_back(tot.fused[i].precision());
    rep->recall.push_back(tot.fused[i].recall());
    rep->translation_error_m.push_back(Percentile(tot.fused_err[i], 0.5));
    rep->gt_instances.push_back(tot.fused[i].gt);
    rep->predictions.push_back(tot.fused[i].predictions);
    rep->tp.push_back(tot.fused[i].tp);
  }
  rep->single_view_precision = tot.single.precision();
  rep->single_view_recall = tot.single.recall();
  rep->single_view_translation_error_m = Percentile(tot.single_err, 0.5);
  rep->fusion_ms_median = Percentile(tot.fusion_ms, 0.5);
  rep->fusion_ms_p90 = Percentile(tot.fusion_ms, 0.9);
  rep->pipeline_ms_median = Percentile(tot.pipeline_ms, 0.5);
  rep->reliability = Reliability(tot.scored);
}

}  // namespace

absl::StatusOr<FusionReport> EvaluateFusion(const Pipeline& pipeline,
                                            const BopDataset& dataset,
                                            const std::map<int, EvalModel>& models,
                                            const EvaluationOptions& o,
                                            const FusionEvaluationOptions& fo) {
  SP_RETURN_IF_ERROR(CheckFusionEvaluation(dataset, fo));
  const std::map<int, std::vector<Vec3f>> points = PointsOf(models);
  // Scenes are the sequences, their frames in im_id order.
  const std::map<int, std::vector<BopFrameRef>> sequences = SequencesOf(dataset);

  FusionReport rep;
  rep.views = fo.views;
  rep.operating_threshold = o.operating_threshold;
  const size_t nv = fo.views.size();
  FusionTotals tot;
  tot.fused.resize(nv);
  tot.fused_err.resize(nv);
  for (const auto& [scene_id, refs] : sequences) {
    SceneFusion fusion(fo.fusion);
    std::vector<GtInstance> world_gt;  // every placed object seen so far, world frame
    size_t next_count = 0;
    for (size_t k = 0; k < refs.size() && next_count < nv; ++k) {
      SP_ASSIGN_OR_RETURN(BopFrame f, dataset.Read(refs[k]));
      if (!f.frame.camera_to_world.has_value() || !f.true_camera_to_world.has_value()) {
        return absl::InvalidArgumentError(absl::StrCat("fusion evaluation: scene ", scene_id,
                                                       " image ", refs[k].im_id,
                                                       " has no cam_R_w2c / cam_t_w2c"));
      }
      PipelineRequest req =
          EvaluationRequest(o, f, dataset.SceneInfo(scene_id, "environment"), o.seed);
      req.keep_candidates = true;
      const SteadyTime t0 = Now();
      SP_ASSIGN_OR_RETURN(PipelineResult r,
                          Guarded(absl::StrCat("scene ", scene_id, " image ", refs[k].im_id),
                                  [&] { return pipeline.Run(f.frame, req); }));
      tot.pipeline_ms.push_back(MsSince(t0));
      ++rep.frames;
      if (o.progress) o.progress(0, static_cast<size_t>(rep.frames), dataset.frames().size());
      // Single view, in the camera frame.
      std::vector<GtInstance> gt;
      for (const GtInstance& g : f.gt)
        if (g.visib_fract < 0 || g.visib_fract >= o.min_visib) gt.push_back(g);
      std::vector<Detection> at;
      for (const Detection& d : r.detections)
        if (d.score >= o.operating_threshold) at.push_back(d);
      const FrameMatch sm = MatchFrame(at, gt, points, o.criterion);
      tot.single.Add(sm);
      AddTranslationErrors(at, gt, sm, &tot.single_err);
      GrowWorldGt(f, gt, &world_gt);
      SP_ASSIGN_OR_RETURN(FusionStats st, fusion.Step(pipeline.bundle(), f.frame, r));
      tot.fusion_ms.push_back(st.ms);
      rep.removed_free_space += st.removed_free_space;
      CountRemovedCorrect(st, world_gt, points, o, &rep);
      const int views = static_cast<int>(k) + 1;
      const bool last = k + 1 == refs.size();
      while (next_count < nv &&
             (views == fo.views[next_count] || (last && views < fo.views[next_count]))) {
        ScoreFused(fusion, world_gt, points, o, next_count, next_count + 1 == nv, &tot, &rep);
        ++next_count;
      }
    }
    ++rep.sequences;
  }
  FinishFusionReport(tot, &rep);
  return rep;
}

}  // namespace scenepose
