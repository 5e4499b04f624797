#include "pipelines/textured/textured_pipeline.h"

#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/scratch_budget.h"
#include "core/status_macros.h"
#include "core/timing.h"
#include "io/bop_dataset.h"
#include "model/settings_json.h"
#include "pipeline/driver.h"
#include "pipeline/option_visitors.h"
#include "pipeline/settings_kind.h"

namespace scenepose {
namespace fs = std::filesystem;
using nlohmann::json;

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
  v("one_index", o.one_index);
  v("shared_neighbours", o.shared_neighbours);
  v("shared_checks", o.shared_checks);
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
  v.Enum("default_registration", o.default_registration, ParsePoseSampler, PoseSamplerName);
  v("label_tolerance_m", o.label_tolerance_m);
  v("features", o.features);
  v.Object("options", o.options);
}

absl::StatusOr<PoseSampler> ParsePoseSampler(const std::string& name) {
  if (name == "SORSAC") return PoseSampler::kSorsac;
  if (name == "RANSAC") return PoseSampler::kRansac;
  return absl::InvalidArgumentError("unknown registration '" + name +
                                    "' for the textured pipeline; expected SORSAC or RANSAC");
}

std::string PoseSamplerName(PoseSampler s) {
  return s == PoseSampler::kRansac ? "RANSAC" : "SORSAC";
}

absl::Status TexturedSettings::Validate() const {
  SP_RETURN_IF_ERROR(options.Validate());
  if (!(label_tolerance_m > 0))
    return absl::InvalidArgumentError("textured label_tolerance_m must be > 0");
  return absl::OkStatus();
}

namespace {

// SIFT matching, mean shift and SORSAC / RANSAC per cluster (RunTextured) as the stage driver's
// recognition: it prepares the frame itself (its own support plane) and times its own stages.
class TexturedRecognize final : public RecognizeStage {
 public:
  TexturedRecognize(const TexturedModel& model,
                    const TexturedOptions& options,
                    PoseSampler sampler,
                    const PipelineRequest& request)
      : model_(model), options_(options), sampler_(sampler), request_(request) {}
  std::string name() const override { return ""; }
  std::string timing() const override { return ""; }
  bool needs_points() const override { return false; }
  absl::StatusOr<Proposals> Recognize(const RecognizeInput& in) const override {
    const Frame& frame = *in.frame;
    const size_t pixels = static_cast<size_t>(std::max(0, frame.intrinsics.width)) *
                          std::max(0, frame.intrinsics.height);
    SP_RETURN_IF_ERROR(in.request.scratch->Reserve(
        absl::StrCat("the textured pipeline on a ", frame.intrinsics.width, " x ",
                     frame.intrinsics.height, " frame"),
        pixels * TexturedPipeline::kTexturedBytesPerPixel));
    TexturedRequest tr;
    tr.object_ids = in.request.object_ids;
    tr.sampler = sampler_;
    tr.seed = in.request.seed;
    tr.workspace = request_.workspace;
    tr.support_workspace = request_.support_workspace;
    tr.cancelled = request_.cancelled;
    tr.threads = in.request.threads;
    SP_ASSIGN_OR_RETURN(TexturedResult r, RunTextured(frame, model_, options_, tr));
    Proposals p;
    p.timings = {{"support_plane", r.plane_ms}, {"sift", r.sift_ms}, {"match", r.match_ms},
                 {"cluster", r.cluster_ms},     {"pose", r.pose_ms}, {"combine", r.combine_ms}};
    p.stats.samples = r.matches;
    p.stats.hypotheses = r.iterations;
    p.stats.accepted = r.hypotheses;
    p.stats.hypotheses_on_accepted = r.iterations_accepted;
    p.detections = std::move(r.detections);
    p.explainable = std::move(r.mask);
    return p;
  }

 private:
  const TexturedModel& model_;
  const TexturedOptions& options_;
  PoseSampler sampler_;
  const PipelineRequest& request_;
};

}  // namespace

// The ICARCV'14 pipeline: its own recognition (no ObjRecRANSAC, no segmenter), then the tail
// every pipeline shares.
absl::StatusOr<PipelineResult> TexturedPipeline::Run(const ModelBundle& bundle,
                                                     const Frame& frame,
                                                     const PipelineRequest& req) const {
  // Pipeline::Check has refused any segmentation but none (its kind declares no other), and
  // the driver refuses given poses: the recogniser prepares no scene to score them on.
  if (req.recognizer != RecognizerChoice::kDefault) {
    return absl::InvalidArgumentError(
        "pipeline textured matches SIFT features and has no choice of recognizer (" +
        RecognizerName(req.recognizer) + "); leave recognizer empty");
  }
  PoseSampler sampler = default_sampler_;
  if (!req.registration.empty()) {
    SP_ASSIGN_OR_RETURN(sampler, ParsePoseSampler(req.registration));
  }
  const TexturedRecognize recognize(model_, settings_.options, sampler, req);
  StageRun run;
  run.pipeline = "textured";
  run.registration = PoseSamplerName(sampler);
  run.reports_segment_stage = false;
  run.recognizer = &recognize;
  run.stages = stages();
  return RunStages(bundle, run, frame, req);
}

namespace {

// Turntable views of objects resting as modelled show only their upper faces; a textured
// model built from them misses every face a dropped object turns up (recall 0.84 -> 0.48 on
// the textured set). scenepose-synth records how it rendered the views.
absl::Status CheckTexturedViews(const BopDataset& train, bool allow_partial) {
  std::set<std::string> partial;
  for (const auto& entry : fs::directory_iterator(train.split_dir())) {
    std::ifstream in(entry.path() / "scene_info.json");
    if (!in) continue;  // recorded views: nothing to check
    const json info = json::parse(in, nullptr, false);
    if (!info.is_object()) continue;
    if (info.value("viewpoints", "turntable") == "turntable" &&
        info.value("all_orientations", "true") == "false") {
      partial.insert(info.value("object", entry.path().filename().string()));
    }
  }
  if (partial.empty() || allow_partial) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat("train textured: the views of ", absl::StrJoin(partial, ", "),
                   " show each object resting one way only, so the model would miss the faces a "
                   "dropped object turns "
                   "up; render them with `scenepose-synth views --all-orientations` (or pass "
                   "--allow-partial-views)"));
}

// SIFT keypoints of every training view inside the object's labels, lifted to 3-D and moved
// into the object frame by the view's ground-truth pose, merged across views.
absl::StatusOr<json> TrainArtefacts(const TrainContext& o, const TexturedSettings& s) {
  std::map<int, Box3> extents;
  for (const auto& obj : o.objects) extents[obj.id] = obj.extent;
  if (o.views_dir.empty())
    return absl::InvalidArgumentError(
        "train textured: --views is required (scenepose-synth views, or recorded views with "
        "poses)");
  const SteadyTime t0 = Now();
  SP_ASSIGN_OR_RETURN(BopDataset train, BopDataset::Open(o.views_dir, "train"));
  SP_RETURN_IF_ERROR(CheckTexturedViews(train, o.allow_partial_views));
  std::map<int, TexturedObjectModel> objects;
  std::map<int, int> views;
  int done = 0;
  for (const auto& ref : train.frames()) {
    SP_ASSIGN_OR_RETURN(BopFrame f, train.Read(ref));
    ++done;
    if (o.progress && done % 50 == 0)
      o.progress(absl::StrCat("textured: ", done, " / ", train.frames().size(), " views"));
    for (const GtInstance& gt : f.gt) {
      if (!extents.count(gt.object_id)) continue;  // not an object of this bundle
      if (f.labels.empty()) {
        return absl::InvalidArgumentError(absl::StrCat("train textured: view ", ref.scene_id, "/",
                                                       ref.im_id, " has no labels/ image"));
      }
      if (f.frame.color.empty()) {
        return absl::InvalidArgumentError(absl::StrCat("train textured: view ", ref.scene_id, "/",
                                                       ref.im_id, " has no colour image"));
      }
      std::vector<uint8_t> mask(f.labels.size());
      for (size_t i = 0; i < mask.size(); ++i) mask[i] = f.labels.data[i] == gt.object_id;
      SP_ASSIGN_OR_RETURN(Features3d feats, ExtractFeatures3d(f.frame, mask, s.options.sift));
      TexturedObjectModel& m = objects[gt.object_id];
      m.id = gt.object_id;
      m.extent = extents.at(gt.object_id);
      const Eigen::Isometry3d to_object = gt.pose.inverse();
      for (size_t i = 0; i < feats.size(); ++i)
        m.features.points.push_back((to_object * feats.points[i].cast<double>()).cast<float>());
      m.features.descriptors.insert(m.features.descriptors.end(), feats.descriptors.begin(),
                                    feats.descriptors.end());
      ++views[gt.object_id];
    }
  }
  std::vector<TexturedObjectModel> list;
  json per_object = json::object();
  for (const auto& [id, box] : extents) {
    auto it = objects.find(id);
    if (it == objects.end() || it->second.features.size() < 4) {
      return absl::InvalidArgumentError(
          absl::StrCat("train textured: object ", id, " has ",
                       it == objects.end() ? 0 : it->second.features.size(),
                       " SIFT features in the views of ", o.views_dir, " (need >= 4)"));
    }
    per_object[std::to_string(id)] = {{"views", views[id]},
                                      {"features", it->second.features.size()}};
    if (o.report)
      o.report->push_back(absl::StrCat("textured: object ", id, ": ", it->second.features.size(),
                                       " features from ", views[id], " views"));
    list.push_back(std::move(it->second));
  }
  SP_ASSIGN_OR_RETURN(TexturedModel model, TexturedModel::Build(std::move(list), s.options.match));
  const fs::path out = fs::path(o.out_dir) / s.features;
  std::error_code ec;
  fs::create_directories(out.parent_path(), ec);
  SP_RETURN_IF_ERROR(model.Save(out.string()));
  return json{{"views", done}, {"objects", per_object}, {"seconds", MsSince(t0) / 1e3}};
}

class Kind : public KindWithSettings<TexturedSettings> {
 public:
  std::string name() const override { return "textured"; }
  std::string summary() const override {
    return "ICARCV'14: SIFT matched to 3-D keypoint models, mean shift, SORSAC per cluster";
  }
  std::vector<std::string> registrations() const override { return {"SORSAC", "RANSAC"}; }
  // SIFT matches a picture of an object as readily as the object.
  bool calibrates_on_decoys() const override { return true; }
  std::vector<TrainFlag> train_flags() const override {
    return {
        {"--default-registration", "default_registration",
         "SORSAC | RANSAC when a request names none (default SORSAC)"},
        {"--v-tau", "options.plane.keep_above_m",
         "mask keeps points this far above the plane, m (ICARCV'14 Eq. 1: 0.005)"},
        {"--sift-contrast", "options.sift.contrast_threshold",
         "SIFT contrast threshold (Lowe: 0.04)"},
        {"--ratio", "options.match.ratio", "ratio test, 1 = off (Lowe: 0.8)"},
        {"--kd-trees", "options.match.kd_trees", "FLANN kd-trees per index"},
        {"--checks", "options.match.checks", "FLANN leaves checked per query"},
        {"--bandwidth", "options.mean_shift.bandwidth_m", "mean-shift bandwidth, m"},
        {"--min-cluster", "options.mean_shift.min_cluster_size", "smallest cluster kept"},
        {"--epsilon", "options.sorsac.epsilon_m", "SORSAC consistency epsilon, m"},
        {"--tau", "options.sorsac.tau", "SORSAC acceptance fraction (ICARCV'14: 0.8)"},
        {"--d-tau", "options.sorsac.d_tau_m", "SORSAC gives up when the sample spans less, m"},
        {"--min-inliers", "options.sorsac.min_inliers", "inliers an accepted pose needs"},
        {"--ransac-iterations", "options.sorsac.ransac_iterations",
         "RANSAC baseline budget, 0 = SORSAC's"},
        {"--ransac-full-budget", "options.sorsac.ransac_stop_at_tau",
         "the RANSAC baseline always spends its whole budget (no stop at tau)", "false"},
        {"--overlap-fraction", "options.combine.overlap_fraction",
         "overlap that suppresses the weaker hypothesis"},
    };
  }
  absl::StatusOr<json> Train(const TrainContext& ctx, const json& j) const override {
    SP_ASSIGN_OR_RETURN(TexturedSettings s, Parse(j));
    return TrainArtefacts(ctx, s);
  }
  absl::StatusOr<std::shared_ptr<const LoadedPipeline>> Load(
      const json& j,
      const ModelBundle& bundle,
      const LoadedPipelines&,
      const BundleLoadOptions&) const override {
    SP_ASSIGN_OR_RETURN(TexturedSettings s, Parse(j));
    SP_ASSIGN_OR_RETURN(
        TexturedModel model,
        TexturedModel::Load((fs::path(bundle.dir()) / s.features).string(), s.options.match));
    for (const auto& o : model.objects()) {
      if (bundle.Find(o.id) == nullptr) {
        return absl::InvalidArgumentError(absl::StrCat(s.features, " has object ", o.id,
                                                       ", which is not an object of the bundle"));
      }
    }
    const PoseSampler sampler = s.default_registration;
    return std::shared_ptr<const LoadedPipeline>(
        std::make_shared<TexturedPipeline>(std::move(s), std::move(model), sampler));
  }
};

}  // namespace

const PipelineKind* TexturedKind() {
  static const Kind kind;
  return &kind;
}

}  // namespace scenepose
