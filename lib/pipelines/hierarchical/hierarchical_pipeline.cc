#include "pipelines/hierarchical/hierarchical_pipeline.h"

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "core/timing.h"
#include "io/bop_dataset.h"
#include "model/settings_json.h"
#include "pipeline/settings_kind.h"
#include "pipelines/orr/orr_visitors.h"

namespace scenepose {
namespace fs = std::filesystem;
using nlohmann::json;

template <class V>
void Visit(SupervoxelOptions& o, V&& v) {
  v("voxel_resolution_m", o.voxel_resolution_m);
  v("seed_resolution_m", o.seed_resolution_m);
  v("color_importance", o.color_importance);
  v("spatial_importance", o.spatial_importance);
  v("normal_importance", o.normal_importance);
}
template <class V>
void Visit(HierarchicalOptions& o, V&& v) {
  v("voxel_m", o.voxel_m);
  v("normal_radius_m", o.normal_radius_m);
  v("cshot_radius_m", o.cshot_radius_m);
  v("fpfh_radius_m", o.fpfh_radius_m);
  v("codewords", o.codewords);
  v("codebook_samples", o.codebook_samples);
  v("soft_knn", o.soft_knn);
  v("beta", o.beta);
  v("lab_levels", o.lab_levels);
  v("sift_seeds", o.sift_seeds);
  v("fpfh_seeds", o.fpfh_seeds);
  v("seed_samples", o.seed_samples);
  v("sift_sigmas", o.sift_sigmas);
  v("sift_max_keypoints", o.sift_max_keypoints);
  v("seed_trees", o.seed_trees);
  v("seed_checks", o.seed_checks);
  v("foreground_orders", o.foreground_orders);
  v("object_orders", o.object_orders);
  v("regions_per_order", o.regions_per_order);
  v("max_regions_per_order", o.max_regions_per_order);
  v("use_lab", o.use_lab);
  v("use_sift", o.use_sift);
  v("use_fpfh", o.use_fpfh);
  v("seed", o.seed);
  v.Object("supervoxels", o.supervoxels);
  v.Object("svm", o.svm);
}
template <class V>
void Visit(NmsOptions& o, V&& v) {
  v("delta_d_m", o.delta_d_m);
  v("max_iou", o.max_iou);
  v("max_vertices", o.max_vertices);
  v("min_class_share", o.min_class_share);
}
template <class V>
void Visit(HierarchicalSettings& o, V&& v) {
  v.Enum("default_registration", o.default_registration, ParseRegistrationStrategy, StrategyName);
  v("default_environment", o.default_environment);
  v("files", o.files);
  v.Object("segmentation", o.segmentation);
  v.Object("registration", o.registration);
  v.Object("nms", o.nms);
}

OrrSettings HierarchicalSettings::DefaultRegistration() {
  OrrSettings s;
  s.library.pair_width_fraction = 1.0;  // every pair length is then min(diameter, 0.07 m)
  s.library.max_pair_width_m = 0.07;
  s.ppf.models_dir =
      "hierarchical_ppf";  // beside baseline's "ppf", which a bundle usually holds too
  // ppf per class region is trained and offered (--recognizer ppf) but not yet measured on
  // jhuscene's regions against the published ObjRecRANSAC, so the default stays ICRA'16's.
  s.recognizer = RecognizerChoice::kOrr;
  return s;
}

absl::Status HierarchicalSettings::Validate() const {
  SP_RETURN_IF_ERROR(segmentation.Validate());
  SP_RETURN_IF_ERROR(registration.Validate());
  SP_RETURN_IF_ERROR(nms.Validate());
  if (files.empty()) return absl::InvalidArgumentError("hierarchical files must name a folder");
  return absl::OkStatus();
}

absl::StatusOr<Segmentation> HierarchicalSegmenter::Segment(const Frame& f,
                                                            const PreparedScene& scene,
                                                            int threads,
                                                            ScratchBudget* budget) const {
  const auto t = Now();
  SP_ASSIGN_OR_RETURN(
      HierarchicalSegmentation hs,
      SegmentHierarchical(f, scene.explainable, model_, environment_, threads, budget));
  Segmentation s;
  s.timings = {{"descriptors", hs.descriptors_ms}, {"supervoxels", hs.supervoxels_ms},
               {"pooling", hs.pooling_ms},         {"foreground", hs.foreground_ms},
               {"objects", hs.objects_ms},         {"segment", MsSince(t)}};
  s.scratch_bytes = hs.descriptor_bytes;
  s.labels = foreground_only_ ? std::move(hs.foreground) : std::move(hs.labels);
  if (!foreground_only_) s.confidence = std::move(hs.confidence);
  return s;
}

absl::Status NmsRefine::Refine(const Frame& frame,
                               const PreparedScene& scene,
                               const LabelImage* regions,
                               std::vector<Detection>* candidates,
                               std::vector<StageTime>* timings) const {
  const auto t = Now();
  NmsOptions o = options_;
  if (regions == nullptr) o.min_class_share = 0;  // no class regions (foreground seg, NS)
  SP_ASSIGN_OR_RETURN(NmsResult r,
                      SuppressNonMaxima(bundle_, std::move(*candidates), scene.points.points,
                                        frame.intrinsics, o, &frame.depth, regions));
  *candidates = std::move(r.kept);
  timings->push_back({"nms", MsSince(t)});
  return absl::OkStatus();
}

absl::StatusOr<PipelineResult> HierarchicalPipeline::Run(const ModelBundle& bundle,
                                                         const Frame& frame,
                                                         const PipelineRequest& req) const {
  OrrRun run;
  run.pipeline = "hierarchical";
  run.segmentation = req.segmentation == SegmentationChoice::kDefault
                         ? SegmentationChoice::kPredicted
                         : req.segmentation;
  SP_ASSIGN_OR_RETURN(run.strategy,
                      StrategyOf(req.registration, settings_.default_registration, run.pipeline));
  run.region_dilation_px = std::max(0, req.region_dilation_px);
  const std::string environment =
      req.environment.empty() ? settings_.default_environment : req.environment;
  if (!environment.empty()) {
    auto e = model_.ChooseEnvironment(environment, {});
    if (!e.ok()) return absl::InvalidArgumentError(std::string(e.status().message()));
  }
  const HierarchicalSegmenter objects(model_, environment, false);
  const HierarchicalSegmenter foreground(model_, environment, true);
  const NmsRefine nms(bundle, settings_.nms);
  run.segmenter = &objects;
  run.foreground = &foreground;
  run.refine = &nms;
  return RunOrr(bundle, *backend_, run, frame, req);
}

namespace {

// The environment a BOP scene was recorded in: scene_info.json's "environment", else the
// scene's folder name.
std::string EnvironmentOf(const BopDataset& d, int scene_id) {
  const std::string e = d.SceneInfo(scene_id, "environment");
  return e.empty() ? "scene_" + BopId(scene_id) : e;
}

absl::StatusOr<json> TrainArtefacts(const TrainContext& ctx, const HierarchicalSettings& s) {
  if (ctx.views_dir.empty())
    return absl::InvalidArgumentError(
        "train hierarchical: --views is required (scenepose-synth views)");
  SP_ASSIGN_OR_RETURN(BopDataset train, BopDataset::Open(ctx.views_dir, "train"));
  std::set<int> ids;
  for (const auto& o : ctx.objects) ids.insert(o.id);
  // Object views: one object per view, with labels.
  std::vector<BopFrameRef> views;
  std::set<int> seen;
  for (const auto& r : train.frames()) {
    SP_ASSIGN_OR_RETURN(BopFrame f, train.Read(r));
    if (f.gt.empty() || !ids.count(f.gt[0].object_id)) continue;
    if (f.labels.empty()) {
      return absl::InvalidArgumentError(absl::StrCat("train hierarchical: view ", r.scene_id, "/",
                                                     r.im_id, " has no labels/ image"));
    }
    seen.insert(f.gt[0].object_id);
    views.push_back(r);
  }
  for (int id : ids)
    if (!seen.count(id))
      return absl::InvalidArgumentError(
          absl::StrCat("train hierarchical: no views of object ", id, " in ", ctx.views_dir));
  // Background: one environment per scene of `--background` (a BOP root with a background/
  // split, or a split folder), else the views' own background/.
  std::string bg_root = ctx.background_dir.empty() ? ctx.views_dir : ctx.background_dir;
  auto bg = BopDataset::Open(bg_root, "background");
  if (!bg.ok()) bg = BopDataset::Open(bg_root, "");
  if (!bg.ok()) {
    return absl::InvalidArgumentError(
        "train hierarchical: needs object-free frames of each environment: --background DIR "
        "(scenepose-synth scenes --preset jhuscene writes DIR/background), or views with "
        "background/; " +
        std::string(bg.status().message()));
  }
  std::vector<std::string> envs;
  std::vector<std::vector<BopFrameRef>> env_frames;
  std::map<int, int> env_of_scene;
  for (const auto& r : bg->frames()) {
    if (!env_of_scene.count(r.scene_id)) {
      const std::string name = EnvironmentOf(*bg, r.scene_id);
      auto it = std::find(envs.begin(), envs.end(), name);
      if (it == envs.end()) {
        envs.push_back(name);
        env_frames.emplace_back();
        it = envs.end() - 1;
      }
      env_of_scene[r.scene_id] = static_cast<int>(it - envs.begin());
    }
    env_frames[env_of_scene[r.scene_id]].push_back(r);
  }
  if (envs.empty())
    return absl::InvalidArgumentError("train hierarchical: no background frames in " + bg_root);
  HierarchicalTrainingInput in;
  in.views = static_cast<int>(views.size());
  in.view = [&](int i) -> absl::StatusOr<HierarchicalObjectView> {
    SP_ASSIGN_OR_RETURN(BopFrame f, train.Read(views[i]));
    HierarchicalObjectView v;
    v.class_id = f.gt[0].object_id;
    v.frame = std::move(f.frame);
    v.labels = std::move(f.labels);
    return v;
  };
  in.environments = envs;
  for (const auto& f : env_frames) in.background_frames.push_back(static_cast<int>(f.size()));
  PreprocessOptions po = s.registration.preprocess;
  in.background = [&](int e, int i) -> absl::StatusOr<HierarchicalBackgroundFrame> {
    SP_ASSIGN_OR_RETURN(BopFrame f, bg->Read(env_frames[e][i]));
    HierarchicalBackgroundFrame b;
    // What the pipeline sees at run time: the pixels preprocessing leaves (support plane off).
    SP_ASSIGN_OR_RETURN(PreparedScene scene, Preprocess(f.frame, po));
    b.mask = std::move(scene.explainable);
    b.frame = std::move(f.frame);
    return b;
  };
  HierarchicalTrainingReport rep;
  SP_ASSIGN_OR_RETURN(HierarchicalModel model,
                      TrainHierarchical(in, s.segmentation, ctx.threads, ctx.progress, &rep));
  SP_RETURN_IF_ERROR(model.Save((fs::path(ctx.out_dir) / s.files).string()));
  if (ctx.report) {
    ctx.report->push_back(
        absl::StrCat("hierarchical: ", rep.views, " views, ", envs.size(), " environments (",
                     rep.background_frames, " background frames); descriptors ", rep.descriptors_s,
                     " s, codebooks and seeds ", rep.codebooks_s, " s, region features and SVMs ",
                     rep.features_s, " s (SVMs ", rep.svm_s, " s)"));
  }
  SP_ASSIGN_OR_RETURN(json ppf, TrainPpfModels(ctx, s.registration.ppf));
  return json{{"views", rep.views},
              {"ppf", ppf},
              {"environments", envs},
              {"background_frames", rep.background_frames},
              {"foreground_samples", rep.foreground_samples},
              {"object_samples", rep.object_samples},
              {"svm_seconds", rep.svm_s_per_order},
              {"seconds", rep.descriptors_s + rep.codebooks_s + rep.features_s}};
}

class Kind : public KindWithSettings<HierarchicalSettings> {
 public:
  std::string name() const override { return "hierarchical"; }
  std::string summary() const override {
    return "ICRA'16: per-environment foreground SVMs and multi-class SVMs on a supervoxel region "
           "hierarchy with "
           "LAB / SIFT / FPFH pooling, then ObjRecRANSAC per class and non-maximum suppression";
  }
  std::vector<std::string> registrations() const override { return OrrRegistrations(); }
  std::vector<SegmentationChoice> segmentations() const override {
    return {SegmentationChoice::kNone, SegmentationChoice::kGroundTruth,
            SegmentationChoice::kPredicted, SegmentationChoice::kForeground};
  }
  std::vector<TrainFlag> train_flags() const override {
    return {
        {"--default-registration", "default_registration",
         "B | GB | GO when a request names none (default B: ICRA'16 runs ObjRecRANSAC once "
         "per class)"},
        {"--svm-c", "segmentation.svm.c", "linear SVM cost C"},
        {"--svm-solver", "segmentation.svm.solver",
         "liblinear (default: the linear SVM by dual coordinate descent, seconds instead of "
         "minutes) | libsvm (C-SVC with a linear kernel)"},
    };
  }
  absl::StatusOr<json> Train(const TrainContext& ctx, const json& j) const override {
    SP_ASSIGN_OR_RETURN(HierarchicalSettings s, Parse(j));
    return TrainArtefacts(ctx, s);
  }
  absl::StatusOr<std::shared_ptr<const LoadedPipeline>> Load(
      const json& j,
      const ModelBundle& bundle,
      const LoadedPipelines&,
      const BundleLoadOptions& o) const override {
    SP_ASSIGN_OR_RETURN(HierarchicalSettings s, Parse(j));
    SP_ASSIGN_OR_RETURN(
        HierarchicalModel model,
        HierarchicalModel::Load((fs::path(bundle.dir()) / s.files).string(), s.segmentation));
    for (int c : model.objects.front().classes()) {
      if (bundle.Find(c) == nullptr) {
        return absl::InvalidArgumentError(absl::StrCat(s.files, "/objects_o2.svm has class ", c,
                                                       ", which is not an object of the bundle"));
      }
    }
    if (!s.default_environment.empty()) {
      auto e = model.ChooseEnvironment(s.default_environment, {});
      if (!e.ok())
        return absl::InvalidArgumentError("default_environment: " +
                                          std::string(e.status().message()));
    }
    SP_ASSIGN_OR_RETURN(std::shared_ptr<const OrrBackend> backend,
                        OrrBackend::Build(bundle, s.registration, o.with_pcl_recognizer));
    return std::shared_ptr<const LoadedPipeline>(
        std::make_shared<HierarchicalPipeline>(std::move(s), std::move(model), std::move(backend)));
  }
};

}  // namespace

const PipelineKind* HierarchicalKind() {
  static const Kind kind;
  return &kind;
}

}  // namespace scenepose
