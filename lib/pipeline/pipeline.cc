#include "pipeline/pipeline.h"

#include <chrono>
#include <algorithm>
#include <map>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/scratch_budget.h"
#include "core/status_macros.h"
#include "core/timing.h"
#include "pipeline/preprocess.h"
#include "pipeline/registration_strategy.h"
#include "render/rasterizer.h"
#include "segmentation/midlevel.h"
#include "verification/verifier.h"

namespace scenepose {
namespace {
// Box dilation of a mask by r pixels (2-D prefix sums: O(pixels) for any r).
std::vector<uint8_t> DilateMask(const std::vector<uint8_t>& m, int w, int h, int r) {
  std::vector<int32_t> s(size_t(w + 1) * (h + 1), 0);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      s[size_t(y + 1) * (w + 1) + x + 1] = m[size_t(y) * w + x] + s[size_t(y) * (w + 1) + x + 1] +
                                           s[size_t(y + 1) * (w + 1) + x] - s[size_t(y) * (w + 1) + x];
  std::vector<uint8_t> out(m.size(), 0);
  for (int y = 0; y < h; ++y) {
    const int y0 = std::max(0, y - r), y1 = std::min(h, y + r + 1);
    for (int x = 0; x < w; ++x) {
      const int x0 = std::max(0, x - r), x1 = std::min(w, x + r + 1);
      const int32_t n = s[size_t(y1) * (w + 1) + x1] - s[size_t(y0) * (w + 1) + x1] - s[size_t(y1) * (w + 1) + x0] +
                        s[size_t(y0) * (w + 1) + x0];
      out[size_t(y) * w + x] = n > 0;
    }
  }
  return out;
}
/// The detections a request keeps (highest score first): above its score threshold, at most
/// its instance limit per object, with the bundle's object names.
std::vector<Detection> Keep(std::vector<Detection> detections, const PipelineRequest& req, const ModelBundle& bundle) {
  std::vector<Detection> out;
  std::map<int, int> per_object;
  for (auto& d : detections) {
    if (d.score < req.score_threshold) continue;
    auto limit = req.instance_limits.find(d.object_id);
    const int most = limit != req.instance_limits.end() ? limit->second : req.max_instances_per_object;
    if (most > 0 && per_object[d.object_id] >= most) continue;
    ++per_object[d.object_id];
    if (const BundleObject* o = bundle.Find(d.object_id)) d.object_name = o->name;
    out.push_back(std::move(d));
  }
  return out;
}

absl::StatusOr<VerificationMode> ModeOf(const ModelBundle& bundle, const PipelineRequest& req) {
  return ParseVerificationMode(req.verification.empty() ? bundle.verification().default_mode : req.verification);
}

// Hypothesis verification of a pipeline's candidates (every pipeline, the same way).
absl::Status Verify(const ModelBundle& bundle, const std::string& pipeline, VerificationMode mode, const Frame& frame,
                    std::vector<uint8_t> explainable, const PipelineRequest& req, std::vector<Detection>* detections,
                    PipelineResult* out) {
  out->verification = VerificationModeName(mode);
  if (req.keep_candidates) out->explainable = explainable;
  if (mode == VerificationMode::kNone) {
    if (req.keep_candidates) {
      out->candidates = *detections;
      for (auto& c : out->candidates) c.pixels.clear();
    }
    return absl::OkStatus();
  }
  if (req.cancelled && req.cancelled()) return absl::CancelledError("stopped before verification");
  const auto t = Now();
  VerificationInput in;
  in.frame = &frame;
  in.explainable = std::move(explainable);
  in.objects = bundle.verification_objects();
  in.calibration = bundle.calibration(pipeline);
  in.threads = req.threads;
  in.keep_candidates = req.keep_candidates;
  SP_ASSIGN_OR_RETURN(VerificationOutput v, VerifyCandidates(in, std::move(*detections), mode, bundle.verification().options));
  *detections = std::move(v.detections);
  out->candidates = std::move(v.all);
  out->candidate_verdicts = std::move(v.verdicts);
  out->contradicted = v.contradicted;
  out->calibrated = in.calibration != nullptr;
  out->timings.push_back({"verify", MsSince(t)});
  return absl::OkStatus();
}

// The ICARCV'14 pipeline: its own stages (no ObjRecRANSAC, no segmenter).
absl::StatusOr<PipelineResult> RunTexturedPipeline(const ModelBundle& bundle, const Frame& frame,
                                                   const PipelineRequest& req) {
  if (!req.segmentation.empty() && req.segmentation != "none") {
    return absl::InvalidArgumentError("pipeline textured has no segmenter; use segmentation none");
  }
  const TexturedSettings& ts = bundle.textured_settings();
  SP_ASSIGN_OR_RETURN(const PoseSampler sampler,
                      ParsePoseSampler(req.registration.empty() ? ts.default_registration : req.registration));
  TexturedRequest tr;
  tr.object_ids = req.object_ids;
  tr.sampler = sampler;
  tr.seed = req.seed == 0 ? Pipeline::kDefaultSeed : req.seed;
  tr.workspace = req.workspace;
  tr.support_workspace = req.support_workspace;
  tr.cancelled = req.cancelled;
  SP_ASSIGN_OR_RETURN(const VerificationMode vmode, ModeOf(bundle, req));
  SP_ASSIGN_OR_RETURN(TexturedResult r, RunTextured(frame, *bundle.textured(), ts.options, tr));
  PipelineResult out;
  out.pipeline = "textured";
  out.segmentation = "none";
  out.registration = sampler == PoseSampler::kSorsac ? "SORSAC" : "RANSAC";
  out.timings = {{"support_plane", r.plane_ms}, {"sift", r.sift_ms},        {"match", r.match_ms},
                 {"cluster", r.cluster_ms},     {"pose", r.pose_ms},        {"combine", r.combine_ms}};
  out.stats.samples = r.matches;
  out.stats.hypotheses = r.iterations;
  out.stats.accepted = r.hypotheses;
  out.stats.hypotheses_on_accepted = r.iterations_accepted;
  SP_RETURN_IF_ERROR(Verify(bundle, "textured", vmode, frame, std::move(r.mask), req, &r.detections, &out));
  out.detections = Keep(std::move(r.detections), req, bundle);
  if (req.want_labels) {
    const auto t = Now();
    SP_ASSIGN_OR_RETURN(out.labels, LabelsFromDetections(bundle, out.detections, frame.intrinsics, frame.depth,
                                                         bundle.baseline().label_tolerance_m));
    out.timings.push_back({"labels", MsSince(t)});
  }
  return out;
}

}  // namespace

absl::StatusOr<PipelineResult> Pipeline::Run(const Frame& frame, const PipelineRequest& req) const {
  SP_RETURN_IF_ERROR(req.Validate());
  {  // A repeated object id would rerun registration for it: keep the first of each. More
    // distinct ids than the bundle has objects means an unknown one, so the list stops at the
    // first extra: a long request list costs at most (objects + 1) comparisons per id.
    std::vector<int> unique;
    for (int id : req.object_ids) {
      if (unique.size() > bundle_->objects().size()) break;
      if (std::find(unique.begin(), unique.end(), id) == unique.end()) unique.push_back(id);
    }
    for (int id : unique) {
      if (bundle_->Find(id) == nullptr) {
        std::string known;
        for (const auto& o : bundle_->objects()) absl::StrAppend(&known, known.empty() ? "" : ", ", o.id);
        return absl::InvalidArgumentError(absl::StrCat("unknown object id ", id, "; bundle ", bundle_->id(),
                                                       " has ", known));
      }
    }
    if (unique.size() != req.object_ids.size()) {
      PipelineRequest once = req;
      once.object_ids = std::move(unique);
      return Run(frame, once);
    }
  }
  const std::string name = req.pipeline.empty() ? bundle_->default_pipeline() : req.pipeline;
  const auto names = bundle_->pipelines();
  if (std::find(names.begin(), names.end(), name) == names.end()) {
    return absl::InvalidArgumentError("unknown pipeline '" + name + "'; this bundle has: " + absl::StrJoin(names, ", "));
  }
  const bool midlevel = name == "midlevel";
  const Recognizer* recognizer = bundle_->recognizer(req.recognizer);
  if (recognizer == nullptr) {
    return absl::InvalidArgumentError("recognizer '" + req.recognizer + "' is not loaded (orr always; pcl when the server enables it)");
  }
  ScratchBudget budget(req.scratch_budget_bytes);
  const size_t pixels = static_cast<size_t>(std::max(0, frame.intrinsics.width)) * std::max(0, frame.intrinsics.height);
  if (name == "textured") {
    SP_RETURN_IF_ERROR(budget.Reserve(absl::StrCat("the textured pipeline on a ", frame.intrinsics.width, " x ",
                                                   frame.intrinsics.height, " frame"),
                                      pixels * kTexturedBytesPerPixel));
    return RunTexturedPipeline(*bundle_, frame, req);
  }
  const std::string seg = !req.segmentation.empty() ? req.segmentation : midlevel ? "predicted" : "none";
  if (seg != "none" && seg != "groundtruth" && seg != "predicted") {
    return absl::InvalidArgumentError("unknown segmentation '" + seg + "'; expected none, groundtruth or predicted");
  }
  if (seg == "predicted" && !midlevel) {
    return absl::InvalidArgumentError("pipeline " + name + " has no segmenter; use segmentation none or groundtruth");
  }
  if (seg == "groundtruth") {
    if (req.ground_truth_labels == nullptr) {
      return absl::InvalidArgumentError("segmentation groundtruth needs a label image (the dataset's labels/)");
    }
    if (req.ground_truth_labels->width != frame.intrinsics.width || req.ground_truth_labels->height != frame.intrinsics.height) {
      return absl::InvalidArgumentError("ground-truth labels differ in size from the frame");
    }
  }
  if (seg == "predicted" && req.precomputed_labels != nullptr &&
      (req.precomputed_labels->width != frame.intrinsics.width || req.precomputed_labels->height != frame.intrinsics.height)) {
    return absl::InvalidArgumentError("precomputed labels differ in size from the frame");
  }
  const std::string strategy_name =
      !req.registration.empty() ? req.registration : midlevel ? bundle_->midlevel_settings().default_registration : "B";
  SP_ASSIGN_OR_RETURN(const RegistrationStrategy strategy, ParseRegistrationStrategy(strategy_name));
  SP_ASSIGN_OR_RETURN(const VerificationMode vmode, ModeOf(*bundle_, req));
  const BaselineSettings& s = bundle_->baseline();
  PipelineResult out;
  out.pipeline = name;
  out.segmentation = seg;
  out.registration = StrategyName(strategy);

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
  auto stop = [&req](const char* where) -> absl::Status {
    if (req.cancelled && req.cancelled()) return absl::CancelledError(std::string("stopped ") + where);
    return absl::OkStatus();
  };
  SP_RETURN_IF_ERROR(stop("after preprocessing"));

  // Segmentation: which class region each pixel belongs to (none: one region, all classes).
  const LabelImage* regions = nullptr;
  if (seg == "groundtruth") {
    regions = req.ground_truth_labels;
    out.timings.push_back({"segment", 0.0});
  } else if (seg == "predicted") {
    if (req.precomputed_labels != nullptr) {
      regions = req.precomputed_labels;
      out.timings.push_back({"segment", 0.0});
      if (req.want_labels) out.labels = *req.precomputed_labels;
    } else {
      t = Now();
      SP_ASSIGN_OR_RETURN(MidlevelSegmentation ms,
                          SegmentMidlevel(frame, scene.explainable, *bundle_->midlevel(), req.threads, &budget));
      out.timings.push_back({"cshot", ms.cshot_ms});
      out.timings.push_back({"integral_images", ms.integral_ms});
      out.timings.push_back({"window_classification", ms.windows_ms});
      out.timings.push_back({"segment", MsSince(t)});
      out.segmentation_bytes = ms.descriptor_bytes + ms.integral_bytes;
      out.integral_image_bytes = ms.integral_bytes;
      out.labels = std::move(ms.labels);
      out.confidence = std::move(ms.confidence);
      regions = &out.labels;
    }
  } else {
    out.timings.push_back({"segment", 0.0});  // NS
  }

  SP_RETURN_IF_ERROR(stop("after segmentation"));
  t = Now();
  RecognitionRequest rr;
  rr.object_ids = req.object_ids;
  rr.seed = req.seed == 0 ? kDefaultSeed : req.seed;
  rr.threads = req.threads;
  rr.cancelled = req.cancelled;
  rr.keep_overlapping = vmode != VerificationMode::kNone;
  RecognitionResult rec;
  if (regions == nullptr) {
    SP_ASSIGN_OR_RETURN(rec, RunRegistration(*recognizer, *bundle_, scene.View(), rr, strategy, s.strategy));
  } else {
    // Each object class is registered in its own region (label 0, background, is not).
    std::vector<int> classes;
    for (int32_t l : regions->data)
      if (l != 0 && bundle_->Find(l) != nullptr && std::find(classes.begin(), classes.end(), l) == classes.end()) classes.push_back(l);
    std::sort(classes.begin(), classes.end());
    for (int c : classes) {
      SP_RETURN_IF_ERROR(stop("between class regions"));
      if (!req.object_ids.empty() && std::find(req.object_ids.begin(), req.object_ids.end(), c) == req.object_ids.end()) continue;
      std::vector<uint8_t> keep(regions->size());
      for (size_t i = 0; i < keep.size(); ++i) keep[i] = regions->data[i] == c;
      if (seg == "predicted" && req.region_dilation_px != 0) {
        const int r = req.region_dilation_px > 0 ? req.region_dilation_px : bundle_->midlevel_settings().region_dilation_px;
        if (r > 0) keep = DilateMask(keep, regions->width, regions->height, r);
      }
      const PreparedScene::Region region = scene.Restrict(keep);
      const RecognitionScene view{&scene.intrinsics, &scene.depth, &region.explainable, &region.points};
      RecognitionRequest one = rr;
      one.object_ids = {c};
      SP_ASSIGN_OR_RETURN(RecognitionResult r, RunRegistration(*recognizer, *bundle_, view, one, strategy, s.strategy));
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
  SP_RETURN_IF_ERROR(Verify(*bundle_, name, vmode, frame, scene.explainable, req, &rec.detections, &out));

  out.detections = Keep(std::move(rec.detections), req, *bundle_);
  if (seg == "predicted") {
    if (!req.want_labels) {
      out.labels = LabelImage();
      out.confidence = Image<float>();
    }
  } else if (req.want_labels) {
    SP_RETURN_IF_ERROR(stop("before the label image"));
    t = Now();
    SP_ASSIGN_OR_RETURN(out.labels, LabelsFromDetections(*bundle_, out.detections, frame.intrinsics,
                                                         frame.depth, s.label_tolerance_m));
    out.timings.push_back({"labels", MsSince(t)});
  }
  return out;
}

absl::StatusOr<LabelImage> LabelsFromDetections(const ModelBundle& bundle,
                                                const std::vector<Detection>& detections,
                                                const Intrinsics& k, const DepthImage& depth,
                                                double tolerance_m) {
  LabelImage labels(k.width, k.height);
  for (const Detection& d : detections) {  // highest score first: earlier ones keep pixels
    const BundleObject* o = bundle.Find(d.object_id);
    if (o == nullptr) return absl::NotFoundError(absl::StrCat("unknown object id ", d.object_id));
    RenderObject r;
    if (!o->mesh.triangles.empty()) {
      r.mesh = &o->mesh;
    } else {
      r.points = &o->surface;
    }
    r.pose = d.pose;
    SP_ASSIGN_OR_RETURN(RenderResult img, Render({r}, k));
    for (size_t i = 0; i < labels.size(); ++i) {
      const float zr = img.depth.data[i], zm = depth.data[i];
      if (zr > 0 && zm > 0 && labels.data[i] == 0 && std::abs(zr - zm) <= tolerance_m) {
        labels.data[i] = d.object_id;
      }
    }
  }
  return labels;
}

}  // namespace scenepose
