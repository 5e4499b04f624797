#include "workflow/evaluator.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/guard.h"
#include "core/status_macros.h"
#include "core/timing.h"
#include "io/image_io.h"

namespace scenepose {
namespace {

MeanStd Stats(const std::vector<double>& v);

/// Each trial's precision, recall and F per key (an object, an environment), reported as mean
/// and std over the trials.
template <class K>
struct PerKeyTrials {
  std::map<K, std::vector<double>> p, r, f;
  void Add(const std::map<K, PrecisionRecall>& trial, std::map<K, ObjectReport>* report) {
    for (const auto& [k, pr] : trial) {
      p[k].push_back(pr.precision());
      r[k].push_back(pr.recall());
      f[k].push_back(pr.f1());
      (*report)[k].gt = pr.gt;
      (*report)[k].predictions += pr.predictions;
    }
  }
  void Finish(std::map<K, ObjectReport>* report) {
    for (auto& [k, o] : *report) {
      o.precision = Stats(p[k]);
      o.recall = Stats(r[k]);
      o.f1 = Stats(f[k]);
    }
  }
};

MeanStd Stats(const std::vector<double>& v) {
  MeanStd m;
  if (v.empty()) return m;
  m.mean = std::accumulate(v.begin(), v.end(), 0.0) / v.size();
  double ss = 0.0;
  for (double x : v) ss += (x - m.mean) * (x - m.mean);
  m.std = v.size() > 1 ? std::sqrt(ss / (v.size() - 1)) : 0.0;
  return m;
}

/// ADD(-S) hits: ground truth instances matched (greedily by score, at most once each) by a
/// prediction of the same object whose ADD (ADD-S for symmetric objects) is below the bound.
int AddHits(const std::vector<Detection>& preds,
            const std::vector<GtInstance>& gt,
            const std::map<int, EvalModel>& models,
            const std::map<int, std::vector<Vec3f>>& sparse,
            double fraction) {
  std::vector<size_t> order(preds.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return preds[a].score > preds[b].score; });
  std::vector<char> taken(gt.size(), 0);
  int hits = 0;
  for (size_t i : order) {
    auto m = models.find(preds[i].object_id);
    if (m == models.end()) continue;
    const double bound = fraction * m->second.diameter_m;
    int best = -1;
    double best_e = bound;
    for (size_t g = 0; g < gt.size(); ++g) {
      if (taken[g] || gt[g].object_id != preds[i].object_id) continue;
      const double e =
          AddError(preds[i].pose, gt[g].pose, sparse.at(preds[i].object_id), m->second.symmetric);
      if (e < best_e) {
        best_e = e;
        best = static_cast<int>(g);
      }
    }
    if (best >= 0) {
      taken[best] = 1;
      ++hits;
    }
  }
  return hits;
}

struct SegCache {
  bool valid = false;
  LabelImage labels;
  std::vector<StageTime> timings;
};

std::string CachePath(const EvaluationOptions& o, const Pipeline& p, const BopFrameRef& ref) {
  std::string key = p.bundle().id() + "_" + p.bundle().version() + "_" +
                    (o.pipeline.empty() ? p.bundle().default_pipeline() : o.pipeline);
  for (char& c : key)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '-' && c != '.') c = '_';
  return (std::filesystem::path(o.segmentation_cache_dir) / key /
          (BopId(ref.scene_id) + "_" + BopId(ref.im_id)))
      .string();
}

bool LoadSegCache(const std::string& stem, SegCache* c) {
  std::ifstream t(stem + ".json");
  if (!t) return false;
  const nlohmann::json j = nlohmann::json::parse(t, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return false;
  auto labels = ReadLabelPng(stem + ".png");
  if (!labels.ok()) return false;
  c->labels = std::move(*labels);
  c->timings.clear();
  for (const auto& [k, v] : j.items())
    if (v.is_number()) c->timings.push_back({k, v.get<double>(), true});
  c->valid = true;
  return true;
}

void SaveSegCache(const std::string& stem, const SegCache& c) {
  std::error_code ec;
  std::filesystem::create_directories(std::filesystem::path(stem).parent_path(), ec);
  if (!WriteLabelPng(stem + ".png", c.labels).ok()) return;
  nlohmann::json j = nlohmann::json::object();
  for (const auto& st : c.timings) j[st.stage] = st.ms;
  std::ofstream(stem + ".json") << j.dump() << "\n";
}

}  // namespace

PipelineRequest EvaluationRequest(const EvaluationOptions& o,
                                  const BopFrame& f,
                                  const std::string& environment,
                                  uint64_t seed) {
  PipelineRequest req;
  req.pipeline = o.pipeline;
  req.segmentation = o.segmentation;
  req.registration = o.registration;
  req.region_dilation_px = o.region_dilation_px;
  req.recognizer = o.recognizer;
  req.verification = o.verification;
  req.support_workspace = o.support_workspace;
  req.environment = o.environment == "dataset" ? environment : o.environment;
  req.ground_truth_labels = f.labels.empty() ? nullptr : &f.labels;
  req.seed = seed;
  if (auto tg = o.targets.find({f.ref.scene_id, f.ref.im_id}); tg != o.targets.end()) {
    for (const auto& [id, n] : tg->second) {
      req.object_ids.push_back(id);
      req.instance_limits[id] = n;
    }
  }
  req.threads = o.threads;
  return req;
}

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t i =
      std::min(v.size() - 1, static_cast<size_t>(std::ceil(p * v.size())) - (p > 0 ? 1 : 0));
  return v[i];
}

namespace {

// The constant inputs of one evaluation, shared by every trial and frame.
struct EvalContext {
  const Pipeline& pipeline;
  const std::map<int, EvalModel>& models;
  const EvaluationOptions& o;
  const std::map<int, std::vector<Vec3f>>& pm;
  const std::map<int, std::vector<Vec3f>>& sparse;
  bool predicted;
};

// What EvaluateDataset accumulates over every trial and frame.
struct EvalTotals {
  std::vector<double> precision, recall, f1, add_recall, frame_ms, precision_at, recall_at, f1_at;
  std::vector<std::pair<double, bool>> scored;
  std::vector<double> seg_mb, int_mb;
  double accuracy_sum = 0.0;
  int accuracy_frames = 0;
  std::map<std::string, std::vector<double>> stage_ms;
  PerKeyTrials<int> object_trials;
  PerKeyTrials<std::string> environment_trials;
  double terr_sum = 0.0, fit_sum = 0.0, hyp_sum = 0.0, hyp_accepted_sum = 0.0, accepted_sum = 0.0;
  int64_t tp_total = 0, frame_runs = 0, cand_found = 0, cand_gt = 0;
  double cand_sum = 0.0;
};

// What one trial accumulates over its frames.
struct TrialTotals {
  PrecisionRecall pr, pr_at;
  std::map<int, PrecisionRecall> per_object;
  std::map<std::string, PrecisionRecall> per_environment;
  int add_hits = 0;
};

// P_M thinned to at most about 500 points per object, for ADD(-S).
std::map<int, std::vector<Vec3f>> SparsePoints(const std::map<int, std::vector<Vec3f>>& pm) {
  std::map<int, std::vector<Vec3f>> sparse;  // ADD(-S) on <= 500 points of P_M
  for (const auto& [id, pts] : pm) {
    const size_t step = std::max<size_t>(1, pts.size() / 500);
    for (size_t i = 0; i < pts.size(); i += step) sparse[id].push_back(pts[i]);
  }
  return sparse;
}

// Decodes the dataset's frames (the target images only, when targets are given).
absl::StatusOr<std::vector<BopFrame>> ReadFrames(const BopDataset& dataset,
                                                 const EvaluationOptions& o) {
  std::vector<BopFrame> frames;
  for (const auto& ref : dataset.frames()) {
    if (!o.targets.empty() && !o.targets.count({ref.scene_id, ref.im_id}))
      continue;  // not a target image
    SP_ASSIGN_OR_RETURN(BopFrame f, dataset.Read(ref));
    if (o.segmentation == SegmentationChoice::kGroundTruth && f.labels.empty()) {
      return absl::InvalidArgumentError(
          "segmentation groundtruth needs labels/ in the dataset (scene " +
          std::to_string(ref.scene_id) + ")");
    }
    frames.push_back(std::move(f));
  }
  return frames;
}

// Each frame's environment (its scene's scene_info.json), read once per scene.
std::vector<std::string> EnvironmentsOf(const BopDataset& dataset,
                                        const std::vector<BopFrame>& frames) {
  std::vector<std::string> environment_of(frames.size());
  std::map<int, std::string> of_scene;
  for (size_t i = 0; i < frames.size(); ++i) {
    const int scene = frames[i].ref.scene_id;
    if (!of_scene.count(scene)) of_scene[scene] = dataset.SceneInfo(scene, "environment");
    environment_of[i] = of_scene[scene];
  }
  return environment_of;
}

// Reused labels: reports the segmentation's own cost from the cache, as if it had run again.
void ReuseCachedTimings(const SegCache& cache, PipelineResult* r, double* ms) {
  for (auto& st : r->timings) {
    if (!st.segmentation) continue;
    for (const auto& c : cache.timings)
      if (c.stage == st.stage) {
        *ms += c.ms - st.ms;
        st.ms = c.ms;
      }
  }
  for (const auto& c : cache.timings) {
    bool present = false;
    for (const auto& st : r->timings) present |= st.stage == c.stage;
    if (!present) r->timings.push_back(c);
  }
}

// Runs the pipeline on one frame of trial t through its segmentation cache; ms gets its time.
absl::StatusOr<PipelineResult> RunFrame(const EvalContext& c,
                                        const BopFrame& f,
                                        const std::string& environment,
                                        int t,
                                        SegCache* cache,
                                        EvaluationReport* rep,
                                        double* ms) {
  const EvaluationOptions& o = c.o;
  PipelineRequest req = EvaluationRequest(o, f, environment, o.seed + static_cast<uint64_t>(t));
  req.want_labels = c.predicted;
  req.keep_candidates = o.candidates;
  if (c.predicted && t == 0 && !o.segmentation_cache_dir.empty()) {
    if (LoadSegCache(CachePath(o, c.pipeline, f.ref), cache)) ++rep->segmentation_cache_hits;
  }
  if (c.predicted && cache->valid) req.precomputed_labels = &cache->labels;
  const SteadyTime t0 = Now();
  // A stage that throws stops the evaluation with the frame named, not the process.
  SP_ASSIGN_OR_RETURN(PipelineResult r,
                      Guarded(absl::StrCat("scene ", f.ref.scene_id, " image ", f.ref.im_id),
                              [&] { return c.pipeline.Run(f.frame, req); }));
  *ms = MsSince(t0);
  rep->pipeline = r.pipeline;
  rep->segmentation = SegmentationName(r.segmentation);
  rep->registration = r.registration;
  rep->verification = VerificationModeName(r.verification);
  rep->recognizer = r.recognizer;
  if (c.predicted && !cache->valid) {
    cache->labels = r.labels;
    cache->timings.clear();
    for (const auto& st : r.timings)
      if (st.segmentation) cache->timings.push_back(st);
    cache->valid = true;
    if (!o.segmentation_cache_dir.empty()) SaveSegCache(CachePath(o, c.pipeline, f.ref), *cache);
  } else if (c.predicted) {
    ReuseCachedTimings(*cache, &r, ms);
  }
  return r;
}

// Adds the frame's predicted segmentation scores (first trial only) to the report.
void AddSegmentationScores(const BopFrame& f,
                           const PipelineResult& r,
                           EvalTotals* tot,
                           EvaluationReport* rep) {
  rep->has_segmentation_scores = true;
  const SegmentationCounts sc = ScoreSegmentation(r.labels, f.labels, f.frame.depth);
  rep->segmentation_scores.Add(sc);
  if (sc.points > 0) {
    tot->accuracy_sum += double(sc.correct) / sc.points;
    ++tot->accuracy_frames;
  }
}

// Matches the frame's candidates to ground truth; returns which instances some one proposed.
std::vector<char> MatchCandidates(const EvalContext& c,
                                  const PipelineResult& r,
                                  const std::vector<GtInstance>& gt,
                                  FrameMatch* m,
                                  EvalTotals* tot) {
  std::vector<char> proposed(gt.size(), 0);
  if (!c.o.candidates) return proposed;
  for (const Detection& d : r.candidates) {
    int hit = -1;
    for (size_t g = 0; g < gt.size(); ++g) {
      if (gt[g].object_id != d.object_id || !c.pm.count(d.object_id)) continue;
      if ((d.pose.translation() - gt[g].pose.translation()).norm() >
          c.models.at(d.object_id).diameter_m)
        continue;
      if (!PoseCorrect(d.pose, gt[g].pose, c.pm.at(d.object_id), c.o.criterion)) continue;
      if (hit < 0 || gt[g].visib_fract > gt[hit].visib_fract) hit = static_cast<int>(g);
    }
    m->candidate_gt.push_back(hit);
    if (hit >= 0) proposed[hit] = 1;
  }
  tot->cand_sum += static_cast<double>(r.candidates.size());
  for (char p : proposed) tot->cand_found += p;
  tot->cand_gt += static_cast<int64_t>(gt.size());
  return proposed;
}

// Per object: the frame's predictions and ground truth of that object only, into the totals.
void AddPerObject(const EvalContext& c,
                  const PipelineResult& r,
                  const std::vector<GtInstance>& gt,
                  const FrameMatch& m,
                  const std::vector<Detection>& above,
                  const FrameMatch& m_at,
                  const std::vector<char>& proposed,
                  std::map<int, PrecisionRecall>* per_object,
                  EvaluationReport* rep) {
  for (const auto& [id, model] : c.models) {
    FrameMatch om;
    for (const auto& g : gt) om.gt += g.object_id == id;
    std::vector<Detection> mine;
    for (size_t k = 0; k < r.detections.size(); ++k) {
      if (r.detections[k].object_id != id) continue;
      ++om.predictions;
      om.tp += m.matched_gt[k] >= 0;
      mine.push_back(r.detections[k]);
    }
    if (om.gt == 0 && om.predictions == 0) continue;
    (*per_object)[id].Add(om);
    ObjectReport& obj = rep->per_object[id];
    for (size_t k = 0; k < above.size(); ++k) {
      if (above[k].object_id != id) continue;
      ++obj.predictions_at;
      obj.tp_at += m_at.matched_gt[k] >= 0;
    }
    obj.add_hits += AddHits(mine, gt, c.models, c.sparse, c.o.add_fraction);
    for (size_t g = 0; g < gt.size(); ++g)
      obj.candidate_found += gt[g].object_id == id && proposed[g];
  }
}

// Runs and scores frame i of trial t.
absl::Status EvaluateFrame(const EvalContext& c,
                           const std::vector<BopFrame>& frames,
                           const std::string& environment,
                           int t,
                           size_t i,
                           SegCache* cache,
                           TrialTotals* trial,
                           EvalTotals* tot,
                           EvaluationReport* rep) {
  const EvaluationOptions& o = c.o;
  const BopFrame& f = frames[i];
  std::vector<GtInstance> gt;
  for (const auto& g : f.gt)
    if (g.visib_fract < 0 || g.visib_fract >= o.min_visib) gt.push_back(g);
  double ms = 0.0;
  SP_ASSIGN_OR_RETURN(PipelineResult r, RunFrame(c, f, environment, t, cache, rep, &ms));
  if (r.segmentation_bytes > 0) {
    tot->seg_mb.push_back(r.segmentation_bytes / 1e6);
    tot->int_mb.push_back(r.integral_image_bytes / 1e6);
  }
  tot->frame_ms.push_back(ms);
  for (const auto& st : r.timings) tot->stage_ms[st.stage].push_back(st.ms);
  if (t == 0 && r.segmentation == SegmentationChoice::kPredicted && !f.labels.empty() &&
      !r.labels.empty()) {
    AddSegmentationScores(f, r, tot, rep);
  }
  FrameMatch m = MatchFrame(r.detections, gt, c.pm, o.criterion);
  trial->pr.Add(m);
  if (!environment.empty()) trial->per_environment[environment].Add(m);
  rep->calibrated = r.calibrated;
  for (size_t k = 0; k < r.detections.size(); ++k)
    tot->scored.emplace_back(r.detections[k].score, m.matched_gt[k] >= 0);
  std::vector<Detection> above;
  for (const auto& d : r.detections)
    if (d.score >= o.operating_threshold) above.push_back(d);
  const FrameMatch m_at = MatchFrame(above, gt, c.pm, o.criterion);
  trial->pr_at.Add(m_at);
  const std::vector<char> proposed = MatchCandidates(c, r, gt, &m, tot);
  for (size_t k = 0; k < r.detections.size(); ++k) {
    if (m.matched_gt[k] < 0) continue;
    tot->terr_sum +=
        (r.detections[k].pose.translation() - gt[m.matched_gt[k]].pose.translation()).norm();
    tot->fit_sum += r.detections[k].fit_error_m;
    ++tot->tp_total;
  }
  tot->hyp_sum += static_cast<double>(r.stats.hypotheses);
  tot->hyp_accepted_sum += static_cast<double>(r.stats.hypotheses_on_accepted);
  tot->accepted_sum += static_cast<double>(r.stats.accepted);
  ++tot->frame_runs;
  trial->add_hits += AddHits(r.detections, gt, c.models, c.sparse, o.add_fraction);
  AddPerObject(c, r, gt, m, above, m_at, proposed, &trial->per_object, rep);
  if (t == 0 && o.on_frame) o.on_frame(f, r, m, gt, ms);
  if (o.progress) o.progress(t, i + 1, frames.size());
  return absl::OkStatus();
}

// Runs trial t over every frame and adds its precision, recall and F to the totals.
absl::Status RunTrial(const EvalContext& c,
                      const std::vector<BopFrame>& frames,
                      const std::vector<std::string>& environment_of,
                      int t,
                      std::vector<SegCache>* seg_cache,
                      EvalTotals* tot,
                      EvaluationReport* rep) {
  TrialTotals trial;
  for (size_t i = 0; i < frames.size(); ++i) {
    SP_RETURN_IF_ERROR(
        EvaluateFrame(c, frames, environment_of[i], t, i, &(*seg_cache)[i], &trial, tot, rep));
  }
  const PrecisionRecall& pr = trial.pr;
  const PrecisionRecall& pr_at = trial.pr_at;
  if (t == 0) rep->gt_instances = pr.gt;
  tot->precision.push_back(pr.precision());
  tot->recall.push_back(pr.recall());
  tot->f1.push_back(pr.f1());
  tot->precision_at.push_back(pr_at.precision());
  tot->recall_at.push_back(pr_at.recall());
  tot->f1_at.push_back(pr_at.f1());
  tot->add_recall.push_back(pr.gt > 0 ? static_cast<double>(trial.add_hits) / pr.gt : 1.0);
  rep->tp_per_trial.push_back(pr.tp);
  rep->predictions_per_trial.push_back(pr.predictions);
  tot->object_trials.Add(trial.per_object, &rep->per_object);
  for (auto& [id, obj] : rep->per_object) obj.trials = t + 1;
  tot->environment_trials.Add(trial.per_environment, &rep->per_environment);
  return absl::OkStatus();
}

// The report's summary figures from the totals of every trial.
void FinishReport(const std::map<int, EvalModel>& models, EvalTotals* tot, EvaluationReport* rep) {
  const int64_t tp_total = tot->tp_total, frame_runs = tot->frame_runs;
  rep->translation_error_cm = tp_total > 0 ? 100.0 * tot->terr_sum / tp_total : 0.0;
  rep->fit_error_cm = tp_total > 0 ? 100.0 * tot->fit_sum / tp_total : 0.0;
  rep->hypotheses_per_frame = frame_runs > 0 ? tot->hyp_sum / frame_runs : 0.0;
  rep->hypotheses_per_accepted_cluster = tot->accepted_sum > 0 && tot->hyp_accepted_sum > 0
                                             ? tot->hyp_accepted_sum / tot->accepted_sum
                                             : 0.0;
  rep->candidates_per_frame = frame_runs > 0 ? tot->cand_sum / frame_runs : 0.0;
  rep->candidate_recall =
      tot->cand_gt > 0 ? static_cast<double>(tot->cand_found) / tot->cand_gt : 0.0;
  rep->precision_at = Stats(tot->precision_at);
  rep->recall_at = Stats(tot->recall_at);
  rep->f1_at = Stats(tot->f1_at);
  rep->reliability = Reliability(tot->scored);
  rep->precision = Stats(tot->precision);
  rep->recall = Stats(tot->recall);
  rep->f1 = Stats(tot->f1);
  rep->add_recall = Stats(tot->add_recall);
  rep->ms_median = Percentile(tot->frame_ms, 0.5);
  rep->ms_p90 = Percentile(tot->frame_ms, 0.9);
  for (const auto& [stage, v] : tot->stage_ms) rep->stages_ms[stage] = Percentile(v, 0.5);
  const std::vector<double>& seg_mb = tot->seg_mb;
  const std::vector<double>& int_mb = tot->int_mb;
  if (!seg_mb.empty()) {
    rep->segmentation_mb_median = Percentile(seg_mb, 0.5);
    rep->segmentation_mb_max = *std::max_element(seg_mb.begin(), seg_mb.end());
    rep->integral_mb_median = Percentile(int_mb, 0.5);
    rep->integral_mb_max = *std::max_element(int_mb.begin(), int_mb.end());
  }
  rep->segmentation_accuracy =
      tot->accuracy_frames > 0 ? tot->accuracy_sum / tot->accuracy_frames : 0.0;
  tot->object_trials.Finish(&rep->per_object);
  for (auto& [id, obj] : rep->per_object) obj.name = models.at(id).name;
  tot->environment_trials.Finish(&rep->per_environment);
  for (auto& [env, e] : rep->per_environment) e.name = env;
}

}  // namespace

absl::StatusOr<EvaluationReport> EvaluateDataset(const Pipeline& pipeline,
                                                 const BopDataset& dataset,
                                                 const std::map<int, EvalModel>& models,
                                                 const EvaluationOptions& o) {
  if (o.trials < 1 || o.threads < 1)
    return absl::InvalidArgumentError("eval: trials and threads must be >= 1");
  if (models.empty()) return absl::InvalidArgumentError("eval: no models to score against (P_M)");
  const std::map<int, std::vector<Vec3f>> pm = PointsOf(models);
  const std::map<int, std::vector<Vec3f>> sparse = SparsePoints(pm);
  // Frames are decoded once and reused by every trial.
  SP_ASSIGN_OR_RETURN(const std::vector<BopFrame> frames, ReadFrames(dataset, o));
  EvaluationReport rep;
  rep.frames = static_cast<int>(frames.size());
  rep.trials = o.trials;
  rep.recognizer = RecognizerName(o.recognizer);
  rep.operating_threshold = o.operating_threshold;
  const LoadedPipeline* loaded = pipeline.Find(o.pipeline);
  if (loaded == nullptr) {
    return absl::InvalidArgumentError("eval: unknown pipeline '" + o.pipeline +
                                      "'; the bundle has " +
                                      absl::StrJoin(pipeline.bundle().pipelines(), ", "));
  }
  const bool predicted = o.segmentation == SegmentationChoice::kPredicted ||
                         (o.segmentation == SegmentationChoice::kDefault &&
                          loaded->default_segmentation() == SegmentationChoice::kPredicted);
  std::vector<SegCache> seg_cache(frames.size());
  const std::vector<std::string> environment_of = EnvironmentsOf(dataset, frames);
  const EvalContext c{pipeline, models, o, pm, sparse, predicted};
  EvalTotals tot;
  for (int t = 0; t < o.trials; ++t)
    SP_RETURN_IF_ERROR(RunTrial(c, frames, environment_of, t, &seg_cache, &tot, &rep));
  FinishReport(models, &tot, &rep);
  return rep;
}

std::string EvaluationReport::ToJson() const {
  using nlohmann::json;
  auto ms = [](const MeanStd& m) { return json{{"mean", m.mean}, {"std", m.std}}; };
  json j = {{"pipeline", pipeline},
            {"segmentation", segmentation},
            {"registration", registration},
            {"recognizer", recognizer},
            {"verification", verification},
            {"frames", frames},
            {"gt_instances", gt_instances},
            {"trials", trials},
            {"precision", ms(precision)},
            {"recall", ms(recall)},
            {"f1", ms(f1)},
            {"add_recall", ms(add_recall)},
            {"ms_per_frame", {{"median", ms_median}, {"p90", ms_p90}}},
            {"stages_ms", stages_ms},
            {"tp_per_trial", tp_per_trial},
            {"predictions_per_trial", predictions_per_trial},
            {"translation_error_cm", translation_error_cm},
            {"fit_error_cm", fit_error_cm},
            {"hypotheses_per_frame", hypotheses_per_frame},
            {"hypotheses_per_accepted_cluster", hypotheses_per_accepted_cluster}};
  j["operating_point"] = {{"score_threshold", operating_threshold},
                          {"precision", ms(precision_at)},
                          {"recall", ms(recall_at)},
                          {"f1", ms(f1_at)}};
  json bins = json::array();
  for (const auto& b : reliability.bins)
    bins.push_back({{"lo", b.lo},
                    {"hi", b.hi},
                    {"count", b.count},
                    {"mean_score", b.mean_score},
                    {"accuracy", b.accuracy}});
  j["calibration"] = {{"calibrated", calibrated},
                      {"ece", reliability.ece},
                      {"detections", reliability.detections},
                      {"bins", bins}};
  if (candidates_per_frame > 0) {
    j["candidates"] = {{"per_frame", candidates_per_frame}, {"recall", candidate_recall}};
  }
  auto group = [&ms](const ObjectReport& o) {
    return json{{"gt", o.gt},
                {"predictions", o.predictions},
                {"precision", o.predictions > 0 ? ms(o.precision) : json(nullptr)},
                {"recall", ms(o.recall)},
                {"f1", ms(o.f1)}};
  };
  const bool with_candidates = candidates_per_frame > 0;
  json per = json::object();
  for (const auto& [id, o] : per_object) {
    json& e = per[std::to_string(id)];
    e = group(o);
    e["name"] = o.name;
    const double all = static_cast<double>(o.gt) * std::max(1, o.trials);
    e["operating_point"] = {
        {"predictions", o.predictions_at},
        {"precision",
         o.predictions_at > 0 ? json(double(o.tp_at) / o.predictions_at) : json(nullptr)},
        {"recall", all > 0 ? o.tp_at / all : 0.0}};
    e["add_recall"] = all > 0 ? o.add_hits / all : 0.0;
    if (with_candidates) e["candidate_recall"] = all > 0 ? o.candidate_found / all : 0.0;
  }
  j["per_object"] = per;
  json envs = json::object();
  for (const auto& [env, o] : per_environment) envs[env] = group(o);
  if (!per_environment.empty()) j["per_environment"] = envs;
  if (has_segmentation_scores) {
    auto pr = [](const PrecisionRecall& p) {
      return json{{"precision", p.precision()}, {"recall", p.recall()}};
    };
    json seg = {{"foreground", pr(segmentation_scores.foreground)},
                {"per_class", json::object()},
                {"accuracy", segmentation_accuracy},
                {"cache_hits", segmentation_cache_hits}};
    if (segmentation_mb_max > 0) {
      seg["scratch_mb"] = {{"median", segmentation_mb_median}, {"max", segmentation_mb_max}};
      seg["integral_images_mb"] = {{"median", integral_mb_median}, {"max", integral_mb_max}};
    }
    for (const auto& [c, p] : segmentation_scores.per_class)
      seg["per_class"][std::to_string(c)] = pr(p);
    j["segmentation_scores"] = seg;
  }
  return j.dump(2);
}

}  // namespace scenepose
