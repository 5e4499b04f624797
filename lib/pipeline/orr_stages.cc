#include "pipeline/orr_stages.h"

#include <Eigen/SVD>
#include <algorithm>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "core/timing.h"
#include "io/bop_dataset.h"
#include "pipeline/stages.h"

namespace scenepose {
namespace {

/// Several recognisers as one: every candidate of each, tagged with the one that proposed it,
/// goes on to verification; the statistics add up.
class UnionRecognizer final : public Recognizer {
 public:
  explicit UnionRecognizer(std::vector<const Recognizer*> parts) : parts_(std::move(parts)) {}
  absl::StatusOr<RecognitionResult> Recognize(const RecognitionScene& scene,
                                              const RecognitionRequest& req) const override {
    RecognitionResult out;
    for (const Recognizer* r : parts_) {
      SP_ASSIGN_OR_RETURN(RecognitionResult one, r->Recognize(scene, req));
      for (auto& d : one.detections) {
        if (d.recognizer.empty()) d.recognizer = r->name();
        out.detections.push_back(std::move(d));
      }
      out.stats.samples += one.stats.samples;
      out.stats.hypotheses += one.stats.hypotheses;
      out.stats.accepted += one.stats.accepted;
      out.stats.ms += one.stats.ms;
    }
    std::stable_sort(out.detections.begin(), out.detections.end(),
                     [](const Detection& a, const Detection& b) { return a.score > b.score; });
    return out;
  }
  std::string name() const override { return "union"; }

 private:
  std::vector<const Recognizer*> parts_;
};

std::string PpfFile(const std::string& dir, int id) { return dir + "/obj_" + BopId(id) + ".ppf"; }

}  // namespace

absl::Status ValidateDefaultRecognizer(RecognizerChoice r, const std::string& what) {
  if (r == RecognizerChoice::kDefault || r == RecognizerChoice::kPcl) {
    return absl::InvalidArgumentError(what +
                                      " must be orr, ppf or union (pcl is loaded on request only)");
  }
  return absl::OkStatus();
}

nlohmann::json WithPrePpfRecognizer(const nlohmann::json& settings) {
  nlohmann::json s = settings;
  if (s.is_object() && !s.contains("recognizer")) s["recognizer"] = "orr";
  return s;
}

RunTail OrrTail(const OrrSettings& s) { return {s.label_tolerance_m, s.preprocess.plane}; }

absl::Status OrrSettings::Validate() const {
  SP_RETURN_IF_ERROR(preprocess.Validate());
  SP_RETURN_IF_ERROR(library.Validate());
  SP_RETURN_IF_ERROR(orr.Validate());
  SP_RETURN_IF_ERROR(ppf.model.Validate());
  SP_RETURN_IF_ERROR(ppf.search.Validate());
  SP_RETURN_IF_ERROR(ValidateDefaultRecognizer(recognizer, "recognizer"));
  if (ppf.models_dir.empty() || ppf.models_dir.find("..") != std::string::npos ||
      ppf.models_dir.front() == '/') {
    return absl::InvalidArgumentError("ppf.models_dir must be a folder inside the bundle");
  }
  return absl::OkStatus();
}

absl::StatusOr<nlohmann::json> TrainPpfModels(const TrainContext& ctx, const PpfSettings& s) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(ctx.out_dir) / s.models_dir;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec)
    return absl::InternalError(absl::StrCat("cannot create ", dir.string(), ": ", ec.message()));
  nlohmann::json record = nlohmann::json::array();
  for (const TrainObject& o : ctx.objects) {
    const SteadyTime t = Now();
    SP_ASSIGN_OR_RETURN(PpfModel m, PpfModel::Build(o.id, o.surface, o.diameter_m, s.model));
    SP_RETURN_IF_ERROR(m.Write(PpfFile(dir.string(), o.id)));
    const double sec = MsSince(t) / 1e3;
    record.push_back({{"id", o.id},
                      {"points", m.points().size()},
                      {"pairs", m.pairs()},
                      {"bytes", m.bytes()},
                      {"seconds", sec}});
    if (ctx.progress) {
      ctx.progress(absl::StrCat("ppf model of ", o.name, ": ", m.points().size(), " points, ",
                                m.pairs(), " pairs, ", sec, " s"));
    }
  }
  return nlohmann::json{{"ppf_models", record}};
}

absl::StatusOr<std::shared_ptr<const OrrBackend>> OrrBackend::Build(const ModelBundle& bundle,
                                                                    const OrrSettings& s,
                                                                    bool with_pcl) {
  auto b = std::make_shared<OrrBackend>();
  b->settings_ = s;
  std::vector<ModelInput> inputs;
  for (const auto& o : bundle.objects())
    inputs.push_back({o.id, o.name, o.surface, o.diameter_m, o.symmetric});
  SP_ASSIGN_OR_RETURN(b->library_, ModelLibrary::Build(inputs, s.library));
  b->orr_ = std::make_unique<ObjRecRansac>(b->library_, s.orr);
  if (with_pcl) {
    SP_ASSIGN_OR_RETURN(b->pcl_, PclObjRecRansac::Create(inputs, s.pcl));
  }
  // The point-pair models, when the bundle was trained with them (older bundles have none).
  const std::string dir = bundle.dir() + "/" + s.ppf.models_dir;
  if (std::filesystem::is_directory(dir)) {
    PpfLibrary lib;
    for (const auto& o : bundle.objects()) {
      SP_ASSIGN_OR_RETURN(PpfModel m, PpfModel::Read(PpfFile(dir, o.id)));
      if (m.object_id() != o.id ||
          std::abs(m.diameter_m() - o.diameter_m) > 1e-6 * std::max(1.0, o.diameter_m)) {
        return absl::InvalidArgumentError(
            absl::StrCat(PpfFile(dir, o.id), " was built for another object (id ", m.object_id(),
                         ", diameter ", m.diameter_m(), " m)"));
      }
      lib[o.id] = {std::make_shared<const PpfModel>(std::move(m)), o.name, o.symmetric};
    }
    b->ppf_ = std::make_unique<PpfRecognizer>(std::move(lib), s.ppf.search);
    b->union_ = std::make_unique<UnionRecognizer>(
        std::vector<const Recognizer*>{b->orr_.get(), b->ppf_.get()});
  } else if (s.recognizer != RecognizerChoice::kOrr) {
    return absl::InvalidArgumentError(
        absl::StrCat("the default recognizer is ", RecognizerName(s.recognizer),
                     " but the bundle has no ppf models in ", dir, "; train the bundle again"));
  }
  return std::shared_ptr<const OrrBackend>(std::move(b));
}

const Recognizer* OrrBackend::Get(RecognizerChoice which) const {
  switch (Resolve(which)) {
    case RecognizerChoice::kPcl:
      return pcl_.get();
    case RecognizerChoice::kPpf:
      return ppf_.get();
    case RecognizerChoice::kUnion:
      return union_.get();
    default:
      return orr_.get();
  }
}

std::vector<RecognizerChoice> OrrBackend::Available() const {
  std::vector<RecognizerChoice> out{RecognizerChoice::kOrr};
  if (ppf_) out.push_back(RecognizerChoice::kPpf);
  if (pcl_) out.push_back(RecognizerChoice::kPcl);
  return out;
}

absl::StatusOr<RegistrationStrategy> StrategyOf(RegistrationChoice choice,
                                                RegistrationStrategy fallback,
                                                const std::string& pipeline) {
  switch (choice) {
    case RegistrationChoice::kDefault:
      return fallback;
    case RegistrationChoice::kB:
      return RegistrationStrategy::kBatch;
    case RegistrationChoice::kGB:
      return RegistrationStrategy::kGreedyBatch;
    case RegistrationChoice::kGO:
      return RegistrationStrategy::kGreedyOne;
    default:
      break;
  }
  return absl::InvalidArgumentError(absl::StrCat("registration ", RegistrationName(choice),
                                                 " is not one of pipeline ", pipeline,
                                                 "'s; expected B, GB or GO"));
}

absl::StatusOr<PipelineResult> RunOrrStages(const ModelBundle& bundle,
                                            const OrrBackend& backend,
                                            const OrrRun& run,
                                            const Frame& frame,
                                            const PipelineRequest& req) {
  const RecognizerChoice choice = backend.Resolve(
      req.recognizer != RecognizerChoice::kDefault ? req.recognizer : run.recognizer);
  const Recognizer* recognizer = backend.Get(choice);
  if (recognizer == nullptr) {
    return absl::InvalidArgumentError(
        "recognizer '" + RecognizerName(choice) +
        "' is not loaded (orr always; ppf and union when the bundle holds ppf models; "
        "pcl when the server enables it)");
  }
  const SegmentationChoice seg = run.segmentation;
  if (seg == SegmentationChoice::kPredicted && !run.segmenter) {
    return absl::InvalidArgumentError("pipeline " + run.pipeline +
                                      " has no segmenter; use segmentation none or groundtruth");
  }
  if (seg == SegmentationChoice::kForeground && !run.foreground_segmenter) {
    return absl::InvalidArgumentError(
        "pipeline " + run.pipeline +
        " has no foreground / background stage; use segmentation none, predicted or groundtruth");
  }
  if (seg == SegmentationChoice::kGroundTruth) {
    if (req.ground_truth_labels == nullptr) {
      return absl::InvalidArgumentError(
          "segmentation groundtruth needs a label image (the dataset's labels/)");
    }
    if (req.ground_truth_labels->width != frame.intrinsics.width ||
        req.ground_truth_labels->height != frame.intrinsics.height) {
      return absl::InvalidArgumentError("ground-truth labels differ in size from the frame");
    }
  }
  if (seg == SegmentationChoice::kPredicted && req.precomputed_labels != nullptr &&
      (req.precomputed_labels->width != frame.intrinsics.width ||
       req.precomputed_labels->height != frame.intrinsics.height)) {
    return absl::InvalidArgumentError("precomputed labels differ in size from the frame");
  }
  SP_ASSIGN_OR_RETURN(const VerificationMode vmode, VerificationModeOf(bundle, req));
  const OrrSettings& s = backend.settings();
  PipelineResult out;
  out.pipeline = run.pipeline;
  out.segmentation = seg;
  out.registration = StrategyName(run.strategy);
  out.recognizer = RecognizerName(choice);

  ScratchBudget budget(req.scratch_budget_bytes);
  const size_t pixels = static_cast<size_t>(std::max(0, frame.intrinsics.width)) *
                        std::max(0, frame.intrinsics.height);
  auto t = Now();
  PreprocessOptions po = s.preprocess;
  po.workspace = req.workspace;
  po.support_workspace = req.support_workspace;
  po.normals.threads = req.threads;
  // The ppf recogniser alone on the whole scene needs no voxel grid and normals (segmenters
  // and the hierarchical pipeline's non-maximum suppression read them).
  po.scene_points =
      !(choice == RecognizerChoice::kPpf &&
        (seg == SegmentationChoice::kNone || seg == SegmentationChoice::kGroundTruth) &&
        !run.after_registration);
  SP_RETURN_IF_ERROR(budget.Reserve(absl::StrCat("preprocessing a ", frame.intrinsics.width, " x ",
                                                 frame.intrinsics.height, " frame"),
                                    pixels * kPreprocessBytesPerPixel));
  SP_ASSIGN_OR_RETURN(PreparedScene scene, Preprocess(frame, po));
  out.timings.push_back({"preprocess", MsSince(t)});
  SP_RETURN_IF_ERROR(CheckCancelled(req, "after preprocessing"));

  // Segmentation: which class region each pixel belongs to (none: one region, all classes).
  const LabelImage* regions = nullptr;
  std::optional<PreparedScene::Region> foreground;
  if (seg == SegmentationChoice::kForeground) {
    SP_ASSIGN_OR_RETURN(Segmentation fs,
                        run.foreground_segmenter(frame, scene, req.threads, &budget));
    for (auto& st : fs.timings) {
      st.segmentation = true;
      out.timings.push_back(std::move(st));
    }
    out.segmentation_bytes = fs.scratch_bytes;
    std::vector<uint8_t> keep(fs.labels.size());
    for (size_t i = 0; i < keep.size(); ++i) keep[i] = fs.labels.data[i] != 0;
    foreground = scene.Restrict(keep);
  } else if (seg == SegmentationChoice::kGroundTruth) {
    regions = req.ground_truth_labels;
    out.timings.push_back({"segment", 0.0, true});
  } else if (seg == SegmentationChoice::kPredicted) {
    if (req.precomputed_labels != nullptr) {
      regions = req.precomputed_labels;
      out.timings.push_back({"segment", 0.0, true});
      if (req.want_labels) out.labels = *req.precomputed_labels;
    } else {
      SP_ASSIGN_OR_RETURN(Segmentation ms, run.segmenter(frame, scene, req.threads, &budget));
      for (auto& st : ms.timings) {
        st.segmentation = true;
        out.timings.push_back(std::move(st));
      }
      out.segmentation_bytes = ms.scratch_bytes;
      out.integral_image_bytes = ms.integral_image_bytes;
      out.labels = std::move(ms.labels);
      out.confidence = std::move(ms.confidence);
      regions = &out.labels;
    }
  } else {
    out.timings.push_back({"segment", 0.0, true});  // NS
  }

  SP_RETURN_IF_ERROR(CheckCancelled(req, "after segmentation"));
  t = Now();
  RecognitionRequest rr;
  rr.object_ids = req.object_ids;
  rr.seed = req.seed == 0 ? Pipeline::kDefaultSeed : req.seed;
  rr.threads = req.threads;
  rr.cancelled = req.cancelled;
  rr.scratch = &budget;
  rr.keep_overlapping = vmode != VerificationMode::kNone;
  RecognitionResult rec;
  if (req.given_poses != nullptr) {
    // Poses from elsewhere: the recogniser's raw score for each, then the same verification.
    for (const Detection& g : *req.given_poses) {
      Detection d;
      d.object_id = g.object_id;
      d.pose = g.pose;
      // The nearest rotation (a results file's or BOP's ground truth is orthonormal to ~1e-3).
      const Eigen::JacobiSVD<Eigen::Matrix3d> svd(g.pose.linear(),
                                                  Eigen::ComputeFullU | Eigen::ComputeFullV);
      d.pose.linear() = svd.matrixU() * svd.matrixV().transpose();
      d.recognizer = recognizer->name();
      SP_ASSIGN_OR_RETURN(d.raw_score, recognizer->RawScore(scene.View(), g.object_id, g.pose));
      d.score = d.raw_score;
      rec.detections.push_back(std::move(d));
    }
  } else if (foreground) {
    const RecognitionScene view{&scene.intrinsics, &scene.depth, &foreground->explainable,
                                &foreground->points};
    SP_ASSIGN_OR_RETURN(rec,
                        RunRegistration(*recognizer, bundle, view, rr, run.strategy, s.strategy));
  } else if (regions == nullptr) {
    rr.whole_scene = true;
    SP_ASSIGN_OR_RETURN(
        rec, RunRegistration(*recognizer, bundle, scene.View(), rr, run.strategy, s.strategy));
  } else {
    // Each object class is registered in its own region (label 0, background, is not).
    std::vector<int> classes;
    for (int32_t l : regions->data)
      if (l != 0 && bundle.Find(l) != nullptr &&
          std::find(classes.begin(), classes.end(), l) == classes.end())
        classes.push_back(l);
    std::sort(classes.begin(), classes.end());
    for (int c : classes) {
      SP_RETURN_IF_ERROR(CheckCancelled(req, "between class regions"));
      if (!req.object_ids.empty() &&
          std::find(req.object_ids.begin(), req.object_ids.end(), c) == req.object_ids.end())
        continue;
      std::vector<uint8_t> keep(regions->size());
      for (size_t i = 0; i < keep.size(); ++i) keep[i] = regions->data[i] == c;
      if (seg == SegmentationChoice::kPredicted && run.region_dilation_px > 0) {
        keep = DilateMask(keep, regions->width, regions->height, run.region_dilation_px);
      }
      const PreparedScene::Region region = scene.Restrict(keep);
      const RecognitionScene view{&scene.intrinsics, &scene.depth, &region.explainable,
                                  &region.points};
      RecognitionRequest one = rr;
      one.object_ids = {c};
      SP_ASSIGN_OR_RETURN(RecognitionResult r, RunRegistration(*recognizer, bundle, view, one,
                                                               run.strategy, s.strategy));
      rec.stats.samples += r.stats.samples;
      rec.stats.hypotheses += r.stats.hypotheses;
      rec.stats.accepted += r.stats.accepted;
      for (auto& d : r.detections) rec.detections.push_back(std::move(d));
    }
    std::stable_sort(rec.detections.begin(), rec.detections.end(),
                     [](const Detection& a, const Detection& b) { return a.score > b.score; });
  }
  out.timings.push_back({"register", MsSince(t)});
  for (auto& d : rec.detections)
    if (d.recognizer.empty()) d.recognizer = recognizer->name();
  out.stats = rec.stats;
  if (run.after_registration && req.given_poses == nullptr) {
    SP_RETURN_IF_ERROR(run.after_registration(scene, regions, &rec.detections, &out.timings));
  }
  SP_RETURN_IF_ERROR(FinishStages(
      bundle, run.pipeline, vmode, frame, scene.explainable, req, OrrTail(s),
      seg == SegmentationChoice::kPredicted ? LabelSource::kSegmentation : LabelSource::kDetections,
      std::move(rec.detections), &out));
  return out;
}

}  // namespace scenepose
