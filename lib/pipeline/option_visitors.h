// JSON visitors (model/settings_json.h) of the option structs below the pipelines that
// more than one pipeline stores in its settings. Include from .cc files only.
#pragma once

#include "model/settings_json.h"
#include "pipeline/preprocess.h"
#include "registration/model_library.h"
#include "registration/obj_rec_ransac.h"
#include "registration/pcl_obj_rec_ransac.h"
#include "registration/ppf_model.h"
#include "registration/ppf_recognizer.h"
#include "segmentation/linear_svm.h"

namespace scenepose {

template <class V>
void Visit(SupportPlaneOptions& o, V&& v) {
  v("inlier_distance_m", o.inlier_distance_m);
  v("iterations", o.iterations);
  v("min_inlier_fraction", o.min_inlier_fraction);
  v("max_behind_fraction", o.max_behind_fraction);
  v("min_extent_m", o.min_extent_m);
  v("keep_above_m", o.keep_above_m);
  v("max_scoring_points", o.max_scoring_points);
  v("max_fit_points", o.max_fit_points);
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
  v("whole_scene_max_hypotheses_per_sample", o.whole_scene_max_hypotheses_per_sample);
  v("quick_test_points", o.quick_test_points);
  v("quick_min_score", o.quick_min_score);
  v("acceptance_test_points", o.acceptance_test_points);
  v("max_overlap_fraction", o.max_overlap_fraction);
  v("conflict_block_px", o.conflict_block_px);
  v("max_refined", o.max_refined);
  v("max_refined_verified", o.max_refined_verified);
  v("cluster_before_refinement", o.cluster_before_refinement);
  v("duplicate_block_share", o.duplicate_block_share);
  v("icp_iterations", o.icp_iterations);
  v("with_published_selection", o.with_published_selection);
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
void Visit(PpfModelOptions& o, V&& v) {
  v("sampling_step_fraction", o.sampling_step_fraction);
  v("distance_step_fraction", o.distance_step_fraction);
  v("angle_bins", o.angle_bins);
  v("normal_cluster_deg", o.normal_cluster_deg);
  v("flat_step_factor", o.flat_step_factor);
  v("flat_cluster_deg", o.flat_cluster_deg);
  v("refine_voxel_m", o.refine_voxel_m);
}
template <class V>
void Visit(PpfOptions& o, V&& v) {
  v("reference_stride", o.reference_stride);
  v.Enum("spreading", o.spreading, ParsePpfSpreading, PpfSpreadingName);
  v("spread_margin", o.spread_margin);
  v("vote_once", o.vote_once);
  v("peaks_per_reference", o.peaks_per_reference);
  v("min_votes", o.min_votes);
  v("cluster_distance_fraction", o.cluster_distance_fraction);
  v("cluster_angle_deg", o.cluster_angle_deg);
  v("max_clusters", o.max_clusters);
  v("max_candidates", o.max_candidates);
  v("icp_iterations", o.icp_iterations);
  v("scene_normal_radius_m", o.scene_normal_radius_m);
  v("match_tolerance_m", o.match_tolerance_m);
  v("max_overlap_fraction", o.max_overlap_fraction);
  v.Object("acceptance", o.acceptance);
}
template <class V>
void Visit(LinearSvmOptions& o, V&& v) {
  v("c", o.c);
  v("epsilon", o.epsilon);
  v("cache_mb", o.cache_mb);
  v.Enum("solver", o.solver, ParseSvmSolver, SvmSolverName);
  v("liblinear_epsilon", o.liblinear_epsilon);
  v("liblinear_seed", o.liblinear_seed);
}

}  // namespace scenepose
