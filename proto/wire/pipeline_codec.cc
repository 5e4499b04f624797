#include "wire/pipeline_codec.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"

namespace scenepose {
namespace {

void SetVector(const Eigen::Vector3d& v, pb::Vector3* out) {
  out->set_x(v.x());
  out->set_y(v.y());
  out->set_z(v.z());
}

}  // namespace

absl::StatusOr<PipelineRequest> RequestFromProto(const pb::EstimateRequest& r) {
  PipelineRequest out;
  out.pipeline = r.pipeline();
  SP_ASSIGN_OR_RETURN(out.recognizer, ParseRecognizer(r.recognizer()));
  // Whether the name is one of the pipeline's: Pipeline::Check asks its plug-in.
  out.registration = r.registration();
  SP_ASSIGN_OR_RETURN(out.segmentation, ParseSegmentation(r.segmentation()));
  if (out.segmentation == SegmentationChoice::kGroundTruth) {  // the wire carries no labels
    return absl::InvalidArgumentError("segmentation '" + r.segmentation() +
                                      "'; expected \"\", none or predicted");
  }
  out.object_ids.assign(r.object_ids().begin(), r.object_ids().end());
  out.score_threshold = r.score_threshold();
  if (!std::isfinite(out.score_threshold) || out.score_threshold < 0 || out.score_threshold > 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("score_threshold = ", r.score_threshold(), "; expected [0, 1]"));
  }
  out.max_instances_per_object =
      static_cast<int>(std::min<uint32_t>(r.max_instances_per_object(), 1u << 20));
  if (r.has_workspace()) {
    Box3 b;
    b.min = Eigen::Vector3f(r.workspace().min_m().x(), r.workspace().min_m().y(),
                            r.workspace().min_m().z());
    b.max = Eigen::Vector3f(r.workspace().max_m().x(), r.workspace().max_m().y(),
                            r.workspace().max_m().z());
    out.workspace = b;
  }
  out.want_labels = r.return_label_image();
  out.environment = r.environment();
  out.seed = r.seed();
  if (!r.verification().empty()) {
    SP_ASSIGN_OR_RETURN(out.verification, ParseVerificationMode(r.verification()));
  }
  if (r.has_support_workspace() && r.support_workspace().enabled()) {
    SupportWorkspaceOptions s;
    if (r.support_workspace().margin_m() != 0) s.margin_m = r.support_workspace().margin_m();
    if (r.support_workspace().max_height_m() != 0)
      s.max_height_m = r.support_workspace().max_height_m();
    out.support_workspace = s;
  }
  if (r.targets_size() > 0) {
    out.object_ids.clear();
    for (const auto& t : r.targets()) {
      if (out.instance_limits.count(t.object_id())) {
        return absl::InvalidArgumentError(
            absl::StrCat("targets: object ", t.object_id(), " appears twice"));
      }
      out.object_ids.push_back(t.object_id());
      out.instance_limits[t.object_id()] =
          static_cast<int>(std::min<uint32_t>(t.instances(), 1u << 20));
    }
  }
  SP_RETURN_IF_ERROR(out.Validate());
  return out;
}

void SceneToProto(const SceneFusion& scene, pb::EstimateResponse* out) {
  out->set_scene_views(static_cast<uint32_t>(scene.views()));
  for (const SceneInstance& s : scene.instances()) {
    pb::SceneInstance* p = out->add_scene_instances();
    p->set_id(s.id);
    p->set_object_id(s.object_id);
    p->set_object_name(s.object_name);
    TransformToProto(s.pose_in_world, p->mutable_pose_in_world());
    p->set_probability(static_cast<float>(s.probability));
    for (int v : s.views) p->add_views(static_cast<uint32_t>(v));
    p->set_seen_views(static_cast<uint32_t>(s.seen_views));
    p->set_free_space_share(static_cast<float>(s.free_space_share));
  }
}

void ResultToProto(const PipelineResult& result, bool with_labels, pb::EstimateResponse* out) {
  out->set_pipeline(result.pipeline);
  out->set_verification(VerificationModeName(result.verification));
  out->set_calibrated(result.calibrated);
  for (const Detection& d : result.detections) {
    pb::Detection* p = out->add_detections();
    p->set_object_id(d.object_id);
    p->set_object_name(d.object_name);
    p->set_score(static_cast<float>(d.score));
    p->set_raw_score(static_cast<float>(d.raw_score));
    const Eigen::Matrix3d R = d.pose.linear();
    for (int i = 0; i < 9; ++i) p->add_rotation(R(i / 3, i % 3));
    const Eigen::Quaterniond q(R);
    p->mutable_quaternion()->set_x(q.x());
    p->mutable_quaternion()->set_y(q.y());
    p->mutable_quaternion()->set_z(q.z());
    p->mutable_quaternion()->set_w(q.w());
    SetVector(d.pose.translation(), p->mutable_translation_m());
    p->set_fit_error_m(d.fit_error_m);
    p->set_visible_fraction(static_cast<float>(d.visible_fraction));
    p->set_inliers(d.inliers);
    p->set_inlier_fraction(static_cast<float>(d.inlier_fraction));
    p->mutable_box()->set_x_min(d.box.x_min);
    p->mutable_box()->set_y_min(d.box.y_min);
    p->mutable_box()->set_x_max(d.box.x_max);
    p->mutable_box()->set_y_max(d.box.y_max);
    p->set_label(d.object_id);
    p->set_track_id(d.track_id);
    if (d.pose_in_world.has_value()) TransformToProto(*d.pose_in_world, p->mutable_pose_in_world());
  }
  if (with_labels && !result.labels.empty()) {
    pb::LabelImage* l = out->mutable_label_image();
    l->set_width(result.labels.width);
    l->set_height(result.labels.height);
    std::string bytes(result.labels.size() * 2, '\0');
    for (size_t i = 0; i < result.labels.size(); ++i) {
      const uint16_t v = static_cast<uint16_t>(result.labels.data[i]);
      bytes[2 * i] = static_cast<char>(v & 0xff);
      bytes[2 * i + 1] = static_cast<char>(v >> 8);
    }
    l->set_labels_uint16_le(std::move(bytes));
    if (result.confidence.size() == result.labels.size()) {
      std::string conf(result.confidence.size(), '\0');
      for (size_t i = 0; i < conf.size(); ++i) {
        const float c = std::clamp(result.confidence.data[i], 0.0f, 1.0f);
        conf[i] = static_cast<char>(static_cast<uint8_t>(std::lround(255.0f * c)));
      }
      l->set_confidence_u8(std::move(conf));
    }
  }
  for (const auto& t : result.timings) {
    pb::StageTiming* st = out->add_timings();
    st->set_stage(t.stage);
    st->set_ms(t.ms);
  }
}

}  // namespace scenepose
