#include "workflow/pose_scoring.h"

#include <cmath>
#include <random>

#include "absl/strings/str_cat.h"
#include "core/guard.h"
#include "core/status_macros.h"
#include "eval/pose_metric.h"

namespace scenepose {
namespace {

Eigen::Vector3d RandomUnit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Vector3d v;
  do {
    v = Eigen::Vector3d(n(rng), n(rng), n(rng));
  } while (v.norm() < 1e-6);
  return v.normalized();
}

}  // namespace

absl::Status PerturbationOptions::Validate() const {
  if (moved_per_pose < 0 || turned_per_pose < 0 || !(shift_m > 0.0) ||
      !(turn_deg > 0.0 && turn_deg <= 180.0))
    return absl::InvalidArgumentError(
        "perturbations: counts >= 0, shift_m > 0, turn_deg in (0, 180]");
  return absl::OkStatus();
}

absl::StatusOr<std::vector<PoseToScore>> GroundTruthAndPerturbations(const BopDataset& dataset,
                                                                     const PerturbationOptions& o) {
  SP_RETURN_IF_ERROR(o.Validate());
  if (!dataset.has_ground_truth())
    return absl::InvalidArgumentError("the dataset has no ground truth to perturb");
  std::vector<PoseToScore> out;
  std::mt19937_64 rng(o.seed);
  for (const BopFrameRef& ref : dataset.frames()) {
    SP_ASSIGN_OR_RETURN(const BopFrame frame, dataset.Read(ref));
    const std::vector<GtInstance>& gt = frame.gt;
    for (size_t g = 0; g < gt.size(); ++g) {
      if (gt[g].visib_fract >= 0 && gt[g].visib_fract < o.min_visib) continue;
      PoseToScore p{ref.scene_id, ref.im_id, gt[g].object_id,
                    gt[g].pose,   "gt",      static_cast<int>(g)};
      out.push_back(p);
      for (int k = 0; k < o.moved_per_pose; ++k) {
        PoseToScore m = p;
        m.kind = "moved";
        m.pose.translation() += o.shift_m * RandomUnit(rng);
        out.push_back(m);
      }
      for (int k = 0; k < o.turned_per_pose; ++k) {
        PoseToScore t = p;
        t.kind = "turned";
        t.pose.linear() =
            p.pose.linear() *
            Eigen::AngleAxisd(o.turn_deg * M_PI / 180.0, RandomUnit(rng)).toRotationMatrix();
        out.push_back(t);
      }
    }
  }
  return out;
}

absl::StatusOr<std::vector<PoseToScore>> PosesFromResults(const std::string& csv_path) {
  SP_ASSIGN_OR_RETURN(const std::vector<BopResult> rows, ReadBopResultsCsv(csv_path));
  std::vector<PoseToScore> out;
  for (const auto& r : rows) out.push_back({r.scene_id, r.im_id, r.obj_id, r.pose, "given", -1});
  return out;
}

absl::StatusOr<std::vector<ScoredPose>> ScorePoses(const Pipeline& pipeline,
                                                   const BopDataset& dataset,
                                                   const std::map<int, EvalModel>& models,
                                                   const std::vector<PoseToScore>& poses,
                                                   const PoseScoringOptions& o) {
  std::map<std::pair<int, int>, std::vector<const PoseToScore*>> by_frame;
  for (const auto& p : poses) by_frame[{p.scene_id, p.im_id}].push_back(&p);
  std::vector<ScoredPose> out;
  for (const auto& [key, list] : by_frame) {
    const BopFrameRef ref{key.first, key.second};
    SP_ASSIGN_OR_RETURN(BopFrame f,
                        Guarded(absl::StrCat("scene ", ref.scene_id, " image ", ref.im_id),
                                [&] { return dataset.Read(ref); }));
    std::vector<Detection> given;
    for (const PoseToScore* p : list) {
      Detection d;
      d.object_id = p->object_id;
      d.pose = p->pose;
      given.push_back(d);
    }
    PipelineRequest req;
    req.pipeline = o.pipeline;
    req.recognizer = o.recognizer;
    req.verification = VerificationMode::kLocal;
    req.keep_candidates = true;
    req.given_poses = &given;
    req.threads = o.threads;
    SP_ASSIGN_OR_RETURN(PipelineResult r, pipeline.Run(f.frame, req));
    if (r.candidates.size() != list.size()) {
      return absl::InternalError(absl::StrCat("scene ", ref.scene_id, " image ", ref.im_id, ": ",
                                              list.size(), " poses given, ", r.candidates.size(),
                                              " verified"));
    }
    const std::string name = r.pipeline;
    std::vector<char> used(list.size(), 0);
    for (size_t c = 0; c < r.candidates.size(); ++c) {
      ScoredPose s;
      s.candidate = r.candidates[c];
      s.verdict = c < r.candidate_verdicts.size() ? r.candidate_verdicts[c] : "";
      // Verification orders candidates by raw score: find the given pose this one is.
      for (size_t k = 0; k < list.size(); ++k) {
        if (used[k] || list[k]->object_id != s.candidate.object_id ||
            (list[k]->pose.translation() - s.candidate.pose.translation()).norm() > 1e-9 ||
            (list[k]->pose.linear() - s.candidate.pose.linear()).norm() > 1e-2)
          continue;
        used[k] = 1;
        s.input = *list[k];
        break;
      }
      const ScoreCalibration* cal = pipeline.bundle().calibration(name, s.candidate.recognizer);
      s.calibrated = r.calibrated && cal != nullptr;
      s.probability = s.calibrated ? cal->Final(s.candidate.score) : s.candidate.score;
      auto m = models.find(s.candidate.object_id);
      for (const GtInstance& g : f.gt) {
        if (m == models.end() || g.object_id != s.candidate.object_id) continue;
        if (PoseCorrect(s.candidate.pose, g.pose, m->second.points, o.criterion)) {
          s.correct = true;
          s.gt_visib = g.visib_fract;
          break;
        }
      }
      if (!s.correct && s.input.gt_index >= 0 && s.input.gt_index < static_cast<int>(f.gt.size())) {
        s.gt_visib = f.gt[s.input.gt_index].visib_fract;
      }
      out.push_back(std::move(s));
    }
  }
  return out;
}

}  // namespace scenepose
