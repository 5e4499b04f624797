#include "model/verification_settings.h"

#include "core/status_macros.h"
#include "model/settings_json.h"

namespace scenepose {

template <class V>
void Visit(EvidenceOptions& o, V&& v) {
  v("depth_tolerance_m", o.depth_tolerance_m);
  v("normal_agreement_deg", o.normal_agreement_deg);
  v("color_tolerance", o.color_tolerance);
  v("min_color_sum", o.min_color_sum);
  v("edge_gap_m", o.edge_gap_m);
  v("edge_probe_px", o.edge_probe_px);
  v("clutter_radius_m", o.clutter_radius_m);
  v("smooth_step_m", o.smooth_step_m);
  v("smooth_step_per_m2", o.smooth_step_per_m2);
  v("smooth_normal_deg", o.smooth_normal_deg);
  v("normal_radius_m", o.normal_radius_m);
  v("violation_edge_px", o.violation_edge_px);
  v("hue_tolerance_deg", o.hue_tolerance_deg);
  v("hue_min_saturation", o.hue_min_saturation);
}
template <class V>
void Visit(SelectionOptions& o, V&& v) {
  v("outlier_weight", o.outlier_weight);
  v("clutter_weight", o.clutter_weight);
  v("duplicity_weight", o.duplicity_weight);
  v("max_moves", o.max_moves);
}
template <class V>
void Visit(PclVerifierOptions& o, V&& v) {
  v("resolution_m", o.resolution_m);
  v("inlier_threshold_m", o.inlier_threshold_m);
  v("occlusion_threshold_m", o.occlusion_threshold_m);
  v("go_regularizer", o.go_regularizer);
  v("go_clutter_regularizer", o.go_clutter_regularizer);
  v("go_clutter_radius_m", o.go_clutter_radius_m);
  v("papazov_support", o.papazov_support);
  v("papazov_penalty", o.papazov_penalty);
  v("papazov_conflict", o.papazov_conflict);
}
template <class V>
void Visit(VerificationSettings& o, V&& v) {
  v.Enum("default_mode", o.default_mode, ParseVerificationMode, VerificationModeName);
  v("voxel_m", o.objects.voxel_m);
  v("max_violation_fraction", o.options.max_violation_fraction);
  v("min_inlier_px", o.options.min_inlier_px);
  v("max_candidates", o.options.max_candidates);
  v.Object("evidence", o.options.evidence);
  v.Object("selection", o.options.selection);
  v.Object("pcl", o.options.pcl);
}

std::string VerificationSettingsToJson(const VerificationSettings& s) {
  return settings_json::ToJson(s).dump(2);
}

absl::StatusOr<VerificationSettings> VerificationSettingsFromJson(const std::string& text) {
  SP_ASSIGN_OR_RETURN(VerificationSettings s, settings_json::FromJsonText<VerificationSettings>(
                                                  text, "verification settings"));
  SP_RETURN_IF_ERROR(s.options.Validate());
  SP_RETURN_IF_ERROR(s.objects.Validate());
  return s;
}

}  // namespace scenepose
