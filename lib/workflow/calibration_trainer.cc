#include "workflow/calibration_trainer.h"

#include <algorithm>
#include <cmath>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "core/guard.h"
#include "core/status_macros.h"
#include "core/timing.h"
#include "eval/pose_metric.h"
#include "pipeline/pipeline.h"
#include "pipeline/pipeline_kind.h"
#include "synth/decoys.h"
#include "synth/scene_generator.h"

namespace scenepose {
namespace {

/// The bundle's objects as the scene generator places them.
std::vector<SynthObject> SceneObjects(const ModelBundle& b) {
  std::vector<SynthObject> out;
  for (const auto& o : b.objects()) {
    SynthObject s;
    s.id = o.id;
    s.name = o.name;
    s.surface = o.surface;
    if (!o.mesh.triangles.empty()) {
      s.mesh = o.mesh;
    } else {
      s.points = o.model_points.has_normals() ? o.model_points : o.surface;
    }
    out.push_back(std::move(s));
  }
  return out;
}

struct ValidationFrame {
  Frame frame;
  std::vector<GtInstance> gt;
};

// Seed streams of the validation scenes: scene s of preset p in stream k has seed
// seed * 7919 + 1000 * p + s + kStream * k (Validate keeps s and p below 1000).
constexpr uint64_t kStream = 1000000;
enum ValidationStream : uint64_t { kFit = 0, kFitDecoys = 1, kHeldOut = 2, kHeldOutDecoys = 3 };

// `scenes` scenes per preset of stream `stream`; with `decoys`, each holds decoys_per_scene of
// them and the objects lean.
absl::StatusOr<std::vector<ValidationFrame>> RenderValidation(
    const std::vector<SynthObject>& objects,
    const CalibrationTrainOptions& o,
    int scenes,
    ValidationStream stream,
    const std::vector<ClutterMesh>* decoys = nullptr) {
  std::vector<ValidationFrame> out;
  for (size_t p = 0; p < o.presets.size(); ++p) {
    SP_ASSIGN_OR_RETURN(const ScenePreset preset, ParseScenePreset(o.presets[p]));
    SceneGeneratorOptions g = SceneGeneratorOptions::ForPreset(preset);
    g.frames = o.frames;
    if (o.kinect_sensor) g.sensor = SensorOptions::KinectV1();
    const int n = static_cast<int>(objects.size());
    g.max_objects = std::min(g.max_objects, g.allow_repeats ? std::max(g.max_objects, 2) : n);
    g.min_objects = std::min(g.min_objects, g.max_objects);
    if (preset == ScenePreset::kJhuScene && g.environment.empty()) g.environment = "office_desk";
    if (decoys != nullptr) {
      // Half the preset's objects, leaving room for the decoys (a table preset fills its
      // area with objects otherwise, and only one or two decoys find a place).
      g.max_tilt_deg = o.decoy_tilt_deg;
      g.max_objects = std::max(1, g.max_objects / 2);
      g.min_objects = std::min(g.min_objects, g.max_objects);
    }
    for (int s = 0; s < scenes; ++s) {
      g.seed = o.seed * 7919 + 1000 * p + s + kStream * stream;
      if (decoys != nullptr && !decoys->empty()) {
        // The decoys in turn, so that each is in as many scenes as the next.
        const size_t n = decoys->size(), m = std::min<size_t>(n, o.decoys_per_scene);
        g.decoys.clear();
        for (size_t t = 0; t < m; ++t)
          g.decoys.push_back((*decoys)[((p * scenes + s) * m + t) % n]);
        g.decoys_per_scene = static_cast<int>(m);
      }
      SP_ASSIGN_OR_RETURN(const SceneSpec spec, GenerateScene(objects, g));
      for (int f = 0; f < g.frames; ++f) {
        SP_ASSIGN_OR_RETURN(RenderedFrame rf, RenderSceneFrame(objects, spec, f, g));
        out.push_back({std::move(rf.frame), std::move(rf.gt)});
      }
    }
  }
  return out;
}

// The validation frames of one calibration: those it is fitted on and those it is checked on.
struct FrameSets {
  std::vector<const ValidationFrame*> fit, held_out;
  int decoy_frames = 0;  ///< of `fit`
};

/// Whether `d` is correct for some ground truth instance of its object (the criterion only).
bool Correct(const Detection& d,
             const std::vector<GtInstance>& gt,
             const std::map<int, std::vector<Vec3f>>& pm,
             double diameter) {
  auto it = pm.find(d.object_id);
  if (it == pm.end()) return false;
  for (const auto& g : gt) {
    if (g.object_id != d.object_id ||
        (d.pose.translation() - g.pose.translation()).norm() > diameter)
      continue;
    if (PoseCorrect(d.pose, g.pose, it->second)) return true;
  }
  return false;
}

/// The validation candidates of `key` as CSV rows (key, correct, every feature).
absl::Status AppendSamples(const std::string& path,
                           const std::string& key,
                           const std::vector<CalibrationSample>& samples,
                           bool first) {
  std::ofstream f(path, first ? std::ios::trunc : std::ios::app);
  if (!f) return absl::InternalError("cannot write " + path);
  if (first) {
    f << "calibration,correct";
    for (const auto& n : FeatureNames()) f << ",feature_" << n;
    f << "\n";
  }
  for (const auto& s : samples) {
    f << key << "," << s.correct;
    for (double x : s.features) f << "," << x;
    f << "\n";
  }
  return f ? absl::OkStatus() : absl::InternalError("cannot write " + path);
}

}  // namespace

CalibrationOptions CalibrationTrainOptions::RobustFit() {
  CalibrationOptions o;
  o.features = RobustFeatureNames();
  o.signs = ExpectedSigns();
  o.l2 = 1.0;
  return o;
}

absl::Status CalibrationTrainOptions::Validate() const {
  if (presets.empty() || presets.size() > 999 || scenes < 1 || frames < 1 || threads < 1)
    return absl::InvalidArgumentError(
        "calibration: need 1-999 presets, scenes >= 1, frames >= 1, threads >= 1");
  if (scenes > 999 || decoy_scenes < 0 || decoy_scenes > 999 || holdout_scenes < 0 ||
      holdout_scenes > 999)
    return absl::InvalidArgumentError(
        "calibration: validation, decoy and held-out scenes must be in [0, 999] per preset");
  if (decoys_per_scene < 0 || !(decoy_tilt_deg >= 0 && decoy_tilt_deg <= 90) || min_negatives < 0)
    return absl::InvalidArgumentError(
        "calibration: need decoys_per_scene >= 0, decoy_tilt_deg in [0, 90] and "
        "min_negatives >= 0");
  for (const auto& p : presets) SP_RETURN_IF_ERROR(ParseScenePreset(p).status());
  return fit.Validate();
}

namespace {

// A validation frame's candidates after pass 1, with the explainable pixels verification needs.
struct SeenFrame {
  std::vector<Detection> candidates;
  std::vector<uint8_t> explainable;
};

// The validation ground truth and scales the candidates are labelled against.
struct ValidationTruth {
  std::map<int, std::vector<Vec3f>> pm;
  std::map<int, double> diameter;
};

// The recognisers of pipeline `name` that get a calibration of their own (PCL's excluded).
std::vector<RecognizerChoice> CalibratedRecognizers(const Pipeline& pipeline,
                                                    const std::string& name) {
  const LoadedPipeline* lp = pipeline.Find(name);
  std::vector<RecognizerChoice> recognizers =
      lp != nullptr ? lp->recognizers() : std::vector<RecognizerChoice>{};
  recognizers.erase(std::remove(recognizers.begin(), recognizers.end(), RecognizerChoice::kPcl),
                    recognizers.end());
  if (recognizers.empty()) recognizers.push_back(RecognizerChoice::kDefault);
  return recognizers;
}

// Pass 1: every candidate of every validation frame with its features, labelled.
absl::Status CollectCandidates(const Pipeline& pipeline,
                               const std::string& name,
                               RecognizerChoice rec,
                               const std::vector<const ValidationFrame*>& frames,
                               const CalibrationTrainOptions& o,
                               ValidationTruth* truth,
                               std::vector<SeenFrame>* seen,
                               std::vector<CalibrationSample>* samples,
                               std::map<int, int>* negatives = nullptr) {
  for (size_t i = 0; i < frames.size(); ++i) {
    PipelineRequest req;
    req.pipeline = name;
    req.recognizer = rec;
    req.verification = VerificationMode::kLocal;
    req.keep_candidates = true;
    req.threads = o.threads;
    req.seed = o.seed + i;
    SP_ASSIGN_OR_RETURN(PipelineResult r, Guarded(absl::StrCat("calibration frame ", i), [&] {
                          return pipeline.Run(frames[i]->frame, req);
                        }));
    for (const Detection& c : r.candidates) {
      const bool correct = Correct(c, frames[i]->gt, truth->pm, truth->diameter[c.object_id]);
      samples->push_back({c.verification_features, correct});
      if (negatives != nullptr && !correct) ++(*negatives)[c.object_id];
    }
    (*seen)[i] = {std::move(r.candidates), std::move(r.explainable)};
  }
  return absl::OkStatus();
}

// Pass 2: the global selection weighed by the candidate model, its kept detections matched.
absl::Status SelectAndMatch(const ModelBundle& bundle,
                            const std::vector<const ValidationFrame*>& frames,
                            const ScoreCalibration& staged,
                            const ValidationTruth& truth,
                            int threads,
                            std::vector<SeenFrame>* seen,
                            std::vector<CalibrationSample>* kept,
                            std::vector<std::pair<double, bool>>* scored) {
  for (size_t i = 0; i < frames.size(); ++i) {
    VerificationInput in;
    in.frame = &frames[i]->frame;
    in.explainable = (*seen)[i].explainable;
    in.objects = bundle.verification_objects();
    in.calibration = &staged;
    in.threads = threads;
    SP_ASSIGN_OR_RETURN(VerificationOutput v,
                        VerifyCandidates(in, std::move((*seen)[i].candidates),
                                         VerificationMode::kGlobal, bundle.verification().options));
    const FrameMatch m = MatchFrame(v.detections, frames[i]->gt, truth.pm);
    for (size_t k = 0; k < v.detections.size(); ++k) {
      kept->push_back(
          {ScoreCalibration::FinalFeatures(v.detections[k].score), m.matched_gt[k] >= 0});
      scored->emplace_back(v.detections[k].score, m.matched_gt[k] >= 0);
    }
  }
  return absl::OkStatus();
}

// The final model's fit: Platt scaling on the candidate's log-odds, shrunk towards the identity.
CalibrationOptions FinalFitOptions(const CalibrationOptions& fit) {
  CalibrationOptions final_fit = fit;
  final_fit.features.clear();  // the final model's one input
  final_fit.signs.clear();
  final_fit.standardise = false;
  final_fit.prior_weights = {1.0};
  final_fit.penalise_bias = true;
  final_fit.l2 = std::max(fit.l2, 1.0);
  return final_fit;
}

// The objects with fewer than `min` wrong candidates, as "3 (cereal) 0, 5 (tea) 2".
std::string FewNegatives(const ModelBundle& bundle, const std::map<int, int>& negatives, int min) {
  std::string out;
  for (const auto& obj : bundle.objects()) {
    auto it = negatives.find(obj.id);
    const int n = it == negatives.end() ? 0 : it->second;
    if (n < min) absl::StrAppend(&out, out.empty() ? "" : ", ", obj.id, " (", obj.name, ") ", n);
  }
  return out;
}

// The final scores of `calibration` on `frames` (pass 1 and 2 as in the fit).
absl::StatusOr<CalibrationCheck> CheckCalibration(const Pipeline& pipeline,
                                                  const ModelBundle& bundle,
                                                  const std::string& name,
                                                  RecognizerChoice rec,
                                                  const std::vector<const ValidationFrame*>& frames,
                                                  const ScoreCalibration& calibration,
                                                  const CalibrationTrainOptions& o,
                                                  ValidationTruth* truth) {
  std::vector<SeenFrame> seen(frames.size());
  std::vector<CalibrationSample> samples, kept;
  SP_RETURN_IF_ERROR(CollectCandidates(pipeline, name, rec, frames, o, truth, &seen, &samples));
  std::vector<std::pair<double, bool>> scored;
  SP_RETURN_IF_ERROR(
      SelectAndMatch(bundle, frames, calibration, *truth, o.threads, &seen, &kept, &scored));
  CalibrationCheck c;
  c.frames = static_cast<int>(frames.size());
  c.kept = static_cast<int>(scored.size());
  for (const auto& [score, ok] : scored) {
    c.correct_kept += ok;
    c.at_half += score >= 0.5;
    c.correct_at_half += ok && score >= 0.5;
  }
  c.ece = Reliability(scored).ece;
  return c;
}

// Fits the calibration of recogniser `rec` of pipeline `name` (first: the CSV starts over).
absl::StatusOr<PipelineCalibration> CalibrateRecognizer(
    const Pipeline& pipeline,
    const ModelBundle& bundle,
    const std::string& name,
    RecognizerChoice rec,
    const FrameSets& sets,
    const CalibrationTrainOptions& o,
    bool first,
    ValidationTruth* truth,
    const std::function<void(const std::string&)>& progress) {
  const std::string key = ModelBundle::CalibrationKey(name, RecognizerName(rec));
  const std::vector<const ValidationFrame*>& frames = sets.fit;
  const SteadyTime tp = Now();
  // Pass 1: every candidate with its features, labelled.
  std::vector<SeenFrame> seen(frames.size());
  std::vector<CalibrationSample> samples;
  PipelineCalibration pc;
  pc.pipeline = key;
  for (const auto& obj : bundle.objects()) pc.negatives[obj.id] = 0;
  SP_RETURN_IF_ERROR(
      CollectCandidates(pipeline, name, rec, frames, o, truth, &seen, &samples, &pc.negatives));
  pc.frames = static_cast<int>(frames.size());
  pc.decoy_frames = sets.decoy_frames;
  pc.candidates = static_cast<int>(samples.size());
  for (const auto& s : samples) pc.correct_candidates += s.correct;
  if (!o.samples_csv.empty()) SP_RETURN_IF_ERROR(AppendSamples(o.samples_csv, key, samples, first));
  const std::string few = FewNegatives(bundle, pc.negatives, o.min_negatives);
  if (!few.empty() || samples.empty()) {
    // E.g. a textured model whose validation candidates are all correct, or one trained from
    // the views of one side only (a partial scan with --viewpoints sensor) that finds nothing
    // in the poses validation scenes rest it in: a score fitted on that cannot tell right from
    // wrong, so the recogniser's raw score is kept.
    pc.calibrated = false;
    pc.raw_because = absl::StrCat(
        pc.candidates, " candidates (", pc.correct_candidates, " correct) in ", frames.size(),
        " validation frames, and fewer than ", o.min_negatives,
        " wrong ones (--min-negatives) of object id (name) count: ", few.empty() ? "all" : few);
    // The reason is the training report's (TrainBundle prints pc.raw_because once).
    if (progress) progress(absl::StrCat("calibration of ", key, ": not fitted (see below)"));
    return pc;
  }
  auto candidate = LogisticModel::Fit(samples, FeatureNames(), o.fit);
  if (!candidate.ok()) {
    return absl::FailedPreconditionError(
        absl::StrCat("calibration of ", key, " on ", frames.size(),
                     " validation frames: ", candidate.status().message()));
  }
  // Pass 2: the global selection weighed by the candidate model; its kept detections,
  // matched greedily like the evaluation does, give the final model.
  const ScoreCalibration staged(*candidate,
                                LogisticModel::Linear(ScoreCalibration::FinalNames(), {1.0}, 0.0));
  std::vector<CalibrationSample> kept;
  std::vector<std::pair<double, bool>> scored;
  SP_RETURN_IF_ERROR(
      SelectAndMatch(bundle, frames, staged, *truth, o.threads, &seen, &kept, &scored));
  pc.kept = static_cast<int>(kept.size());
  for (const auto& s : kept) pc.correct_kept += s.correct;
  // The final model: Platt scaling on the candidate's log-odds, shrunk towards the identity.
  const CalibrationOptions final_fit = FinalFitOptions(o.fit);
  auto final = LogisticModel::Fit(kept, ScoreCalibration::FinalNames(), final_fit);
  if (!final.ok()) {
    return absl::FailedPreconditionError(absl::StrCat("calibration of ", key,
                                                      ": the selection kept ", kept.size(),
                                                      " detections: ", final.status().message()));
  }
  pc.calibration = ScoreCalibration(*candidate, *final);
  for (auto& [s, ok] : scored) s = pc.calibration.Final(s);
  pc.ece = Reliability(scored).ece;
  if (!sets.held_out.empty()) {
    SP_ASSIGN_OR_RETURN(pc.holdout, CheckCalibration(pipeline, bundle, name, rec, sets.held_out,
                                                     pc.calibration, o, truth));
  }
  // Only the time: the figures are the training report's (TrainBundle prints them once).
  if (progress)
    progress(
        absl::StrCat("calibration of ", key, ": fitted and checked in ", MsSince(tp) / 1e3, " s"));
  return pc;
}

}  // namespace

absl::StatusOr<std::vector<PipelineCalibration>> TrainCalibration(
    const std::shared_ptr<const ModelBundle>& bundle,
    const CalibrationTrainOptions& o,
    const std::function<void(const std::string&)>& progress) {
  SP_RETURN_IF_ERROR(o.Validate());
  const Pipeline pipeline(bundle);
  // Whether pipeline `name` gets decoy scenes.
  auto wants_decoys = [&](const std::string& name) {
    const LoadedPipeline* lp = pipeline.Find(name);
    return o.decoy_scenes > 0 && o.decoys_per_scene > 0 && lp != nullptr &&
           lp->kind().calibrates_on_decoys();
  };
  bool any_decoys = false;
  for (const std::string& name : bundle->pipelines()) any_decoys = any_decoys || wants_decoys(name);
  const SteadyTime t0 = Now();
  const std::vector<SynthObject> objects = SceneObjects(*bundle);
  std::vector<ValidationFrame> fit, held_out, fit_decoys, held_out_decoys;
  SP_ASSIGN_OR_RETURN(fit, RenderValidation(objects, o, o.scenes, kFit));
  if (o.holdout_scenes > 0) {
    SP_ASSIGN_OR_RETURN(held_out, RenderValidation(objects, o, o.holdout_scenes, kHeldOut));
  }
  if (any_decoys) {
    DecoyOptions d;
    d.seed = o.seed;
    SP_ASSIGN_OR_RETURN(const std::vector<ClutterMesh> decoys, MakeDecoys(objects, d));
    SP_ASSIGN_OR_RETURN(fit_decoys,
                        RenderValidation(objects, o, o.decoy_scenes, kFitDecoys, &decoys));
    if (o.holdout_scenes > 0) {
      SP_ASSIGN_OR_RETURN(held_out_decoys,
                          RenderValidation(objects, o, o.holdout_scenes, kHeldOutDecoys, &decoys));
    }
  }
  if (progress)
    progress(absl::StrCat("calibration: ", fit.size() + fit_decoys.size(), " validation frames (",
                          fit_decoys.size(), " with decoys) and ",
                          held_out.size() + held_out_decoys.size(), " held-out frames rendered in ",
                          MsSince(t0) / 1e3, " s"));
  ValidationTruth truth;
  for (const auto& obj : bundle->objects()) {
    truth.pm[obj.id] = obj.surface.points;
    truth.diameter[obj.id] = obj.diameter_m;
  }
  auto pointers = [](const std::vector<ValidationFrame>& a, const std::vector<ValidationFrame>* b) {
    std::vector<const ValidationFrame*> out;
    for (const auto& f : a) out.push_back(&f);
    if (b != nullptr)
      for (const auto& f : *b) out.push_back(&f);
    return out;
  };
  std::vector<PipelineCalibration> out;
  for (const std::string& name : bundle->pipelines()) {
    const bool decoys = wants_decoys(name);
    FrameSets sets;
    sets.fit = pointers(fit, decoys ? &fit_decoys : nullptr);
    sets.held_out = pointers(held_out, decoys ? &held_out_decoys : nullptr);
    sets.decoy_frames = decoys ? static_cast<int>(fit_decoys.size()) : 0;
    // Each recogniser of the pipeline gets a calibration of its own (its raw score and its
    // candidates' features mean what its own validation candidates showed).
    for (const RecognizerChoice rec : CalibratedRecognizers(pipeline, name)) {
      SP_ASSIGN_OR_RETURN(PipelineCalibration pc,
                          CalibrateRecognizer(pipeline, *bundle, name, rec, sets, o, out.empty(),
                                              &truth, progress));
      out.push_back(std::move(pc));
    }
  }
  return out;
}

}  // namespace scenepose
