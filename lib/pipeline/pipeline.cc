#include "pipeline/pipeline.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/status_macros.h"
#include "pipeline/pipeline_kind.h"

namespace scenepose {

const LoadedPipeline* Pipeline::Find(const std::string& name) const {
  // Only pipelines put artefacts into a bundle (pipeline/pipeline_kind.h), and every one is a
  // LoadedPipeline.
  return dynamic_cast<const LoadedPipeline*>(
      bundle_->artefacts(name.empty() ? bundle_->default_pipeline() : name));
}

std::vector<std::string> Pipeline::RecognizerNames(const std::string& name) const {
  std::vector<std::string> out;
  const LoadedPipeline* p = Find(name);
  if (p == nullptr) return out;
  for (RecognizerChoice r : p->recognizers()) out.push_back(RecognizerName(r));
  if (std::find(out.begin(), out.end(), "ppf") != out.end())
    out.push_back(RecognizerName(RecognizerChoice::kUnion));
  return out;
}

absl::StatusOr<std::vector<int>> Pipeline::Check(const PipelineRequest& req) const {
  SP_RETURN_IF_ERROR(req.Validate());
  // A repeated object id would rerun registration for it: keep the first of each. More
  // distinct ids than the bundle has objects means an unknown one, so the list stops at the
  // first extra: a long request list costs at most (objects + 1) comparisons per id.
  std::vector<int> unique;
  for (int id : req.object_ids) {
    if (unique.size() > bundle_->objects().size()) break;
    if (std::find(unique.begin(), unique.end(), id) == unique.end()) unique.push_back(id);
  }
  std::vector<int> known_needed = unique;
  if (req.given_poses != nullptr) {
    for (const Detection& d : *req.given_poses) known_needed.push_back(d.object_id);
  }
  for (int id : known_needed) {
    if (bundle_->Find(id) == nullptr) {
      std::string known;
      for (const auto& o : bundle_->objects())
        absl::StrAppend(&known, known.empty() ? "" : ", ", o.id);
      return absl::InvalidArgumentError(
          absl::StrCat("unknown object id ", id, "; bundle ", bundle_->id(), " has ", known));
    }
  }
  const LoadedPipeline* p = Find(req.pipeline);
  if (p == nullptr) {
    return absl::InvalidArgumentError("unknown pipeline '" + req.pipeline + "'; this bundle has: " +
                                      absl::StrJoin(bundle_->pipelines(), ", "));
  }
  // What the pipeline's plug-in declares it takes.
  const PipelineKind& kind = p->kind();
  const std::vector<std::string> regs = kind.registrations();
  if (!req.registration.empty() &&
      std::find(regs.begin(), regs.end(), req.registration) == regs.end()) {
    return absl::InvalidArgumentError(
        "registration '" + req.registration + "' is not one of pipeline " + kind.name() + "'s" +
        (regs.empty() ? " (it takes none)" : "; expected " + absl::StrJoin(regs, ", ")));
  }
  const std::vector<SegmentationChoice> segs = kind.segmentations();
  if (req.segmentation != SegmentationChoice::kDefault &&
      std::find(segs.begin(), segs.end(), req.segmentation) == segs.end()) {
    std::vector<std::string> names;
    for (SegmentationChoice s : segs) names.push_back(SegmentationName(s));
    return absl::InvalidArgumentError("segmentation '" + SegmentationName(req.segmentation) +
                                      "' is not one of pipeline " + kind.name() + "'s; expected " +
                                      absl::StrJoin(names, ", "));
  }
  return unique;
}

absl::StatusOr<PipelineResult> Pipeline::Run(const Frame& frame, const PipelineRequest& req) const {
  SP_ASSIGN_OR_RETURN(std::vector<int> unique, Check(req));
  if (unique.size() != req.object_ids.size()) {
    PipelineRequest once = req;
    once.object_ids = std::move(unique);
    return Run(frame, once);
  }
  SP_ASSIGN_OR_RETURN(PipelineResult result, Find(req.pipeline)->Run(*bundle_, frame, req));
  if (frame.camera_to_world.has_value()) {
    for (Detection& d : result.detections) d.pose_in_world = *frame.camera_to_world * d.pose;
    for (Detection& d : result.candidates) d.pose_in_world = *frame.camera_to_world * d.pose;
  }
  return result;
}

}  // namespace scenepose
