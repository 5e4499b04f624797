#include "pipeline/stages.h"

#include <algorithm>
#include <map>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "core/timing.h"
#include "render/rasterizer.h"
#include "verification/verifier.h"

namespace scenepose {

std::vector<uint8_t> DilateMask(const std::vector<uint8_t>& m, int w, int h, int r) {
  std::vector<int32_t> s(size_t(w + 1) * (h + 1), 0);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      s[size_t(y + 1) * (w + 1) + x + 1] = m[size_t(y) * w + x] + s[size_t(y) * (w + 1) + x + 1] +
                                           s[size_t(y + 1) * (w + 1) + x] -
                                           s[size_t(y) * (w + 1) + x];
  std::vector<uint8_t> out(m.size(), 0);
  for (int y = 0; y < h; ++y) {
    const int y0 = std::max(0, y - r), y1 = std::min(h, y + r + 1);
    for (int x = 0; x < w; ++x) {
      const int x0 = std::max(0, x - r), x1 = std::min(w, x + r + 1);
      const int32_t n = s[size_t(y1) * (w + 1) + x1] - s[size_t(y0) * (w + 1) + x1] -
                        s[size_t(y1) * (w + 1) + x0] + s[size_t(y0) * (w + 1) + x0];
      out[size_t(y) * w + x] = n > 0;
    }
  }
  return out;
}
std::vector<Detection> KeepDetections(std::vector<Detection> detections,
                                      const PipelineRequest& req,
                                      const ModelBundle& bundle) {
  std::vector<Detection> out;
  std::map<int, int> per_object;
  for (auto& d : detections) {
    if (d.score < req.score_threshold) continue;
    auto limit = req.instance_limits.find(d.object_id);
    const int most =
        limit != req.instance_limits.end() ? limit->second : req.max_instances_per_object;
    if (most > 0 && per_object[d.object_id] >= most) continue;
    ++per_object[d.object_id];
    if (const BundleObject* o = bundle.Find(d.object_id)) d.object_name = o->name;
    out.push_back(std::move(d));
  }
  return out;
}

absl::StatusOr<VerificationMode> VerificationModeOf(const ModelBundle& bundle,
                                                    const PipelineRequest& req) {
  if (req.verification) return *req.verification;
  return bundle.verification().default_mode;
}

// Hypothesis verification of a pipeline's candidates (every pipeline, the same way).
absl::Status VerifyStage(const ModelBundle& bundle,
                         const std::string& pipeline,
                         VerificationMode mode,
                         const Frame& frame,
                         std::vector<uint8_t> explainable,
                         const PipelineRequest& req,
                         std::vector<Detection>* detections,
                         PipelineResult* out) {
  out->verification = mode;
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
  for (const Detection& d : *detections) {
    if (in.by_recognizer.count(d.recognizer) ||
        ModelBundle::CalibrationKey(pipeline, d.recognizer) == pipeline)
      continue;
    in.by_recognizer[d.recognizer] = bundle.calibration(pipeline, d.recognizer);
  }
  in.threads = req.threads;
  in.keep_candidates = req.keep_candidates;
  SP_ASSIGN_OR_RETURN(VerificationOutput v, VerifyCandidates(in, std::move(*detections), mode,
                                                             bundle.verification().options));
  *detections = std::move(v.detections);
  out->candidates = std::move(v.all);
  out->candidate_verdicts = std::move(v.verdicts);
  out->contradicted = v.contradicted;
  out->calibrated = v.calibrated;
  out->timings.push_back({"verify", MsSince(t)});
  return absl::OkStatus();
}

absl::Status CheckCancelled(const PipelineRequest& req, const char* where) {
  if (req.cancelled && req.cancelled())
    return absl::CancelledError(std::string("stopped ") + where);
  return absl::OkStatus();
}

absl::StatusOr<LabelImage> LabelsFromDetections(const ModelBundle& bundle,
                                                const std::vector<Detection>& detections,
                                                const Intrinsics& k,
                                                const DepthImage& depth,
                                                double tolerance_m) {
  LabelImage labels(k.width, k.height);
  for (const Detection& d : detections) {  // highest score first: earlier ones keep pixels
    const BundleObject* o = bundle.Find(d.object_id);
    if (o == nullptr) return absl::NotFoundError(absl::StrCat("unknown object id ", d.object_id));
    SP_ASSIGN_OR_RETURN(RenderResult img, Render({RenderObjectOf(*o, d.pose)}, k));
    for (size_t i = 0; i < labels.size(); ++i) {
      const float zr = img.depth.data[i], zm = depth.data[i];
      if (zr > 0 && zm > 0 && labels.data[i] == 0 && std::abs(zr - zm) <= tolerance_m) {
        labels.data[i] = d.object_id;
      }
    }
  }
  return labels;
}

absl::Status KeepStage(const ModelBundle& bundle,
                       const Frame& frame,
                       const PipelineRequest& req,
                       const RunTail& tail,
                       LabelSource source,
                       std::vector<Detection> verified,
                       PipelineResult* out) {
  out->detections = KeepDetections(std::move(verified), req, bundle);
  if (source == LabelSource::kSegmentation) {
    if (!req.want_labels) {
      out->labels = LabelImage();
      out->confidence = Image<float>();
    }
    return absl::OkStatus();
  }
  if (!req.want_labels) return absl::OkStatus();
  SP_RETURN_IF_ERROR(CheckCancelled(req, "before the label image"));
  const SteadyTime t = Now();
  SP_ASSIGN_OR_RETURN(out->labels, LabelsFromDetections(bundle, out->detections, frame.intrinsics,
                                                        frame.depth, tail.label_tolerance_m));
  out->timings.push_back({"labels", MsSince(t)});
  return absl::OkStatus();
}

absl::Status FinishStages(const ModelBundle& bundle,
                          const std::string& pipeline,
                          VerificationMode mode,
                          const Frame& frame,
                          std::vector<uint8_t> explainable,
                          const PipelineRequest& req,
                          const RunTail& tail,
                          LabelSource source,
                          std::vector<Detection> candidates,
                          PipelineResult* out) {
  SP_RETURN_IF_ERROR(
      VerifyStage(bundle, pipeline, mode, frame, std::move(explainable), req, &candidates, out));
  return KeepStage(bundle, frame, req, tail, source, std::move(candidates), out);
}

}  // namespace scenepose
