#include "model/pipeline_settings.h"

#include <set>

#include <nlohmann/json.hpp>

#include "core/status_macros.h"

namespace scenepose {
namespace {
using nlohmann::json;

// Each options struct is described once by a visitor used for both directions.
template <class V>
void Visit(SupportPlaneOptions& o, V&& v) {
  v("inlier_distance_m", o.inlier_distance_m);
  v("iterations", o.iterations);
  v("min_inlier_fraction", o.min_inlier_fraction);
  v("max_behind_fraction", o.max_behind_fraction);
  v("min_extent_m", o.min_extent_m);
  v("keep_above_m", o.keep_above_m);
  v("max_scoring_points", o.max_scoring_points);
  v("seed", o.seed);
}
template <class V>
void Visit(PreprocessOptions& o, V&& v) {
  v("remove_support_plane", o.remove_support_plane);
  v("min_plane_image_fraction", o.min_plane_image_fraction);
  v("voxel_leaf_m", o.voxel.leaf_m);
  v("normal_radius_m", o.normals.radius_m);
  v.Object("plane", o.plane);
}
template <class V>
void Visit(ModelLibraryOptions& o, V&& v) {
  v("pair_width_fraction", o.pair_width_fraction);
  v("max_pair_width_m", o.max_pair_width_m);
  v("pair_width_tolerance_m", o.pair_width_tolerance_m);
  v("library_voxel_m", o.library_voxel_m);
  v("test_voxel_m", o.test_voxel_m);
  v("angle_bin_rad", o.angle_bin_rad);
  v("max_coplanarity_rad", o.limits.max_coplanarity_rad);
  v("min_normal_line_rad", o.limits.min_normal_line_rad);
}
template <class V>
void Visit(AcceptanceOptions& o, V&& v) {
  v("match_tolerance_m", o.match_tolerance_m);
  v("min_score", o.min_score);
  v("min_visible_fraction", o.min_visible_fraction);
  v("max_penalty_fraction", o.max_penalty_fraction);
}
template <class V>
void Visit(ObjRecRansacOptions& o, V&& v) {
  v("angle_tolerance_rad", o.angle_tolerance_rad);
  v("relative_object_size", o.relative_object_size);
  v("success_probability", o.success_probability);
  v("min_samples", o.min_samples);
  v("max_samples", o.max_samples);
  v("max_hypotheses_per_sample", o.max_hypotheses_per_sample);
  v("quick_test_points", o.quick_test_points);
  v("quick_min_score", o.quick_min_score);
  v("acceptance_test_points", o.acceptance_test_points);
  v("max_overlap_fraction", o.max_overlap_fraction);
  v("conflict_block_px", o.conflict_block_px);
  v("max_refined", o.max_refined);
  v("max_refined_verified", o.max_refined_verified);
  v("icp_iterations", o.icp_iterations);
  v.Object("acceptance", o.acceptance);
}
template <class V>
void Visit(PclObjRecRansacOptions& o, V&& v) {
  v("pair_width_fraction", o.pair_width_fraction);
  v("voxel_m", o.voxel_m);
  v("visibility", o.visibility);
  v("relative_object_size", o.relative_object_size);
  v("relative_num_of_illegal_pts", o.relative_num_of_illegal_pts);
  v("intersection_fraction", o.intersection_fraction);
  v("max_coplanarity_angle_deg", o.max_coplanarity_angle_deg);
  v("success_probability", o.success_probability);
  v.Object("scoring", o.scoring);
}
template <class V>
void Visit(StrategyOptions& o, V&& v) {
  v("t_d_m", o.t_d_m);
  v("max_rounds", o.max_rounds);
  v("max_explained_fraction", o.max_explained_fraction);
}
template <class V>
void Visit(BaselineSettings& o, V&& v) {
  v("label_tolerance_m", o.label_tolerance_m);
  v.Object("preprocess", o.preprocess);
  v.Object("model_library", o.library);
  v.Object("orr", o.orr);
  v.Object("pcl", o.pcl);
  v.Object("strategy", o.strategy);
}
template <class V>
void Visit(LinearSvmOptions& o, V&& v) {
  v("c", o.c);
  v("epsilon", o.epsilon);
  v("cache_mb", o.cache_mb);
}
template <class V>
void Visit(MidlevelOptions& o, V&& v) {
  v("voxel_m", o.voxel_m);
  v("normal_radius_m", o.normal_radius_m);
  v("cshot_radius_m", o.cshot_radius_m);
  v("codewords", o.codewords);
  v("codebook_samples", o.codebook_samples);
  v("lab_levels", o.lab_levels);
  v("integral_scale", o.integral_scale);
  v("window_m", o.window_m);
  v("patches_per_view", o.patches_per_view);
  v("min_window_points", o.min_window_points);
  v("seed", o.seed);
  v.Object("svm", o.svm);
}
template <class V>
void Visit(MidlevelSettings& o, V&& v) {
  v("default_registration", o.default_registration);
  v("region_dilation_px", o.region_dilation_px);
  v("color_codebook", o.color_codebook);
  v("shape_codebook", o.shape_codebook);
  v("svm", o.svm);
  v.Object("segmentation", o.segmentation);
}
template <class V>
void Visit(SiftOptions& o, V&& v) {
  v("max_features", o.max_features);
  v("octave_layers", o.octave_layers);
  v("contrast_threshold", o.contrast_threshold);
  v("edge_threshold", o.edge_threshold);
  v("sigma", o.sigma);
  v("crop_to_mask", o.crop_to_mask);
}
template <class V>
void Visit(MatchOptions& o, V&& v) {
  v("ratio", o.ratio);
  v("ratio_distinct_m", o.ratio_distinct_m);
  v("ratio_neighbours", o.ratio_neighbours);
  v("kd_trees", o.kd_trees);
  v("checks", o.checks);
}
template <class V>
void Visit(MeanShiftOptions& o, V&& v) {
  v("bandwidth_m", o.bandwidth_m);
  v("max_iterations", o.max_iterations);
  v("convergence_m", o.convergence_m);
  v("min_cluster_size", o.min_cluster_size);
}
template <class V>
void Visit(SorsacOptions& o, V&& v) {
  v("epsilon_m", o.epsilon_m);
  v("tau", o.tau);
  v("drop_per_iteration", o.drop_per_iteration);
  v("d_tau_m", o.d_tau_m);
  v("min_inliers", o.min_inliers);
  v("ransac_iterations", o.ransac_iterations);
  v("ransac_stop_at_tau", o.ransac_stop_at_tau);
}
template <class V>
void Visit(CombineOptions& o, V&& v) {
  v("merge_agreement", o.merge_agreement);
  v("overlap_fraction", o.overlap_fraction);
  v("box_shrink", o.box_shrink);
}
template <class V>
void Visit(TexturedOptions& o, V&& v) {
  v.Object("plane", o.plane);
  v.Object("sift", o.sift);
  v.Object("match", o.match);
  v.Object("mean_shift", o.mean_shift);
  v.Object("sorsac", o.sorsac);
  v.Object("combine", o.combine);
  v("half_score_inliers", o.score.half_score_inliers);
}
template <class V>
void Visit(TexturedSettings& o, V&& v) {
  v("default_registration", o.default_registration);
  v("features", o.features);
  v.Object("options", o.options);
}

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
  v("default_mode", o.default_mode);
  v("voxel_m", o.objects.voxel_m);
  v("max_violation_fraction", o.options.max_violation_fraction);
  v("min_inlier_px", o.options.min_inlier_px);
  v("max_candidates", o.options.max_candidates);
  v.Object("evidence", o.options.evidence);
  v.Object("selection", o.options.selection);
  v.Object("pcl", o.options.pcl);
}

struct Writer {
  json& j;
  template <class T>
  void operator()(const char* key, T& value) { j[key] = value; }
  template <class T>
  void Object(const char* key, T& value) {
    json sub = json::object();
    Visit(value, Writer{sub});
    j[key] = sub;
  }
};

struct Reader {
  const json& j;
  std::string path;
  absl::Status* status;
  std::set<std::string> known;  // every key the visitor names, present or not
  template <class T>
  void operator()(const char* key, T& value) {
    known.insert(key);
    if (!status->ok() || !j.contains(key)) return;
    try {
      value = j.at(key).get<T>();
    } catch (const std::exception& e) {
      *status = absl::InvalidArgumentError(path + key + ": " + e.what());
    }
  }
  template <class T>
  void Object(const char* key, T& value) {
    known.insert(key);
    if (!status->ok() || !j.contains(key)) return;
    Read(j.at(key), path + key + ".", value, status);
  }
  template <class T>
  static void Read(const json& j, const std::string& path, T& value, absl::Status* status) {
    if (!j.is_object()) {
      *status = absl::InvalidArgumentError(path + ": expected an object");
      return;
    }
    Reader r{j, path, status, {}};
    Visit(value, r);
    if (!status->ok()) return;
    for (const auto& [k, unused] : j.items()) {
      if (!r.known.count(k)) {
        *status = absl::InvalidArgumentError("unknown setting " + path + k);
        return;
      }
    }
  }
};

// Both settings types go through the same visitor in both directions.
template <class T>
std::string ToJson(const T& s) {
  json j = json::object();
  T copy = s;
  Visit(copy, Writer{j});
  return j.dump(2);
}

template <class T>
absl::StatusOr<T> FromJson(const std::string& text, const char* what) {
  const json j = json::parse(text, nullptr, false);
  if (j.is_discarded()) return absl::InvalidArgumentError(std::string(what) + ": not valid JSON");
  T s;
  absl::Status status;
  Reader::Read(j, "", s, &status);
  if (!status.ok()) return status;
  return s;
}

}  // namespace

std::string SettingsToJson(const BaselineSettings& s) { return ToJson(s); }
std::string MidlevelSettingsToJson(const MidlevelSettings& s) { return ToJson(s); }
std::string TexturedSettingsToJson(const TexturedSettings& s) { return ToJson(s); }
std::string VerificationSettingsToJson(const VerificationSettings& s) { return ToJson(s); }

absl::StatusOr<VerificationSettings> VerificationSettingsFromJson(const std::string& text) {
  SP_ASSIGN_OR_RETURN(VerificationSettings s, FromJson<VerificationSettings>(text, "verification settings"));
  SP_RETURN_IF_ERROR(s.options.Validate());
  SP_RETURN_IF_ERROR(s.objects.Validate());
  SP_RETURN_IF_ERROR(ParseVerificationMode(s.default_mode).status());
  return s;
}

absl::StatusOr<PoseSampler> ParsePoseSampler(const std::string& name) {
  if (name == "SORSAC") return PoseSampler::kSorsac;
  if (name == "RANSAC") return PoseSampler::kRansac;
  return absl::InvalidArgumentError("unknown registration '" + name + "' for the textured pipeline; expected SORSAC or RANSAC");
}

absl::StatusOr<TexturedSettings> TexturedSettingsFromJson(const std::string& text) {
  SP_ASSIGN_OR_RETURN(TexturedSettings s, FromJson<TexturedSettings>(text, "textured settings"));
  SP_RETURN_IF_ERROR(s.options.Validate());
  SP_RETURN_IF_ERROR(ParsePoseSampler(s.default_registration).status());
  return s;
}

absl::StatusOr<BaselineSettings> SettingsFromJson(const std::string& text) {
  SP_ASSIGN_OR_RETURN(BaselineSettings s, FromJson<BaselineSettings>(text, "pipeline settings"));
  SP_RETURN_IF_ERROR(s.preprocess.Validate());
  SP_RETURN_IF_ERROR(s.library.Validate());
  SP_RETURN_IF_ERROR(s.orr.Validate());
  return s;
}

absl::StatusOr<MidlevelSettings> MidlevelSettingsFromJson(const std::string& text) {
  SP_ASSIGN_OR_RETURN(MidlevelSettings s, FromJson<MidlevelSettings>(text, "midlevel settings"));
  SP_RETURN_IF_ERROR(s.segmentation.Validate());
  SP_RETURN_IF_ERROR(ParseRegistrationStrategy(s.default_registration).status());
  if (s.region_dilation_px < 0 || s.region_dilation_px > 200) {
    return absl::InvalidArgumentError("midlevel region_dilation_px must be in [0, 200]");
  }
  return s;
}

}  // namespace scenepose
