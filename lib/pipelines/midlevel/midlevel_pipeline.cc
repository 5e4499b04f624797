#include "pipelines/midlevel/midlevel_pipeline.h"

#include <filesystem>
#include <optional>
#include <set>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "core/timing.h"
#include "io/bop_dataset.h"
#include "pipeline/settings_kind.h"
#include "pipelines/orr/orr_visitors.h"

namespace scenepose {
namespace fs = std::filesystem;
using nlohmann::json;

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
  v.Enum("default_registration", o.default_registration, ParseRegistrationStrategy, StrategyName);
  v("region_dilation_px", o.region_dilation_px);
  v.Enum("recognizer", o.recognizer, ParseRecognizer, RecognizerName);
  v("color_codebook", o.color_codebook);
  v("shape_codebook", o.shape_codebook);
  v("svm", o.svm);
  v.Object("segmentation", o.segmentation);
}

absl::Status MidlevelSettings::Validate() const {
  SP_RETURN_IF_ERROR(segmentation.Validate());
  if (region_dilation_px < 0 || region_dilation_px > 200) {
    return absl::InvalidArgumentError("midlevel region_dilation_px must be in [0, 200]");
  }
  SP_RETURN_IF_ERROR(ValidateDefaultRecognizer(recognizer, "midlevel recognizer"));
  return absl::OkStatus();
}

absl::StatusOr<Segmentation> MidlevelSegmenter::Segment(const Frame& f,
                                                        const PreparedScene& scene,
                                                        int threads,
                                                        ScratchBudget* budget) const {
  const auto t = Now();
  SP_ASSIGN_OR_RETURN(MidlevelSegmentation ms,
                      SegmentMidlevel(f, scene.explainable, model_, threads, budget));
  Segmentation s;
  s.timings = {{"cshot", ms.cshot_ms},
               {"integral_images", ms.integral_ms},
               {"window_classification", ms.windows_ms},
               {"segment", MsSince(t)}};
  s.scratch_bytes = ms.descriptor_bytes + ms.integral_bytes;
  s.integral_image_bytes = ms.integral_bytes;
  s.labels = std::move(ms.labels);
  s.confidence = std::move(ms.confidence);
  return s;
}

absl::StatusOr<PipelineResult> MidlevelPipeline::Run(const ModelBundle& bundle,
                                                     const Frame& frame,
                                                     const PipelineRequest& req) const {
  OrrRun run;
  run.pipeline = "midlevel";
  run.segmentation = req.segmentation == SegmentationChoice::kDefault
                         ? SegmentationChoice::kPredicted
                         : req.segmentation;
  SP_ASSIGN_OR_RETURN(run.strategy,
                      StrategyOf(req.registration, settings_.default_registration, run.pipeline));
  run.region_dilation_px =
      req.region_dilation_px >= 0 ? req.region_dilation_px : settings_.region_dilation_px;
  run.recognizer = settings_.recognizer;
  const MidlevelSegmenter segmenter(model_);
  run.segmenter = &segmenter;
  return RunOrr(bundle, *backend_, run, frame, req);
}

namespace {

// Reads the views, trains the midlevel model and writes its files into the bundle.
absl::StatusOr<json> TrainArtefacts(const TrainContext& o, const MidlevelSettings& s) {
  std::set<int> ids;
  for (const auto& obj : o.objects) ids.insert(obj.id);
  if (o.views_dir.empty())
    return absl::InvalidArgumentError(
        "train midlevel: --views is required (scenepose-synth views)");
  SP_ASSIGN_OR_RETURN(BopDataset train, BopDataset::Open(o.views_dir, "train"));
  struct Ref {
    const BopDataset* set;
    BopFrameRef ref;
  };
  std::vector<Ref> refs;
  std::set<int> seen;
  std::optional<BopDataset> background;
  for (const auto& r : train.frames()) refs.push_back({&train, r});
  const bool has_bg = fs::is_directory(fs::path(o.views_dir) / "background");
  if (o.background == "on" && !has_bg) {
    return absl::InvalidArgumentError("train midlevel: --background-class on but " + o.views_dir +
                                      "/background is missing");
  }
  if (has_bg && o.background != "off") {
    SP_ASSIGN_OR_RETURN(background, BopDataset::Open(o.views_dir, "background"));
    for (const auto& r : background->frames()) refs.push_back({&*background, r});
  }
  // Object views of objects outside the bundle are skipped; every bundle object needs views.
  std::vector<Ref> use;
  std::vector<int> cls;
  for (const auto& r : refs) {
    int c = 0;
    if (r.set == &train) {
      SP_ASSIGN_OR_RETURN(BopFrame f, r.set->Read(r.ref));
      if (f.gt.empty() || !ids.count(f.gt[0].object_id)) continue;
      if (f.labels.empty()) {
        return absl::InvalidArgumentError(absl::StrCat("train midlevel: view ", r.ref.scene_id, "/",
                                                       r.ref.im_id, " has no labels/ image"));
      }
      c = f.gt[0].object_id;
      seen.insert(c);
    }
    use.push_back(r);
    cls.push_back(c);
  }
  for (int id : ids) {
    if (!seen.count(id))
      return absl::InvalidArgumentError(
          absl::StrCat("train midlevel: no training views of object ", id, " in ", o.views_dir));
  }
  auto get = [&](int i) -> absl::StatusOr<MidlevelTrainingView> {
    SP_ASSIGN_OR_RETURN(BopFrame f, use[i].set->Read(use[i].ref));
    MidlevelTrainingView v;
    v.frame = std::move(f.frame);
    v.labels = std::move(f.labels);
    v.class_id = cls[i];
    return v;
  };
  MidlevelTrainingReport rep;
  SP_ASSIGN_OR_RETURN(MidlevelModel model,
                      TrainMidlevel(static_cast<int>(use.size()), get, s.segmentation, o.threads,
                                    o.progress, &rep));
  const fs::path out(o.out_dir);
  std::error_code ec;
  fs::create_directories((out / s.color_codebook).parent_path(), ec);
  fs::create_directories((out / s.svm).parent_path(), ec);
  SP_RETURN_IF_ERROR(model.color.Save((out / s.color_codebook).string()));
  SP_RETURN_IF_ERROR(model.shape.Save((out / s.shape_codebook).string()));
  SP_RETURN_IF_ERROR(model.svm.Save((out / s.svm).string()));
  if (o.report)
    o.report->push_back(absl::StrCat(
        "midlevel: ", rep.views, " views, ", rep.patches, " patches, ", rep.classes, " classes",
        model.has_background() ? " (with background)" : "", "; codebooks ", rep.color_codewords,
        " + ", rep.shape_codewords, "; descriptors ", rep.descriptor_s, " s, codebooks ",
        rep.codebook_s, " s, patches ", rep.patches_s, " s, SVM ", rep.svm_s,
        " s; training accuracy ", rep.train_accuracy));
  return json{{"views", rep.views},
              {"patches", rep.patches},
              {"classes", model.svm.classes()},
              {"color_codewords", rep.color_codewords},
              {"shape_codewords", rep.shape_codewords},
              {"train_accuracy", rep.train_accuracy},
              {"seconds", rep.descriptor_s + rep.codebook_s + rep.patches_s + rep.svm_s}};
}

class Kind : public KindWithSettings<MidlevelSettings> {
 public:
  std::string name() const override { return "midlevel"; }
  std::string summary() const override {
    return "ISRR'15: sliding-window SVM segmentation on pooled CSHOT codes, then ObjRecRANSAC per "
           "class region";
  }
  std::vector<std::string> depends_on() const override { return {"baseline"}; }
  std::vector<std::string> registrations() const override { return OrrRegistrations(); }
  std::vector<SegmentationChoice> segmentations() const override {
    return {SegmentationChoice::kNone, SegmentationChoice::kGroundTruth,
            SegmentationChoice::kPredicted};
  }
  std::vector<TrainFlag> train_flags() const override {
    return {
        {"--default-registration", "default_registration",
         "B | GB | GO when a request names none (ISRR'15 Sec. 3.2; default GO)"},
        {"--voxel", "segmentation.voxel_m", "downsampling leaf, m (ISRR'15: 0.005)"},
        {"--normal-radius", "segmentation.normal_radius_m", "normal radius, m (ISRR'15: 0.03)"},
        {"--cshot-radius", "segmentation.cshot_radius_m", "CSHOT radius, m (ISRR'15: 0.03)"},
        {"--codewords", "segmentation.codewords", "codewords per CSHOT part (ISRR'15: 200)"},
        {"--codebook-samples", "segmentation.codebook_samples", "descriptors sampled per codebook"},
        {"--lab-levels", "segmentation.lab_levels",
         "LAB pooling levels (ISRR'15: 4 = 100 regions)"},
        {"--integral-scale", "segmentation.integral_scale",
         "integral images at 1/N of the frame (ISRR'15: 5)"},
        {"--window", "segmentation.window_m", "w_B = h_B of Eq. 6, m (ISRR'15: 0.03)"},
        {"--patches-per-view", "segmentation.patches_per_view",
         "random patches per view (ISRR'15: 30)"},
        {"--svm-c", "segmentation.svm.c", "linear SVM cost C"},
        {"--svm-solver", "segmentation.svm.solver",
         "liblinear (default: the linear SVM by dual coordinate descent, seconds instead of "
         "minutes) | libsvm (C-SVC with a linear kernel)"},
        {"--seed", "segmentation.seed", "seed of sampling and k-means"},
    };
  }
  absl::StatusOr<json> Train(const TrainContext& ctx, const json& j) const override {
    SP_ASSIGN_OR_RETURN(MidlevelSettings s, Parse(j));
    return TrainArtefacts(ctx, s);
  }
  absl::StatusOr<std::shared_ptr<const LoadedPipeline>> Load(
      const json& j,
      const ModelBundle& bundle,
      const LoadedPipelines& loaded,
      const BundleLoadOptions&) const override {
    SP_ASSIGN_OR_RETURN(MidlevelSettings s, Parse(WithPrePpfRecognizer(j)));
    // The baseline's recognisers: midlevel registers with the same models.
    const auto* base = dynamic_cast<const OrrPipeline*>(loaded.at("baseline").get());
    if (base == nullptr)
      return absl::InternalError("pipelines.baseline is not an ObjRecRANSAC pipeline");
    if (base->backend()->Get(s.recognizer) == nullptr) {
      return absl::InvalidArgumentError(
          "midlevel recognizer " + RecognizerName(s.recognizer) +
          " needs the baseline's ppf models, which the bundle does not have");
    }
    const fs::path dir(bundle.dir());
    MidlevelModel model;
    model.options = s.segmentation;
    SP_ASSIGN_OR_RETURN(model.color, Codebook::Load((dir / s.color_codebook).string(),
                                                    CshotDescriptors::kColorDim));
    SP_ASSIGN_OR_RETURN(model.shape, Codebook::Load((dir / s.shape_codebook).string(),
                                                    CshotDescriptors::kShapeDim));
    SP_ASSIGN_OR_RETURN(model.svm,
                        LinearClassifier::Load((dir / s.svm).string(), model.feature_dim()));
    SP_RETURN_IF_ERROR(model.Validate());
    for (int c : model.svm.classes()) {
      if (c != 0 && bundle.Find(c) == nullptr) {
        return absl::InvalidArgumentError(
            absl::StrCat(s.svm, " has class ", c, ", which is not an object of the bundle"));
      }
    }
    return std::shared_ptr<const LoadedPipeline>(
        std::make_shared<MidlevelPipeline>(std::move(s), std::move(model), base->backend()));
  }
};

}  // namespace

const PipelineKind* MidlevelKind() {
  static const Kind kind;
  return &kind;
}

}  // namespace scenepose
