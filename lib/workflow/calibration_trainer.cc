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

absl::StatusOr<std::vector<ValidationFrame>> RenderValidation(
    const std::vector<SynthObject>& objects, const CalibrationTrainOptions& o) {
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
    for (int s = 0; s < o.scenes; ++s) {
      g.seed = o.seed * 7919 + 1000 * p + s;
      SP_ASSIGN_OR_RETURN(const SceneSpec spec, GenerateScene(objects, g));
      for (int f = 0; f < g.frames; ++f) {
        SP_ASSIGN_OR_RETURN(RenderedFrame rf, RenderSceneFrame(objects, spec, f, g));
        out.push_back({std::move(rf.frame), std::move(rf.gt)});
      }
    }
  }
  return out;
}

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
  if (presets.empty() || scenes < 1 || frames < 1 || threads < 1)
    return absl::InvalidArgumentError(
        "calibration: need presets, scenes >= 1, frames >= 1, threads >= 1");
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
                               const std::vector<ValidationFrame>& frames,
                               const CalibrationTrainOptions& o,
                               ValidationTruth* truth,
                               std::vector<SeenFrame>* seen,
                               std::vector<CalibrationSample>* samples) {
  for (size_t i = 0; i < frames.size(); ++i) {
    PipelineRequest req;
    req.pipeline = name;
    req.recognizer = rec;
    req.verification = VerificationMode::kLocal;
    req.keep_candidates = true;
    req.threads = o.threads;
    req.seed = o.seed + i;
    SP_ASSIGN_OR_RETURN(PipelineResult r, Guarded(absl::StrCat("calibration frame ", i), [&] {
                          return pipeline.Run(frames[i].frame, req);
                        }));
    for (const Detection& c : r.candidates) {
      samples->push_back({c.verification_features,
                          Correct(c, frames[i].gt, truth->pm, truth->diameter[c.object_id])});
    }
    (*seen)[i] = {std::move(r.candidates), std::move(r.explainable)};
  }
  return absl::OkStatus();
}

// Pass 2: the global selection weighed by the candidate model, its kept detections matched.
absl::Status SelectAndMatch(const ModelBundle& bundle,
                            const std::vector<ValidationFrame>& frames,
                            const ScoreCalibration& staged,
                            const ValidationTruth& truth,
                            int threads,
                            std::vector<SeenFrame>* seen,
                            std::vector<CalibrationSample>* kept,
                            std::vector<std::pair<double, bool>>* scored) {
  for (size_t i = 0; i < frames.size(); ++i) {
    VerificationInput in;
    in.frame = &frames[i].frame;
    in.explainable = (*seen)[i].explainable;
    in.objects = bundle.verification_objects();
    in.calibration = &staged;
    in.threads = threads;
    SP_ASSIGN_OR_RETURN(VerificationOutput v,
                        VerifyCandidates(in, std::move((*seen)[i].candidates),
                                         VerificationMode::kGlobal, bundle.verification().options));
    const FrameMatch m = MatchFrame(v.detections, frames[i].gt, truth.pm);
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

// Fits the calibration of recogniser `rec` of pipeline `name` (first: the CSV starts over).
absl::StatusOr<PipelineCalibration> CalibrateRecognizer(
    const Pipeline& pipeline,
    const ModelBundle& bundle,
    const std::string& name,
    RecognizerChoice rec,
    const std::vector<ValidationFrame>& frames,
    const CalibrationTrainOptions& o,
    bool first,
    ValidationTruth* truth,
    const std::function<void(const std::string&)>& progress) {
  const std::string key = ModelBundle::CalibrationKey(name, RecognizerName(rec));
  const SteadyTime tp = Now();
  // Pass 1: every candidate with its features, labelled.
  std::vector<SeenFrame> seen(frames.size());
  std::vector<CalibrationSample> samples;
  SP_RETURN_IF_ERROR(CollectCandidates(pipeline, name, rec, frames, o, truth, &seen, &samples));
  PipelineCalibration pc{key, ScoreCalibration(LogisticModel(), LogisticModel())};
  pc.frames = static_cast<int>(frames.size());
  pc.candidates = static_cast<int>(samples.size());
  for (const auto& s : samples) pc.correct_candidates += s.correct;
  if (samples.empty()) {
    // E.g. a textured model trained from the views of one side only (a partial scan with
    // --viewpoints sensor): in validation scenes it rests in poses those views never saw.
    return absl::FailedPreconditionError(absl::StrCat(
        "calibration of ", key, ": not one candidate in ", frames.size(),
        " rendered validation frames, so there is nothing to fit a score on; train with "
        "--no-calibration to keep the recogniser's raw scores, or give the pipeline views "
        "of every side of its objects"));
  }
  if (!o.samples_csv.empty()) SP_RETURN_IF_ERROR(AppendSamples(o.samples_csv, key, samples, first));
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
  if (progress) {
    progress(absl::StrCat("calibration of ", key, ": ", pc.candidates, " candidates (",
                          pc.correct_candidates, " correct), ", pc.kept, " kept (", pc.correct_kept,
                          " correct), ECE ", pc.ece, " on the ", pc.frames, " validation frames; ",
                          MsSince(tp) / 1e3, " s"));
  }
  return pc;
}

}  // namespace

absl::StatusOr<std::vector<PipelineCalibration>> TrainCalibration(
    const std::shared_ptr<const ModelBundle>& bundle,
    const CalibrationTrainOptions& o,
    const std::function<void(const std::string&)>& progress) {
  SP_RETURN_IF_ERROR(o.Validate());
  const SteadyTime t0 = Now();
  SP_ASSIGN_OR_RETURN(std::vector<ValidationFrame> frames,
                      RenderValidation(SceneObjects(*bundle), o));
  if (progress)
    progress(absl::StrCat("calibration: ", frames.size(), " validation frames rendered in ",
                          MsSince(t0) / 1e3, " s"));
  ValidationTruth truth;
  for (const auto& obj : bundle->objects()) {
    truth.pm[obj.id] = obj.surface.points;
    truth.diameter[obj.id] = obj.diameter_m;
  }
  const Pipeline pipeline(bundle);
  std::vector<PipelineCalibration> out;
  for (const std::string& name : bundle->pipelines()) {
    // Each recogniser of the pipeline gets a calibration of its own (its raw score and its
    // candidates' features mean what its own validation candidates showed).
    for (const RecognizerChoice rec : CalibratedRecognizers(pipeline, name)) {
      SP_ASSIGN_OR_RETURN(PipelineCalibration pc,
                          CalibrateRecognizer(pipeline, *bundle, name, rec, frames, o, out.empty(),
                                              &truth, progress));
      out.push_back(std::move(pc));
    }
  }
  return out;
}

}  // namespace scenepose
