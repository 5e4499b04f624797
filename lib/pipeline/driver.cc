#include "pipeline/driver.h"

#include <Eigen/SVD>
#include <algorithm>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "core/timing.h"

namespace scenepose {
namespace {

// Orders a recogniser's candidates best first, keeping the order of equal scores.
void SortByScore(std::vector<Detection>* d) {
  std::stable_sort(d->begin(), d->end(),
                   [](const Detection& a, const Detection& b) { return a.score > b.score; });
}

bool SameSize(const LabelImage& l, const Frame& f) {
  return l.width == f.intrinsics.width && l.height == f.intrinsics.height;
}

}  // namespace

absl::StatusOr<double> RecognizeStage::RawScore(const RecognitionScene&,
                                                int,
                                                const Eigen::Isometry3d&) const {
  return absl::InvalidArgumentError("recognizer " + name() + " cannot score given poses");
}

StageDriver::StageDriver(const ModelBundle& bundle,
                         const StageRun& run,
                         const Frame& frame,
                         const PipelineRequest& request)
    : bundle_(bundle),
      run_(run),
      frame_(frame),
      req_(request),
      budget_(request.scratch_budget_bytes) {}

absl::Status StageDriver::Check() {
  if (run_.recognizer == nullptr)
    return absl::InternalError("pipeline " + run_.pipeline + " passed no recognizer");
  const SegmentationChoice seg = run_.segmentation;
  if (!run_.stages.preprocess && seg != SegmentationChoice::kNone) {
    return absl::InvalidArgumentError("pipeline " + run_.pipeline +
                                      " has no segmenter; use segmentation none");
  }
  if (seg == SegmentationChoice::kPredicted && run_.segmenter == nullptr) {
    return absl::InvalidArgumentError("pipeline " + run_.pipeline +
                                      " has no segmenter; use segmentation none or groundtruth");
  }
  if (seg == SegmentationChoice::kForeground && run_.foreground == nullptr) {
    return absl::InvalidArgumentError(
        "pipeline " + run_.pipeline +
        " has no foreground / background stage; use segmentation none, predicted or groundtruth");
  }
  if (seg == SegmentationChoice::kGroundTruth) {
    if (req_.ground_truth_labels == nullptr) {
      return absl::InvalidArgumentError(
          "segmentation groundtruth needs a label image (the dataset's labels/)");
    }
    if (!SameSize(*req_.ground_truth_labels, frame_))
      return absl::InvalidArgumentError("ground-truth labels differ in size from the frame");
  }
  if (seg == SegmentationChoice::kPredicted && req_.precomputed_labels != nullptr &&
      !SameSize(*req_.precomputed_labels, frame_)) {
    return absl::InvalidArgumentError("precomputed labels differ in size from the frame");
  }
  SP_ASSIGN_OR_RETURN(vmode_, VerificationModeOf(bundle_, req_));
  out_.pipeline = run_.pipeline;
  out_.segmentation = seg;
  out_.registration = run_.registration;
  out_.recognizer = run_.recognizer->name();
  return absl::OkStatus();
}

absl::Status StageDriver::Prepare() {
  if (!run_.stages.preprocess) return absl::OkStatus();  // the recogniser prepares the frame
  const SegmentationChoice seg = run_.segmentation;
  const size_t pixels = static_cast<size_t>(std::max(0, frame_.intrinsics.width)) *
                        std::max(0, frame_.intrinsics.height);
  auto t = Now();
  PreprocessOptions po = *run_.stages.preprocess;
  po.workspace = req_.workspace;
  po.support_workspace = req_.support_workspace;
  po.normals.threads = req_.threads;
  // A recogniser that reads no points needs no voxel grid and normals, unless a segmenter or
  // a refinement reads them.
  po.scene_points = run_.recognizer->needs_points() || seg == SegmentationChoice::kPredicted ||
                    seg == SegmentationChoice::kForeground || run_.refine != nullptr;
  SP_RETURN_IF_ERROR(budget_.Reserve(absl::StrCat("preprocessing a ", frame_.intrinsics.width,
                                                  " x ", frame_.intrinsics.height, " frame"),
                                     pixels * kPreprocessBytesPerPixel));
  SP_ASSIGN_OR_RETURN(scene_, Preprocess(frame_, po));
  out_.timings.push_back({"preprocess", MsSince(t)});
  SP_RETURN_IF_ERROR(CheckCancelled(req_, "after preprocessing"));

  // Segmentation: which class region each pixel belongs to (none: one region, all classes).
  auto add_timings = [this](Segmentation* s) {
    for (auto& st : s->timings) {
      st.segmentation = true;
      out_.timings.push_back(std::move(st));
    }
    out_.segmentation_bytes = s->scratch_bytes;
  };
  if (seg == SegmentationChoice::kForeground) {
    SP_ASSIGN_OR_RETURN(Segmentation fs,
                        run_.foreground->Segment(frame_, *scene_, req_.threads, &budget_));
    add_timings(&fs);
    std::vector<uint8_t> keep(fs.labels.size());
    for (size_t i = 0; i < keep.size(); ++i) keep[i] = fs.labels.data[i] != 0;
    foreground_ = scene_->Restrict(keep);
  } else if (seg == SegmentationChoice::kGroundTruth) {
    regions_ = req_.ground_truth_labels;
    out_.timings.push_back({"segment", 0.0, true});
  } else if (seg == SegmentationChoice::kPredicted && req_.precomputed_labels != nullptr) {
    regions_ = req_.precomputed_labels;
    out_.timings.push_back({"segment", 0.0, true});
    if (req_.want_labels) out_.labels = *req_.precomputed_labels;
  } else if (seg == SegmentationChoice::kPredicted) {
    SP_ASSIGN_OR_RETURN(Segmentation ms,
                        run_.segmenter->Segment(frame_, *scene_, req_.threads, &budget_));
    add_timings(&ms);
    out_.integral_image_bytes = ms.integral_image_bytes;
    out_.labels = std::move(ms.labels);
    out_.confidence = std::move(ms.confidence);
    regions_ = &out_.labels;
  } else if (run_.reports_segment_stage) {
    out_.timings.push_back({"segment", 0.0, true});  // NS
  }
  return CheckCancelled(req_, "after segmentation");
}

absl::Status StageDriver::Recognize() {
  const auto t = Now();
  const RecognizeStage& recognizer = *run_.recognizer;
  RecognitionRequest rr;
  rr.object_ids = req_.object_ids;
  rr.seed = req_.seed == 0 ? Pipeline::kDefaultSeed : req_.seed;
  rr.threads = req_.threads;
  rr.cancelled = req_.cancelled;
  rr.scratch = &budget_;
  rr.keep_overlapping = vmode_ != VerificationMode::kNone;
  Proposals rec;
  if (req_.given_poses != nullptr) {
    if (!scene_) {
      return absl::InvalidArgumentError("pipeline " + run_.pipeline +
                                        " cannot score given poses (it prepares no scene)");
    }
    // Poses from elsewhere: the recogniser's raw score for each, then the same verification.
    for (const Detection& g : *req_.given_poses) {
      Detection d;
      d.object_id = g.object_id;
      d.pose = g.pose;
      // The nearest rotation (a results file's or BOP's ground truth is orthonormal to ~1e-3).
      const Eigen::JacobiSVD<Eigen::Matrix3d> svd(g.pose.linear(),
                                                  Eigen::ComputeFullU | Eigen::ComputeFullV);
      d.pose.linear() = svd.matrixU() * svd.matrixV().transpose();
      d.recognizer = recognizer.name();
      SP_ASSIGN_OR_RETURN(d.raw_score, recognizer.RawScore(scene_->View(), g.object_id, g.pose));
      d.score = d.raw_score;
      rec.detections.push_back(std::move(d));
    }
  } else if (foreground_) {
    RecognizeInput in{&frame_, &*scene_,
                      RecognitionScene{&scene_->intrinsics, &scene_->depth,
                                       &foreground_->explainable, &foreground_->points},
                      rr};
    SP_ASSIGN_OR_RETURN(rec, recognizer.Recognize(in));
  } else if (regions_ == nullptr) {
    rr.whole_scene = true;
    RecognizeInput in{&frame_, scene_ ? &*scene_ : nullptr,
                      scene_ ? scene_->View() : RecognitionScene{}, rr};
    SP_ASSIGN_OR_RETURN(rec, recognizer.Recognize(in));
  } else {
    SP_ASSIGN_OR_RETURN(rec, RecognizeRegions(*regions_, rr));
  }
  if (!recognizer.timing().empty()) out_.timings.push_back({recognizer.timing(), MsSince(t)});
  for (auto& st : rec.timings) out_.timings.push_back(std::move(st));
  for (auto& d : rec.detections)
    if (d.recognizer.empty()) d.recognizer = recognizer.name();
  out_.stats = rec.stats;
  explainable_ = std::move(rec.explainable);
  detections_ = std::move(rec.detections);
  if (run_.refine != nullptr && req_.given_poses == nullptr) {
    SP_RETURN_IF_ERROR(run_.refine->Refine(frame_, *scene_, regions_, &detections_, &out_.timings));
  }
  return absl::OkStatus();
}

// Each object class is registered in its own region (label 0, background, is not): the
// candidates of every region, highest score first, and the sum of their counts.
absl::StatusOr<Proposals> StageDriver::RecognizeRegions(const LabelImage& regions,
                                                        const RecognitionRequest& rr) const {
  std::vector<int> classes;
  for (int32_t l : regions.data)
    if (l != 0 && bundle_.Find(l) != nullptr &&
        std::find(classes.begin(), classes.end(), l) == classes.end())
      classes.push_back(l);
  std::sort(classes.begin(), classes.end());
  Proposals all;
  for (int c : classes) {
    SP_RETURN_IF_ERROR(CheckCancelled(req_, "between class regions"));
    if (!req_.object_ids.empty() &&
        std::find(req_.object_ids.begin(), req_.object_ids.end(), c) == req_.object_ids.end())
      continue;
    std::vector<uint8_t> keep(regions.size());
    for (size_t i = 0; i < keep.size(); ++i) keep[i] = regions.data[i] == c;
    if (run_.segmentation == SegmentationChoice::kPredicted && run_.region_dilation_px > 0)
      keep = DilateMask(keep, regions.width, regions.height, run_.region_dilation_px);
    const PreparedScene::Region region = scene_->Restrict(keep);
    RecognizeInput in{
        &frame_, &*scene_,
        RecognitionScene{&scene_->intrinsics, &scene_->depth, &region.explainable, &region.points},
        rr};
    in.request.object_ids = {c};
    SP_ASSIGN_OR_RETURN(Proposals r, run_.recognizer->Recognize(in));
    all.stats.samples += r.stats.samples;
    all.stats.hypotheses += r.stats.hypotheses;
    all.stats.accepted += r.stats.accepted;
    for (auto& d : r.detections) all.detections.push_back(std::move(d));
  }
  SortByScore(&all.detections);
  return all;
}

absl::Status StageDriver::Verify() {
  std::vector<uint8_t> explainable = scene_ ? scene_->explainable : std::move(explainable_);
  return VerifyStage(bundle_, run_.pipeline, vmode_, frame_, std::move(explainable), req_,
                     &detections_, &out_);
}

absl::Status StageDriver::Keep() {
  const LabelSource labels = run_.segmentation == SegmentationChoice::kPredicted
                                 ? LabelSource::kSegmentation
                                 : LabelSource::kDetections;
  return KeepStage(bundle_, frame_, req_, run_.stages.tail, labels, std::move(detections_), &out_);
}

absl::StatusOr<PipelineResult> StageDriver::Run() {
  SP_RETURN_IF_ERROR(Check());
  SP_RETURN_IF_ERROR(Prepare());
  SP_RETURN_IF_ERROR(Recognize());
  SP_RETURN_IF_ERROR(Verify());
  SP_RETURN_IF_ERROR(Keep());
  return std::move(out_);
}

absl::StatusOr<PipelineResult> RunStages(const ModelBundle& bundle,
                                         const StageRun& run,
                                         const Frame& frame,
                                         const PipelineRequest& request) {
  return StageDriver(bundle, run, frame, request).Run();
}

}  // namespace scenepose
