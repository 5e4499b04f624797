// scenepose-eval: runs a pipeline in-process over a BOP dataset and scores it with the seeds'
// protocol (see ../shared/DESIGN.md, Evaluation), over several seeded trials.
#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <thread>

#include "eval/overlay.h"
#include "io/image_io.h"
#include "model/model_bundle.h"
#include "pipelines/registry.h"
#include "tool_common.h"
#include "verification/calibration.h"
#include "workflow/evaluator.h"
#include "workflow/fusion_eval.h"
#include "workflow/pose_scoring.h"

namespace fs = std::filesystem;
using namespace scenepose;

namespace {

std::map<int, EvalModel> ModelsFromBundle(const ModelBundle& b) {
  std::map<int, EvalModel> out;
  for (const auto& o : b.objects()) {
    EvalModel m;
    m.name = o.name;
    m.points = o.surface.points;
    m.diameter_m = o.diameter_m;
    m.symmetric = o.symmetric;
    m.mesh = o.mesh;
    out[o.id] = std::move(m);
  }
  return out;
}

std::string Pm(const MeanStd& m) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.3f +- %.3f", m.mean, m.std);
  return buf;
}

void PrintTable(const EvaluationReport& r, const std::string& dataset, uint64_t seed) {
  std::printf(
      "scenepose-eval: pipeline %s, segmentation %s, registration %s, recognizer %s, verification "
      "%s\n",
      r.pipeline.c_str(), r.segmentation.c_str(), r.registration.c_str(), r.recognizer.c_str(),
      r.verification.c_str());
  std::printf("dataset %s: %d frames, %d ground-truth instances; %d trial(s) from seed %lu\n\n",
              dataset.c_str(), r.frames, r.gt_instances, r.trials,
              static_cast<unsigned long>(seed));
  std::printf("%-22s %-16s %-16s %-16s %-16s\n", "", "precision", "recall", "F1", "ADD(-S) recall");
  // No detection at all (in every trial, or above the threshold): precision is undefined, not 1.
  int predictions = 0, predictions_at = 0;
  for (int n : r.predictions_per_trial) predictions += n;
  for (const auto& [id, o] : r.per_object) predictions_at += o.predictions_at;
  std::printf("%-22s %-16s %-16s %-16s %-16s\n", "overall",
              predictions > 0 ? Pm(r.precision).c_str() : "-", Pm(r.recall).c_str(),
              Pm(r.f1).c_str(), Pm(r.add_recall).c_str());
  char at[32];
  std::snprintf(at, sizeof at, "score >= %.2f", r.operating_threshold);
  std::printf("%-22s %-16s %-16s %-16s\n", at,
              predictions_at > 0 ? Pm(r.precision_at).c_str() : "-", Pm(r.recall_at).c_str(),
              Pm(r.f1_at).c_str());
  for (const auto& [id, o] : r.per_object) {
    const std::string name = std::to_string(id) + " " + o.name + " (" + std::to_string(o.gt) + ")";
    // No detection of the object at all: its precision is undefined, not 1.
    const std::string precision = o.predictions > 0 ? Pm(o.precision) : "-";
    std::printf("  %-20s %-16s %-16s %-16s\n", name.c_str(), precision.c_str(),
                Pm(o.recall).c_str(), Pm(o.f1).c_str());
  }
  {
    char head[48];
    std::snprintf(head, sizeof head, "P@%.2f", r.operating_threshold);
    std::printf("per object, pooled over trials: %-8s %-8s %-8s %-10s\n", head, "R@", "ADD(-S)",
                r.candidates_per_frame > 0 ? "candidates" : "");
    for (const auto& [id, o] : r.per_object) {
      const double all = static_cast<double>(o.gt) * std::max(1, o.trials);
      char p[16] = "-", c[16] = "";
      if (o.predictions_at > 0)
        std::snprintf(p, sizeof p, "%.3f", double(o.tp_at) / o.predictions_at);
      if (r.candidates_per_frame > 0)
        std::snprintf(c, sizeof c, "%.3f", all > 0 ? o.candidate_found / all : 0.0);
      const std::string name = std::to_string(id) + " " + o.name;
      std::printf("  %-29s %-8s %-8.3f %-8.3f %-10s\n", name.c_str(), p,
                  all > 0 ? o.tp_at / all : 0.0, all > 0 ? o.add_hits / all : 0.0, c);
    }
  }
  if (!r.per_environment.empty()) std::printf("per environment (ground truth):\n");
  for (const auto& [env, o] : r.per_environment) {
    const std::string name = env + " (" + std::to_string(o.gt) + ")";
    const std::string precision = o.predictions > 0 ? Pm(o.precision) : "-";
    std::printf("  %-20s %-16s %-16s %-16s\n", name.c_str(), precision.c_str(),
                Pm(o.recall).c_str(), Pm(o.f1).c_str());
  }
  std::printf("\nscores: %s; expected calibration error %.3f over %d detections (10 bins)\n",
              r.calibrated ? "calibrated probabilities" : "raw (not calibrated)", r.reliability.ece,
              r.reliability.detections);
  if (r.has_segmentation_scores) {
    const auto& sc = r.segmentation_scores;
    std::printf("\nsegmentation: accuracy %.3f (mean over frames), foreground P %.3f R %.3f",
                r.segmentation_accuracy, sc.foreground.precision(), sc.foreground.recall());
    for (const auto& [c, p] : sc.per_class)
      std::printf("; class %d P %.3f R %.3f", c, p.precision(), p.recall());
    std::printf("\n");
    if (r.segmentation_mb_max > 0) {
      std::printf(
          "segmentation scratch per request: median %.1f MB (max %.1f), of which integral images "
          "%.1f MB (max %.1f)\n",
          r.segmentation_mb_median, r.segmentation_mb_max, r.integral_mb_median, r.integral_mb_max);
    }
  }
  std::printf(
      "\ntrue positives: translation error %.2f cm, fit error %.2f cm (mean); pose hypotheses %.1f "
      "per frame",
      r.translation_error_cm, r.fit_error_cm, r.hypotheses_per_frame);
  if (r.hypotheses_per_accepted_cluster > 0)
    std::printf(", %.2f per accepted cluster", r.hypotheses_per_accepted_cluster);
  std::printf("\n");
  if (r.candidates_per_frame > 0) {
    std::printf(
        "candidates before verification: %.1f per frame, finding %.3f of the ground truth\n",
        r.candidates_per_frame, r.candidate_recall);
  }
  std::printf("\ntime per frame: median %.0f ms, p90 %.0f ms; stage medians:", r.ms_median,
              r.ms_p90);
  for (const auto& [stage, ms] : r.stages_ms) std::printf(" %s %.0f ms", stage.c_str(), ms);
  std::printf("\n");
}

std::vector<OverlayItem> OverlayItems(const PipelineResult& r,
                                      const FrameMatch& m,
                                      const std::vector<GtInstance>& gt,
                                      const std::map<int, EvalModel>& models) {
  std::vector<OverlayItem> items;
  std::vector<char> found(gt.size(), 0);
  for (size_t k = 0; k < r.detections.size(); ++k) {
    const auto& d = r.detections[k];
    char text[96];
    std::snprintf(text, sizeof text, "%d %s %.2f", d.object_id, d.object_name.c_str(), d.score);
    const bool ok = m.matched_gt[k] >= 0;
    if (ok) found[m.matched_gt[k]] = 1;
    items.push_back(
        {d.object_id, d.pose, ok ? OverlayItem::Kind::kCorrect : OverlayItem::Kind::kWrong, text});
  }
  for (size_t g = 0; g < gt.size(); ++g) {
    if (found[g]) continue;
    const auto it = models.find(gt[g].object_id);
    items.push_back({gt[g].object_id, gt[g].pose, OverlayItem::Kind::kMissed,
                     std::to_string(gt[g].object_id) + " " +
                         (it != models.end() ? it->second.name : "") + " missed"});
  }
  return items;
}

/// --score-poses: the poses' features and probabilities as CSV, and a summary per kind.
int ScorePosesCommand(const Pipeline& pipeline,
                      const BopDataset& dataset,
                      const std::map<int, EvalModel>& models,
                      const std::string& source,
                      const PerturbationOptions& perturb,
                      const PoseScoringOptions& so,
                      const std::string& out_path) {
  auto poses =
      source == "gt" ? GroundTruthAndPerturbations(dataset, perturb) : PosesFromResults(source);
  if (!poses.ok()) {
    spdlog::error("{}", poses.status().ToString());
    return 1;
  }
  auto scored = ScorePoses(pipeline, dataset, models, *poses, so);
  if (!scored.ok()) {
    spdlog::error("{}", scored.status().ToString());
    return 1;
  }
  if (!out_path.empty()) {
    std::ofstream out(out_path);
    out << "scene_id,im_id,obj_id,kind,gt_visib,correct,recognizer,raw_score,candidate_probability,"
           "probability,"
           "calibrated,verdict,R,t";
    for (const auto& n : FeatureNames()) out << ",feature_" << n;
    out << "\n";
    for (const auto& s : *scored) {
      out << s.input.scene_id << "," << s.input.im_id << "," << s.candidate.object_id << ","
          << s.input.kind << "," << s.gt_visib << "," << s.correct << "," << s.candidate.recognizer
          << "," << s.candidate.raw_score << "," << s.candidate.score << "," << s.probability << ","
          << s.calibrated << "," << s.verdict << "," << BopPoseFields(s.candidate.pose);
      for (double x : s.candidate.verification_features) out << "," << x;
      out << "\n";
    }
    if (!out) {
      spdlog::error("cannot write {}", out_path);
      return 1;
    }
    spdlog::info("wrote {} ({} poses)", out_path, scored->size());
  }
  // Per kind: how many, the mean probability and the share at or above 0.5; a perturbation
  // also against the ground-truth pose it came from.
  std::map<std::string, std::vector<double>> by_kind;
  std::map<std::pair<std::pair<int, int>, int>, double> gt_probability;
  for (const auto& s : *scored) {
    by_kind[s.input.kind].push_back(s.probability);
    if (s.input.kind == "gt")
      gt_probability[{{s.input.scene_id, s.input.im_id}, s.input.gt_index}] = s.probability;
  }
  std::printf("scored %zu poses (%s, recognizer %s):\n", scored->size(), source.c_str(),
              scored->empty() ? "-" : scored->front().candidate.recognizer.c_str());
  for (const auto& [kind, v] : by_kind) {
    int high = 0;
    double sum = 0;
    for (double p : v) {
      high += p >= 0.5;
      sum += p;
    }
    std::printf("  %-8s %5zu poses, mean probability %.3f, %5.1f %% at >= 0.5\n", kind.c_str(),
                v.size(), sum / std::max<size_t>(1, v.size()),
                100.0 * high / std::max<size_t>(1, v.size()));
  }
  int below = 0, perturbed = 0;
  for (const auto& s : *scored) {
    if (s.input.kind != "moved" && s.input.kind != "turned") continue;
    ++perturbed;
    auto it = gt_probability.find({{s.input.scene_id, s.input.im_id}, s.input.gt_index});
    below += it != gt_probability.end() && s.probability < it->second;
  }
  if (perturbed > 0) {
    std::printf("  perturbations scoring below their ground truth: %d of %d (%.1f %%)\n", below,
                perturbed, 100.0 * below / perturbed);
  }
  return 0;
}

int FuseCommand(const Pipeline& pipeline,
                const BopDataset& dataset,
                const std::map<int, EvalModel>& models,
                EvaluationOptions o,
                const FusionEvaluationOptions& fo,
                const std::string& json_path,
                const std::string& fit_path) {
  const auto start = std::chrono::steady_clock::now();
  o.progress = [&](int, size_t done, size_t total) {
    const double s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::fprintf(stderr, "\r[fuse] frame %zu/%zu, %.1f frames/s   ", done, total,
                 done / std::max(1e-9, s));
  };
  auto rep = EvaluateFusion(pipeline, dataset, models, o, fo);
  std::fprintf(stderr, "\n");
  if (!rep.ok()) {
    spdlog::error("{}", rep.status().ToString());
    return 1;
  }
  std::printf("fusion: %d sequences, %d frames, operating threshold %.2f\n", rep->sequences,
              rep->frames, rep->operating_threshold);
  std::printf("%-8s %9s %9s %9s %12s\n", "views", "P", "R", "gt", "t err mm");
  for (size_t i = 0; i < rep->views.size(); ++i) {
    std::printf("%-8d %9.3f %9.3f %9d %12.2f\n", rep->views[i], rep->precision[i], rep->recall[i],
                rep->gt_instances[i], rep->translation_error_m[i] * 1e3);
  }
  std::printf("%-8s %9.3f %9.3f %9s %12.2f\n", "single", rep->single_view_precision,
              rep->single_view_recall, "", rep->single_view_translation_error_m * 1e3);
  std::printf(
      "fusion ms per frame: median %.2f, p90 %.2f (pipeline median %.0f); removed on free space: "
      "%d (%d of them correct); "
      "ECE of fused probabilities %.3f over %d instances\n",
      rep->fusion_ms_median, rep->fusion_ms_p90, rep->pipeline_ms_median, rep->removed_free_space,
      rep->removed_free_space_correct, rep->reliability.ece, rep->reliability.detections);
  if (!json_path.empty()) {
    std::ofstream(json_path) << rep->ToJson() << "\n";
    spdlog::info("wrote {}", json_path);
  }
  if (!fit_path.empty()) {
    auto m = FitFusionCalibration(rep->samples);
    if (!m.ok()) {
      spdlog::error("{}", m.status().ToString());
      return 1;
    }
    std::ofstream out(fit_path);
    out << m->ToJson() << "\n";
    if (!out) {
      spdlog::error("cannot write {}", fit_path);
      return 1;
    }
    spdlog::info("wrote {} (fitted on {} instances, {} correct)", fit_path, m->samples(),
                 m->positives());
  }
  return 0;
}

// Every flag of scenepose-eval, with its default.
struct EvalFlags {
  std::string log_level = "info", dataset_dir, split, bundle_dir, json_path, csv_path, overlays;
  EvaluationOptions o;
  std::string segmentation, registration, recognizer, verification;
  tools::WorkspaceFlags workspace;
  std::string candidates_csv, reliability_png, targets_path;
  bool use_targets = false;
  std::string score_poses, score_out;
  PerturbationOptions perturb;
  bool fuse = false;
  FusionEvaluationOptions fuse_o;
  std::string fuse_fit, fuse_calibration;
};

// Declares the dataset, bundle and pipeline choice flags.
void AddInputFlags(CLI::App& app, EvalFlags* f) {
  EvaluationOptions& o = f->o;
  app.add_option("--dataset", f->dataset_dir, "BOP root (models/ + splits) or one split folder")
      ->required();
  app.add_option("--split", f->split, "split of a BOP root (default: test, or the only one)");
  app.add_option("--models", f->bundle_dir, "model bundle (from scenepose-train)")->required();
  app.add_option("--pipeline", o.pipeline, "pipeline (default: the bundle's)");
  app.add_option(
      "--segmentation-cache", o.segmentation_cache_dir,
      "store / reuse predicted segmentations here (runs that change only seed or registration)");
  app.add_option(
         "--segmentation", f->segmentation,
         "none | groundtruth | predicted | foreground (hierarchical: every class over the "
         "foreground stage's "
         "output) (default: the pipeline's; baseline: none, midlevel and hierarchical: predicted)")
      ->check(CLI::IsMember({"", "none", "groundtruth", "predicted", "foreground"}));
  app.add_option(
      "--registration", f->registration,
      "one of the pipeline's (" + RegisteredRegistrations() +
          "); default: the pipeline's (baseline B, midlevel and textured: the bundle's, GO / "
          "SORSAC)");
  app.add_option("--region-dilation", o.region_dilation_px,
                 "grow predicted class regions by N px before registration (-1: the bundle's; 0: "
                 "the paper)")
      ->capture_default_str();
  app.add_option("--recognizer", f->recognizer,
                 "orr (ObjRecRANSAC, ours) | ppf (point-pair features) | union (orr and ppf) | pcl "
                 "(PCL 1.13's "
                 "ObjRecRANSAC); default: the pipeline's")
      ->check(CLI::IsMember({"", "orr", "pcl", "ppf", "union"}));
  app.add_option("--verification", f->verification,
                 "none (the recogniser's output, raw scores) | local | global (ours, default) | "
                 "pcl-go | pcl-papazov")
      ->check(CLI::IsMember({"", "none", "local", "global", "pcl-go", "pcl-papazov"}));
}

// Declares the workspace, environment, trial and scoring criterion flags.
void AddTrialFlags(CLI::App& app, EvalFlags* f) {
  EvaluationOptions& o = f->o;
  tools::AddWorkspaceFlags(app, &f->workspace);
  app.add_option("--environment", o.environment,
                 "hierarchical: the environment of the frames: NAME, dataset (each scene's "
                 "scene_info.json), or empty "
                 "(the pipeline chooses it from the colours)");
  app.add_option("--trials", o.trials, "seeded trials (mean and std reported)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--seed", o.seed, "seed of the first trial; trial t uses seed + t")
      ->capture_default_str();
  o.threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  app.add_option("--threads", o.threads, "threads per frame")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--min-visib", o.min_visib,
                 "count ground truth with visib_fract >= this (0: all labelled poses)")
      ->capture_default_str();
  app.add_option("--delta-d", o.criterion.delta_d_m, "delta_D of ISRR'15 Eq. 8, metres")
      ->capture_default_str();
  app.add_option("--r-d", o.criterion.r_d, "R_D of ISRR'15 Eq. 8")->capture_default_str();
}

// Declares the output, targets and candidate flags.
void AddOutputFlags(CLI::App& app, EvalFlags* f) {
  app.add_option("--json", f->json_path, "write the report as JSON here");
  app.add_option("--csv", f->csv_path, "write BOP results (first trial) here");
  app.add_option("--overlays", f->overlays, "write one overlay PNG per frame (first trial) here");
  app.add_option("--reliability", f->reliability_png,
                 "write the reliability diagram of the scores (PNG) here");
  app.add_option("--operating-threshold", f->o.operating_threshold,
                 "also report P / R / F of the detections scoring at least this")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_flag("--targets", f->use_targets,
               "BOP's 'which objects are present' hint: run only the target images, each asked for "
               "its objects "
               "with their instance counts (ROOT/test_targets_bop19.json, or --targets-file)");
  app.add_option("--targets-file", f->targets_path, "a BOP test targets file (implies --targets)");
  app.add_option("--candidates-csv", f->candidates_csv,
                 "keep every candidate before verification: report how many ground truth instances "
                 "some candidate "
                 "finds, and write one row per candidate (first trial: features, scores, verdict, "
                 "correct) here");
}

// Declares the --score-poses flags.
void AddScorePosesFlags(CLI::App& app, EvalFlags* f) {
  app.add_option("--score-poses", f->score_poses,
                 "score given poses instead of recognising: a BOP results CSV, or 'gt' for the "
                 "dataset's ground truth "
                 "(visib >= --min-visib) with --moved / --turned perturbations of each; the same "
                 "verification and "
                 "calibration as candidates get, the recognizer's raw score for each pose");
  app.add_option("--score-out", f->score_out,
                 "with --score-poses: one CSV row per pose (features, probabilities)");
  app.add_option("--moved", f->perturb.moved_per_pose,
                 "with --score-poses gt: copies moved by 2 cm per pose")
      ->capture_default_str();
  app.add_option("--turned", f->perturb.turned_per_pose,
                 "with --score-poses gt: copies turned by 15 degrees per pose")
      ->capture_default_str();
}

// Declares the --fuse flags.
void AddFuseFlags(CLI::App& app, EvalFlags* f) {
  FusionEvaluationOptions& fuse_o = f->fuse_o;
  app.add_flag("--fuse", f->fuse,
               "score multi-view fusion: each scene is one camera sequence (frames with cam_R_w2c "
               "/ cam_t_w2c, "
               "in im_id order), fused by one scene per sequence and scored in the world frame "
               "after --fuse-views "
               "views, beside the same frames' own detections (JSON key fusion)");
  app.add_option("--fuse-views", fuse_o.views,
                 "with --fuse: score the fused scene after this many views (ascending)")
      ->capture_default_str();
  app.add_option("--fuse-prior", fuse_o.fusion.prior, "with --fuse: FusionOptions::prior")
      ->capture_default_str();
  app.add_option("--fuse-free-space-fraction", fuse_o.fusion.free_space_fraction,
                 "with --fuse: FusionOptions::free_space_fraction")
      ->capture_default_str();
  app.add_option("--fuse-refine-iterations", fuse_o.fusion.refine_iterations,
                 "with --fuse: FusionOptions::refine_iterations (0: no joint refinement)")
      ->capture_default_str();
  app.add_option(
         "--fuse-camera-iterations", fuse_o.fusion.camera_iterations,
         "with --fuse: FusionOptions::camera_iterations (0: the reported camera poses as they are)")
      ->capture_default_str();
  app.add_option("--fuse-fit", f->fuse_fit,
                 "with --fuse: fit the fused probability (logistic regression on "
                 "FusionFeatureNames()) on these "
                 "sequences and write it here (JSON, for --fuse-calibration and scenepose-server "
                 "--fusion-calibration)");
  app.add_option("--fuse-calibration", f->fuse_calibration,
                 "with --fuse: the fused probability's model (from --fuse-fit)");
}

// Declares every flag of scenepose-eval, in the order --help lists them.
void AddEvalFlags(CLI::App& app, EvalFlags* f) {
  tools::AddLogFlag(app, &f->log_level);
  AddInputFlags(app, f);
  AddTrialFlags(app, f);
  AddOutputFlags(app, f);
  AddScorePosesFlags(app, f);
  AddFuseFlags(app, f);
}

// Parses the segmentation, recognizer and verification choices into `o`; false (logged) when
// one does not parse.
bool ParseChoices(const EvalFlags& f, EvaluationOptions* o) {
  // The choices are parsed once, here (CLI11 has checked their spelling).
  auto seg = ParseSegmentation(f.segmentation);
  auto rec = ParseRecognizer(f.recognizer);
  for (const absl::Status& st : {seg.status(), rec.status()}) {
    if (!st.ok()) {
      spdlog::error("{}", st.ToString());
      return false;
    }
  }
  o->segmentation = *seg;
  o->registration = f.registration;  // checked against the pipeline's when it runs
  o->recognizer = *rec;
  if (!f.verification.empty()) {
    auto v = ParseVerificationMode(f.verification);
    if (!v.ok()) {
      spdlog::error("{}", v.status().ToString());
      return false;
    }
    o->verification = *v;
  }
  return true;
}

// The models to score against: the dataset's models/, else the bundle's surfaces; false
// (logged) when the dataset's do not load.
bool LoadScoringModels(const BopDataset& dataset,
                       const ModelBundle& bundle,
                       std::map<int, EvalModel>* models) {
  if (!dataset.models_dir().empty()) {
    auto m = LoadEvalModels(dataset.models_dir());
    if (!m.ok()) {
      spdlog::error("{}", m.status().ToString());
      return false;
    }
    *models = *std::move(m);
  } else {
    spdlog::info("dataset has no models/: scoring against the bundle's surfaces");
    *models = ModelsFromBundle(bundle);
  }
  return true;
}

// Reads the BOP targets file (--targets-file, or the split's) into o->targets; false (logged)
// when it does not read.
bool LoadTargets(const EvalFlags& f, const BopDataset& dataset, EvaluationOptions* o) {
  std::string targets_path = f.targets_path;
  if (targets_path.empty()) {
    targets_path = (fs::path(dataset.split_dir()).parent_path() /
                    (fs::path(dataset.split_dir()).filename().string() + "_targets_bop19.json"))
                       .string();
  }
  auto t = ReadBopTargets(targets_path);
  if (!t.ok()) {
    spdlog::error("{}", t.status().ToString());
    return false;
  }
  for (const auto& e : *t) o->targets[{e.scene_id, e.im_id}][e.obj_id] = e.inst_count;
  spdlog::info("targets: {} entries for {} images from {}", t->size(), o->targets.size(),
               targets_path);
  return true;
}

// Opens the --candidates-csv file and writes its header; false (logged) when it cannot.
bool OpenCandidatesCsv(const std::string& path, std::ofstream* out) {
  std::ofstream& cand_out = *out;
  cand_out.open(path);
  if (!cand_out) {
    spdlog::error("cannot write {}", path);
    return false;
  }
  cand_out << "scene_id,im_id,obj_id,recognizer,raw_score,score,verdict,correct,gt_visib,R,t";
  for (const auto& n : FeatureNames()) cand_out << ",feature_" << n;  // raw_score is a feature too
  cand_out << "\n";
  return true;
}

// Writes one --candidates-csv row per candidate of a frame, while the stream is good.
void WriteCandidateRows(std::ostream& cand_out,
                        const BopFrame& f,
                        const PipelineResult& r,
                        const FrameMatch& m,
                        const std::vector<GtInstance>& gt) {
  for (size_t c = 0; c < r.candidates.size() && cand_out; ++c) {
    const Detection& d = r.candidates[c];
    const int g = c < m.candidate_gt.size() ? m.candidate_gt[c] : -1;
    cand_out << f.ref.scene_id << "," << f.ref.im_id << "," << d.object_id << "," << d.recognizer
             << "," << d.raw_score << "," << d.score << ","
             << (c < r.candidate_verdicts.size() ? r.candidate_verdicts[c] : "") << "," << (g >= 0)
             << "," << (g >= 0 ? gt[g].visib_fract : -1.0) << "," << BopPoseFields(d.pose);
    for (double x : d.verification_features) cand_out << "," << x;
    cand_out << "\n";
  }
}

// Writes a frame's overlay PNG into `overlays` (a warning when it cannot).
void WriteFrameOverlay(const std::string& overlays,
                       const BopFrame& f,
                       const PipelineResult& r,
                       const FrameMatch& m,
                       const std::vector<GtInstance>& gt,
                       const std::map<int, EvalModel>& models) {
  const bool segments = r.segmentation == SegmentationChoice::kPredicted;
  auto img =
      DrawOverlay(f.frame, OverlayItems(r, m, gt, models), models, segments ? &r.labels : nullptr);
  const std::string path =
      (fs::path(overlays) / (BopId(f.ref.scene_id) + "_" + BopId(f.ref.im_id) + ".png")).string();
  if (!img.ok() || !WriteColorPng(path, *img).ok())
    spdlog::warn("could not write overlay {}", path);
}

// Writes the reliability diagram, the JSON report and the BOP results CSV that were asked
// for; 1 (logged) when one cannot be written.
int WriteReportFiles(const EvalFlags& f,
                     const EvaluationReport& report,
                     const std::vector<BopResult>& rows) {
  if (!f.reliability_png.empty()) {
    const std::string title = report.pipeline + " " + report.registration + ", verification " +
                              report.verification +
                              (report.calibrated ? ", calibrated" : ", raw scores") + ": " +
                              fs::path(f.dataset_dir).filename().string();
    if (auto s =
            WriteColorPng(f.reliability_png, DrawReliabilityDiagram(report.reliability, title));
        !s.ok()) {
      spdlog::error("{}", s.ToString());
      return 1;
    }
    spdlog::info("wrote {}", f.reliability_png);
  }
  if (!f.json_path.empty()) {
    std::ofstream(f.json_path) << report.ToJson() << "\n";
    spdlog::info("wrote {}", f.json_path);
  }
  if (!f.csv_path.empty()) {
    if (auto s = WriteBopResultsCsv(f.csv_path, rows); !s.ok()) {
      spdlog::error("{}", s.ToString());
      return 1;
    }
    spdlog::info("wrote {} ({} rows)", f.csv_path, rows.size());
  }
  return 0;
}

// The evaluation proper: runs the pipeline over the dataset's frames in every trial, with
// progress, overlays and candidate rows, then prints and writes the report.
int EvaluateCommand(const EvalFlags& f,
                    EvaluationOptions o,
                    const std::shared_ptr<const ModelBundle>& bundle,
                    const BopDataset& dataset,
                    const std::map<int, EvalModel>& models) {
  if (!f.overlays.empty()) fs::create_directories(f.overlays);
  o.candidates = !f.candidates_csv.empty();
  std::ofstream cand_out;
  if (o.candidates && !OpenCandidatesCsv(f.candidates_csv, &cand_out)) return 1;
  std::vector<BopResult> rows;
  const auto start = std::chrono::steady_clock::now();
  const size_t total = dataset.frames().size() * o.trials;
  o.progress = [&](int t, size_t done, size_t per_trial) {
    const size_t all = t * per_trial + done;
    const double s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double rate = all / std::max(1e-9, s);
    const int left = static_cast<int>((total - all) / std::max(1e-9, rate));
    std::fprintf(stderr, "\r[trial %d/%d] frame %zu/%zu, %.1f frames/s, %d:%02d left   ", t + 1,
                 o.trials, done, per_trial, rate, left / 60, left % 60);
    if (all == total) std::fprintf(stderr, "\n");
  };
  o.on_frame = [&](const BopFrame& fr, const PipelineResult& r, const FrameMatch& m,
                   const std::vector<GtInstance>& gt, double ms) {
    for (const auto& d : r.detections)
      rows.push_back({fr.ref.scene_id, fr.ref.im_id, d.object_id, d.score, d.pose, ms / 1e3});
    WriteCandidateRows(cand_out, fr, r, m, gt);
    if (f.overlays.empty()) return;
    WriteFrameOverlay(f.overlays, fr, r, m, gt, models);
  };
  auto report = EvaluateDataset(Pipeline(bundle), dataset, models, o);
  if (!report.ok()) {
    std::fprintf(stderr, "\n");
    spdlog::error("{}", report.status().ToString());
    return 1;
  }
  PrintTable(*report, f.dataset_dir, o.seed);
  return WriteReportFiles(f, *report, rows);
}

// Runs scenepose-eval with its parsed flags: loads the bundle, the dataset and its models,
// then scores poses, fuses or evaluates.
int RunEval(const EvalFlags& f) {
  EvaluationOptions o = f.o;
  FusionEvaluationOptions fuse_o = f.fuse_o;
  if (!f.fuse_calibration.empty()) {
    auto m = ReadFusionCalibration(f.fuse_calibration);
    if (!m.ok()) {
      spdlog::error("{}", m.status().ToString());
      return 2;
    }
    fuse_o.fusion.calibration = *std::move(m);
  }
  tools::SetUpLogging("eval", f.log_level);
  auto workspace = f.workspace.Resolve();
  if (!workspace.ok()) {
    spdlog::error("{}", std::string(workspace.status().message()));
    return 2;
  }
  if (*workspace) o.support_workspace = **workspace;
  if (!ParseChoices(f, &o)) return 2;

  BundleLoadOptions lo;
  lo.with_pcl_recognizer = o.recognizer == RecognizerChoice::kPcl;
  auto bundle = LoadBundle(f.bundle_dir, lo);
  if (!bundle.ok()) {
    spdlog::error("{}", bundle.status().ToString());
    return 1;
  }
  auto dataset = BopDataset::Open(f.dataset_dir, f.split);
  if (!dataset.ok()) {
    spdlog::error("{}", dataset.status().ToString());
    return 1;
  }
  std::map<int, EvalModel> models;
  if (!LoadScoringModels(*dataset, **bundle, &models)) return 1;
  if (!f.score_poses.empty()) {
    PerturbationOptions perturb = f.perturb;
    perturb.min_visib = o.min_visib;
    perturb.seed = o.seed;
    PoseScoringOptions so;
    so.pipeline = o.pipeline;
    so.recognizer = o.recognizer;
    so.threads = o.threads;
    so.criterion = o.criterion;
    return ScorePosesCommand(Pipeline(*bundle), *dataset, models, f.score_poses, perturb, so,
                             f.score_out);
  }
  if (f.use_targets || !f.targets_path.empty()) {
    if (!LoadTargets(f, *dataset, &o)) return 1;
  }
  if (f.fuse)
    return FuseCommand(Pipeline(*bundle), *dataset, models, o, fuse_o, f.json_path, f.fuse_fit);
  return EvaluateCommand(f, o, *bundle, *dataset, models);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"scenepose-eval: score a pipeline on a BOP dataset with the papers' protocol"};
  EvalFlags f;
  AddEvalFlags(app, &f);
  CLI11_PARSE(app, argc, argv);
  return RunEval(f);
}
