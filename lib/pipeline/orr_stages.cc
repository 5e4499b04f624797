#include "pipeline/orr_stages.h"

#include <algorithm>
#include <optional>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "core/timing.h"
#include "pipeline/stages.h"

namespace scenepose {


absl::Status OrrSettings::Validate() const {
  SP_RETURN_IF_ERROR(preprocess.Validate());
  SP_RETURN_IF_ERROR(library.Validate());
  SP_RETURN_IF_ERROR(orr.Validate());
  return absl::OkStatus();
}

absl::StatusOr<std::shared_ptr<const OrrBackend>> OrrBackend::Build(const ModelBundle& bundle, const OrrSettings& s,
                                                                    bool with_pcl) {
  auto b = std::make_shared<OrrBackend>();
  b->settings_ = s;
  std::vector<ModelInput> inputs;
  for (const auto& o : bundle.objects()) inputs.push_back({o.id, o.name, o.surface, o.diameter_m, o.symmetric});
  SP_ASSIGN_OR_RETURN(b->library_, ModelLibrary::Build(inputs, s.library));
  b->orr_ = std::make_unique<ObjRecRansac>(b->library_, s.orr);
  if (with_pcl) {
    SP_ASSIGN_OR_RETURN(b->pcl_, PclObjRecRansac::Create(inputs, s.pcl));
  }
  return std::shared_ptr<const OrrBackend>(std::move(b));
}

const Recognizer* OrrBackend::Get(RecognizerChoice which) const {
  return which == RecognizerChoice::kPcl ? pcl_.get() : orr_.get();
}

absl::StatusOr<RegistrationStrategy> StrategyOf(RegistrationChoice choice, RegistrationStrategy fallback,
                                                const std::string& pipeline) {
  switch (choice) {
    case RegistrationChoice::kDefault: return fallback;
    case RegistrationChoice::kB: return RegistrationStrategy::kBatch;
    case RegistrationChoice::kGB: return RegistrationStrategy::kGreedyBatch;
    case RegistrationChoice::kGO: return RegistrationStrategy::kGreedyOne;
    default: break;
  }
  return absl::InvalidArgumentError(absl::StrCat("registration ", RegistrationName(choice), " is not one of pipeline ",
                                                 pipeline, "'s; expected B, GB or GO"));
}

absl::StatusOr<PipelineResult> RunOrrStages(const ModelBundle& bundle, const OrrBackend& backend, const OrrRun& run,
                                            const Frame& frame, const PipelineRequest& req) {
  const Recognizer* recognizer = backend.Get(req.recognizer);
  if (recognizer == nullptr) {
    return absl::InvalidArgumentError("recognizer '" + RecognizerName(req.recognizer) +
                                      "' is not loaded (orr always; pcl when the server enables it)");
  }
  const SegmentationChoice seg = run.segmentation;
  if (seg == SegmentationChoice::kPredicted && !run.segmenter) {
    return absl::InvalidArgumentError("pipeline " + run.pipeline + " has no segmenter; use segmentation none or groundtruth");
  }
  if (seg == SegmentationChoice::kForeground && !run.foreground_segmenter) {
    return absl::InvalidArgumentError("pipeline " + run.pipeline +
                                      " has no foreground / background stage; use segmentation none, predicted or groundtruth");
  }
  if (seg == SegmentationChoice::kGroundTruth) {
    if (req.ground_truth_labels == nullptr) {
      return absl::InvalidArgumentError("segmentation groundtruth needs a label image (the dataset's labels/)");
    }
    if (req.ground_truth_labels->width != frame.intrinsics.width || req.ground_truth_labels->height != frame.intrinsics.height) {
      return absl::InvalidArgumentError("ground-truth labels differ in size from the frame");
    }
  }
  if (seg == SegmentationChoice::kPredicted && req.precomputed_labels != nullptr &&
      (req.precomputed_labels->width != frame.intrinsics.width || req.precomputed_labels->height != frame.intrinsics.height)) {
    return absl::InvalidArgumentError("precomputed labels differ in size from the frame");
  }
  SP_ASSIGN_OR_RETURN(const VerificationMode vmode, VerificationModeOf(bundle, req));
  const OrrSettings& s = backend.settings();
  PipelineResult out;
  out.pipeline = run.pipeline;
  out.segmentation = SegmentationName(seg);
  out.registration = StrategyName(run.strategy);

  ScratchBudget budget(req.scratch_budget_bytes);
  const size_t pixels = static_cast<size_t>(std::max(0, frame.intrinsics.width)) * std::max(0, frame.intrinsics.height);
  auto t = Now();
  PreprocessOptions po = s.preprocess;
  po.workspace = req.workspace;
  po.support_workspace = req.support_workspace;
  po.normals.threads = req.threads;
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
    SP_ASSIGN_OR_RETURN(Segmentation fs, run.foreground_segmenter(frame, scene, req.threads, &budget));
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
  rr.keep_overlapping = vmode != VerificationMode::kNone;
  RecognitionResult rec;
  if (foreground) {
    const RecognitionScene view{&scene.intrinsics, &scene.depth, &foreground->explainable, &foreground->points};
    SP_ASSIGN_OR_RETURN(rec, RunRegistration(*recognizer, bundle, view, rr, run.strategy, s.strategy));
  } else if (regions == nullptr) {
    rr.whole_scene = true;
    SP_ASSIGN_OR_RETURN(rec, RunRegistration(*recognizer, bundle, scene.View(), rr, run.strategy, s.strategy));
  } else {
    // Each object class is registered in its own region (label 0, background, is not).
    std::vector<int> classes;
    for (int32_t l : regions->data)
      if (l != 0 && bundle.Find(l) != nullptr && std::find(classes.begin(), classes.end(), l) == classes.end()) classes.push_back(l);
    std::sort(classes.begin(), classes.end());
    for (int c : classes) {
      SP_RETURN_IF_ERROR(CheckCancelled(req, "between class regions"));
      if (!req.object_ids.empty() && std::find(req.object_ids.begin(), req.object_ids.end(), c) == req.object_ids.end()) continue;
      std::vector<uint8_t> keep(regions->size());
      for (size_t i = 0; i < keep.size(); ++i) keep[i] = regions->data[i] == c;
      if (seg == SegmentationChoice::kPredicted && run.region_dilation_px > 0) {
        keep = DilateMask(keep, regions->width, regions->height, run.region_dilation_px);
      }
      const PreparedScene::Region region = scene.Restrict(keep);
      const RecognitionScene view{&scene.intrinsics, &scene.depth, &region.explainable, &region.points};
      RecognitionRequest one = rr;
      one.object_ids = {c};
      SP_ASSIGN_OR_RETURN(RecognitionResult r, RunRegistration(*recognizer, bundle, view, one, run.strategy, s.strategy));
      rec.stats.samples += r.stats.samples;
      rec.stats.hypotheses += r.stats.hypotheses;
      rec.stats.accepted += r.stats.accepted;
      for (auto& d : r.detections) rec.detections.push_back(std::move(d));
    }
    std::stable_sort(rec.detections.begin(), rec.detections.end(),
                     [](const Detection& a, const Detection& b) { return a.score > b.score; });
  }
  out.timings.push_back({"register", MsSince(t)});
  out.stats = rec.stats;
  if (run.after_registration) SP_RETURN_IF_ERROR(run.after_registration(scene, &rec.detections, &out.timings));
  SP_RETURN_IF_ERROR(VerifyStage(bundle, run.pipeline, vmode, frame, scene.explainable, req, &rec.detections, &out));

  out.detections = KeepDetections(std::move(rec.detections), req, bundle);
  if (seg == SegmentationChoice::kPredicted) {
    if (!req.want_labels) {
      out.labels = LabelImage();
      out.confidence = Image<float>();
    }
  } else if (req.want_labels) {
    SP_RETURN_IF_ERROR(CheckCancelled(req, "before the label image"));
    t = Now();
    SP_ASSIGN_OR_RETURN(out.labels, LabelsFromDetections(bundle, out.detections, frame.intrinsics, frame.depth,
                                                         s.label_tolerance_m));
    out.timings.push_back({"labels", MsSince(t)});
  }
  return out;
}

}  // namespace scenepose
