#include "verification/verifier.h"

#include <omp.h>

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "core/timing.h"
#include "verification/pcl_verification.h"

namespace scenepose {

absl::Status VerifierOptions::Validate() const {
  SP_RETURN_IF_ERROR(evidence.Validate());
  SP_RETURN_IF_ERROR(selection.Validate());
  if (!(max_violation_fraction >= 0 && max_violation_fraction <= 1))
    return absl::InvalidArgumentError("verification: max_violation_fraction must be in [0, 1]");
  if (min_inlier_px < 1 || max_candidates < 1)
    return absl::InvalidArgumentError(
        "verification: min_inlier_px and max_candidates must be >= 1");
  return absl::OkStatus();
}

namespace {

// Checks the candidates' models, keeps the best max_candidates by raw score; their models.
absl::StatusOr<std::vector<const VerificationObject*>> RankCandidates(
    const VerificationInput& in, const VerifierOptions& o, std::vector<Detection>* cands) {
  std::vector<const VerificationObject*> objs;
  for (const Detection& d : *cands) {
    auto it = in.objects.find(d.object_id);
    if (it == in.objects.end() || it->second == nullptr) {
      return absl::InvalidArgumentError(
          absl::StrCat("verification: no model of object ", d.object_id));
    }
  }
  std::stable_sort(cands->begin(), cands->end(), [](const Detection& a, const Detection& b) {
    return a.raw_score > b.raw_score;
  });
  if (static_cast<int>(cands->size()) > o.max_candidates) cands->resize(o.max_candidates);
  for (const Detection& d : *cands) objs.push_back(in.objects.at(d.object_id));
  return objs;
}

// The evidence of each candidate against the observed scene, evaluated in parallel.
absl::StatusOr<std::vector<HypothesisEvidence>> EvaluateCandidates(
    const VerificationInput& in,
    const std::vector<const VerificationObject*>& objs,
    const std::vector<Detection>& cands,
    const VerifierOptions& o) {
  std::vector<uint8_t> where(in.frame->depth.size(), 0);
  for (size_t i = 0; i < cands.size(); ++i)
    MarkCandidatePixels(*objs[i], cands[i].pose, in.frame->intrinsics, &where);
  SP_ASSIGN_OR_RETURN(
      const ObservedScene scene,
      MakeObservedScene(*in.frame, in.explainable, o.evidence.normal_radius_m, in.threads, where));
  const int n = static_cast<int>(cands.size());
  std::vector<HypothesisEvidence> ev(n);
  std::vector<absl::Status> st(n);
#pragma omp parallel for num_threads(in.threads) schedule(dynamic, 1)
  for (int i = 0; i < n; ++i) {
    auto r = EvaluateHypothesis(scene, *objs[i], cands[i].pose, o.evidence);
    if (r.ok()) {
      ev[i] = std::move(*r);
    } else {
      st[i] = r.status();
    }
  }
  for (const auto& s : st) SP_RETURN_IF_ERROR(s);
  return ev;
}

// Scores each candidate through its calibration, setting its weight; the calibrations used.
std::vector<const ScoreCalibration*> CalibrateCandidates(
    const VerificationInput& in,
    const std::vector<const VerificationObject*>& objs,
    std::vector<HypothesisEvidence>* ev,
    std::vector<Detection>* cands,
    VerificationOutput* out) {
  const int n = static_cast<int>(cands->size());
  std::vector<const ScoreCalibration*> cal(n);
  out->calibrated = in.calibration != nullptr || !in.by_recognizer.empty();
  for (int i = 0; i < n; ++i) {
    Detection& d = (*cands)[i];
    cal[i] = in.CalibrationOf(d);
    out->calibrated = out->calibrated && cal[i] != nullptr;
    d.verification_features =
        CalibrationFeatures((*ev)[i].features, d.raw_score, objs[i]->has_color());
    d.score = cal[i] != nullptr ? cal[i]->Candidate(d.verification_features) : d.raw_score;
    d.visible_fraction = (*ev)[i].features.visible_fraction;
    (*ev)[i].weight = cal[i] != nullptr ? d.score : 1.0;
  }
  return cal;
}

// The indices of the `alive` candidates that `mode` keeps.
absl::StatusOr<std::vector<int>> SelectCandidates(
    const VerificationInput& in,
    VerificationMode mode,
    const VerifierOptions& o,
    const std::vector<int>& alive,
    const std::vector<HypothesisEvidence>& ev,
    const std::vector<const VerificationObject*>& objs,
    const std::vector<Detection>& cands) {
  std::vector<int> kept;
  if (mode == VerificationMode::kLocal) {
    kept = alive;
  } else if (mode == VerificationMode::kGlobal) {
    std::vector<const HypothesisEvidence*> h;
    for (int i : alive) h.push_back(&ev[i]);
    const SelectionResult sel = SelectHypotheses(h, in.frame->depth.size(), o.selection);
    for (int k : sel.kept) kept.push_back(alive[k]);
  } else {
    std::vector<PclCandidate> pc;
    for (int i : alive) pc.push_back({objs[i], cands[i].pose});
    SP_ASSIGN_OR_RETURN(
        const std::vector<bool> mask,
        PclVerify(*in.frame, in.explainable, pc, mode == VerificationMode::kPclPapazov, o.pcl));
    for (size_t k = 0; k < mask.size(); ++k)
      if (mask[k]) kept.push_back(alive[k]);
  }
  return kept;
}

// Appends every candidate with its verdict (contradicted, not selected or kept) to `out`.
void RecordVerdicts(const std::vector<Detection>& cands,
                    const std::vector<int>& alive,
                    const std::vector<int>& kept,
                    VerificationOutput* out) {
  const int n = static_cast<int>(cands.size());
  std::vector<std::string> verdict(n, "contradicted");
  for (int i : alive) verdict[i] = "not selected";
  for (int i : kept) verdict[i] = "kept";
  for (int i = 0; i < n; ++i) {
    out->all.push_back(cands[i]);
    out->all.back().pixels.clear();
    out->verdicts.push_back(verdict[i]);
  }
}

// Moves the kept candidates into `out`'s detections with final score, pixels and box.
void EmitDetections(const std::vector<int>& kept,
                    const std::vector<const ScoreCalibration*>& cal,
                    const std::vector<HypothesisEvidence>& ev,
                    int W,
                    std::vector<Detection>* cands,
                    VerificationOutput* out) {
  for (int i : kept) {
    Detection d = std::move((*cands)[i]);
    if (cal[i] != nullptr) d.score = cal[i]->Final(d.score);
    d.pixels = ev[i].inliers;
    d.box = PixelBox{};
    for (int p : d.pixels) {
      const int u = p % W, v = p / W;
      d.box = d.box.empty() ? PixelBox{u, v, u, v}
                            : PixelBox{std::min(d.box.x_min, u), std::min(d.box.y_min, v),
                                       std::max(d.box.x_max, u), std::max(d.box.y_max, v)};
    }
    out->detections.push_back(std::move(d));
  }
  std::stable_sort(out->detections.begin(), out->detections.end(),
                   [](const Detection& a, const Detection& b) { return a.score > b.score; });
}

}  // namespace

absl::StatusOr<VerificationOutput> VerifyCandidates(const VerificationInput& in,
                                                    std::vector<Detection> cands,
                                                    VerificationMode mode,
                                                    const VerifierOptions& o) {
  const SteadyTime t0 = Now();
  SP_RETURN_IF_ERROR(o.Validate());
  VerificationOutput out;
  if (mode == VerificationMode::kNone) {
    out.detections = std::move(cands);
    return out;
  }
  if (in.frame == nullptr) return absl::InvalidArgumentError("verification: no frame");
  if (in.threads < 1) return absl::InvalidArgumentError("verification: threads must be >= 1");
  SP_ASSIGN_OR_RETURN(const std::vector<const VerificationObject*> objs,
                      RankCandidates(in, o, &cands));
  SP_ASSIGN_OR_RETURN(std::vector<HypothesisEvidence> ev, EvaluateCandidates(in, objs, cands, o));
  const int n = static_cast<int>(cands.size());
  out.candidates = n;
  // The candidate probability: the selection's weight of each candidate.
  const std::vector<const ScoreCalibration*> cal = CalibrateCandidates(in, objs, &ev, &cands, &out);
  // Candidates the data contradicts, or that nothing supports.
  std::vector<int> alive;
  for (int i = 0; i < n; ++i) {
    const VerificationFeatures& f = ev[i].features;
    if (f.inlier_px < o.min_inlier_px || f.violation_fraction > o.max_violation_fraction) {
      ++out.contradicted;
      continue;
    }
    alive.push_back(i);
  }
  SP_ASSIGN_OR_RETURN(const std::vector<int> kept,
                      SelectCandidates(in, mode, o, alive, ev, objs, cands));
  const int W = in.frame->intrinsics.width;
  if (in.keep_candidates) RecordVerdicts(cands, alive, kept, &out);
  EmitDetections(kept, cal, ev, W, &cands, &out);
  out.ms = MsSince(t0);
  return out;
}

}  // namespace scenepose
