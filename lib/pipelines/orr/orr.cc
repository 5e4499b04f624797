#include "pipelines/orr/orr.h"

#include <algorithm>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "core/timing.h"
#include "io/bop_dataset.h"
#include "pipeline/stages.h"

namespace scenepose {
namespace {

/// Several recognisers as one: every candidate of each, tagged with the one that proposed it,
/// goes on to verification; the statistics add up.
class UnionRecognizer final : public Recognizer {
 public:
  explicit UnionRecognizer(std::vector<const Recognizer*> parts) : parts_(std::move(parts)) {}
  absl::StatusOr<RecognitionResult> Recognize(const RecognitionScene& scene,
                                              const RecognitionRequest& req) const override {
    RecognitionResult out;
    for (const Recognizer* r : parts_) {
      SP_ASSIGN_OR_RETURN(RecognitionResult one, r->Recognize(scene, req));
      for (auto& d : one.detections) {
        if (d.recognizer.empty()) d.recognizer = r->name();
        out.detections.push_back(std::move(d));
      }
      out.stats.samples += one.stats.samples;
      out.stats.hypotheses += one.stats.hypotheses;
      out.stats.accepted += one.stats.accepted;
      out.stats.ms += one.stats.ms;
    }
    std::stable_sort(out.detections.begin(), out.detections.end(),
                     [](const Detection& a, const Detection& b) { return a.score > b.score; });
    return out;
  }
  std::string name() const override { return "union"; }

 private:
  std::vector<const Recognizer*> parts_;
};

std::string PpfFile(const std::string& dir, int id) { return dir + "/obj_" + BopId(id) + ".ppf"; }

}  // namespace

absl::Status ValidateDefaultRecognizer(RecognizerChoice r, const std::string& what) {
  if (r == RecognizerChoice::kDefault || r == RecognizerChoice::kPcl) {
    return absl::InvalidArgumentError(what +
                                      " must be orr, ppf or union (pcl is loaded on request only)");
  }
  return absl::OkStatus();
}

nlohmann::json WithPrePpfRecognizer(const nlohmann::json& settings) {
  nlohmann::json s = settings;
  if (s.is_object() && !s.contains("recognizer")) s["recognizer"] = "orr";
  return s;
}

absl::Status OrrSettings::Validate() const {
  SP_RETURN_IF_ERROR(preprocess.Validate());
  SP_RETURN_IF_ERROR(library.Validate());
  SP_RETURN_IF_ERROR(orr.Validate());
  SP_RETURN_IF_ERROR(ppf.model.Validate());
  SP_RETURN_IF_ERROR(ppf.search.Validate());
  SP_RETURN_IF_ERROR(ValidateDefaultRecognizer(recognizer, "recognizer"));
  if (ppf.models_dir.empty() || ppf.models_dir.find("..") != std::string::npos ||
      ppf.models_dir.front() == '/') {
    return absl::InvalidArgumentError("ppf.models_dir must be a folder inside the bundle");
  }
  return absl::OkStatus();
}

absl::StatusOr<nlohmann::json> TrainPpfModels(const TrainContext& ctx, const PpfSettings& s) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(ctx.out_dir) / s.models_dir;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec)
    return absl::InternalError(absl::StrCat("cannot create ", dir.string(), ": ", ec.message()));
  nlohmann::json record = nlohmann::json::array();
  for (const TrainObject& o : ctx.objects) {
    const SteadyTime t = Now();
    SP_ASSIGN_OR_RETURN(PpfModel m, PpfModel::Build(o.id, o.surface, o.diameter_m, s.model));
    SP_RETURN_IF_ERROR(m.Write(PpfFile(dir.string(), o.id)));
    const double sec = MsSince(t) / 1e3;
    record.push_back({{"id", o.id},
                      {"points", m.points().size()},
                      {"pairs", m.pairs()},
                      {"bytes", m.bytes()},
                      {"seconds", sec}});
    if (ctx.progress) {
      ctx.progress(absl::StrCat("ppf model of ", o.name, ": ", m.points().size(), " points, ",
                                m.pairs(), " pairs, ", sec, " s"));
    }
  }
  return nlohmann::json{{"ppf_models", record}};
}

absl::StatusOr<std::shared_ptr<const OrrBackend>> OrrBackend::Build(const ModelBundle& bundle,
                                                                    const OrrSettings& s,
                                                                    bool with_pcl) {
  auto b = std::make_shared<OrrBackend>();
  b->settings_ = s;
  std::vector<ModelInput> inputs;
  for (const auto& o : bundle.objects())
    inputs.push_back({o.id, o.name, o.surface, o.diameter_m, o.symmetric});
  SP_ASSIGN_OR_RETURN(b->library_, ModelLibrary::Build(inputs, s.library));
  b->orr_ = std::make_unique<ObjRecRansac>(b->library_, s.orr);
  if (with_pcl) {
    SP_ASSIGN_OR_RETURN(b->pcl_, PclObjRecRansac::Create(inputs, s.pcl));
  }
  // The point-pair models, when the bundle was trained with them (older bundles have none).
  const std::string dir = bundle.dir() + "/" + s.ppf.models_dir;
  if (std::filesystem::is_directory(dir)) {
    PpfLibrary lib;
    for (const auto& o : bundle.objects()) {
      SP_ASSIGN_OR_RETURN(PpfModel m, PpfModel::Read(PpfFile(dir, o.id)));
      if (m.object_id() != o.id ||
          std::abs(m.diameter_m() - o.diameter_m) > 1e-6 * std::max(1.0, o.diameter_m)) {
        return absl::InvalidArgumentError(
            absl::StrCat(PpfFile(dir, o.id), " was built for another object (id ", m.object_id(),
                         ", diameter ", m.diameter_m(), " m)"));
      }
      lib[o.id] = {std::make_shared<const PpfModel>(std::move(m)), o.name, o.symmetric};
    }
    b->ppf_ = std::make_unique<PpfRecognizer>(std::move(lib), s.ppf.search);
    b->union_ = std::make_unique<UnionRecognizer>(
        std::vector<const Recognizer*>{b->orr_.get(), b->ppf_.get()});
  } else if (s.recognizer != RecognizerChoice::kOrr) {
    return absl::InvalidArgumentError(
        absl::StrCat("the default recognizer is ", RecognizerName(s.recognizer),
                     " but the bundle has no ppf models in ", dir, "; train the bundle again"));
  }
  return std::shared_ptr<const OrrBackend>(std::move(b));
}

const Recognizer* OrrBackend::Get(RecognizerChoice which) const {
  switch (Resolve(which)) {
    case RecognizerChoice::kPcl:
      return pcl_.get();
    case RecognizerChoice::kPpf:
      return ppf_.get();
    case RecognizerChoice::kUnion:
      return union_.get();
    default:
      return orr_.get();
  }
}

std::vector<RecognizerChoice> OrrBackend::Available() const {
  std::vector<RecognizerChoice> out{RecognizerChoice::kOrr};
  if (ppf_) out.push_back(RecognizerChoice::kPpf);
  if (pcl_) out.push_back(RecognizerChoice::kPcl);
  return out;
}

std::vector<std::string> OrrRegistrations() { return {"B", "GB", "GO"}; }

absl::StatusOr<RegistrationStrategy> StrategyOf(const std::string& registration,
                                                RegistrationStrategy fallback,
                                                const std::string& pipeline) {
  if (registration.empty()) return fallback;
  auto s = ParseRegistrationStrategy(registration);
  if (!s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("registration ", registration,
                                                   " is not one of pipeline ", pipeline,
                                                   "'s; expected B, GB or GO"));
  }
  return *s;
}

namespace {

// The backend's recogniser under a round strategy: the recognition stage of the ObjRecRANSAC
// pipelines.
class OrrRecognize final : public RecognizeStage {
 public:
  OrrRecognize(const Recognizer& recognizer,
               RecognizerChoice choice,
               const ModelBundle& bundle,
               const RoundStrategy& rounds)
      : recognizer_(recognizer), choice_(choice), bundle_(bundle), rounds_(rounds) {}
  std::string name() const override { return recognizer_.name(); }
  // The point-pair recogniser reads the frame's own samples, not the voxel grid's points.
  bool needs_points() const override { return choice_ != RecognizerChoice::kPpf; }
  absl::StatusOr<Proposals> Recognize(const RecognizeInput& in) const override {
    SP_ASSIGN_OR_RETURN(RecognitionResult r,
                        rounds_.Run(recognizer_, bundle_, in.view, in.request));
    Proposals p;
    p.detections = std::move(r.detections);
    p.stats = r.stats;
    return p;
  }
  absl::StatusOr<double> RawScore(const RecognitionScene& scene,
                                  int object_id,
                                  const Eigen::Isometry3d& pose) const override {
    return recognizer_.RawScore(scene, object_id, pose);
  }

 private:
  const Recognizer& recognizer_;
  RecognizerChoice choice_;
  const ModelBundle& bundle_;
  const RoundStrategy& rounds_;
};

}  // namespace

StageSettings OrrStageSettings(const OrrSettings& s) {
  return {s.preprocess, {s.label_tolerance_m, s.preprocess.plane}};
}

StageSettings OrrPipeline::stages() const { return OrrStageSettings(backend_->settings()); }

absl::StatusOr<PipelineResult> RunOrr(const ModelBundle& bundle,
                                      const OrrBackend& backend,
                                      const OrrRun& run,
                                      const Frame& frame,
                                      const PipelineRequest& req) {
  const RecognizerChoice choice = backend.Resolve(
      req.recognizer != RecognizerChoice::kDefault ? req.recognizer : run.recognizer);
  const Recognizer* recognizer = backend.Get(choice);
  if (recognizer == nullptr) {
    return absl::InvalidArgumentError(
        "recognizer '" + RecognizerName(choice) +
        "' is not loaded (orr always; ppf and union when the bundle holds ppf models; "
        "pcl when the server enables it)");
  }
  const OrrSettings& s = backend.settings();
  const std::unique_ptr<const RoundStrategy> rounds = MakeRounds(run.strategy, s.strategy);
  const OrrRecognize recognize(*recognizer, choice, bundle, *rounds);
  StageRun stages;
  stages.pipeline = run.pipeline;
  stages.registration = rounds->name();
  stages.stages = OrrStageSettings(s);
  stages.segmentation = run.segmentation;
  stages.segmenter = run.segmenter;
  stages.foreground = run.foreground;
  stages.region_dilation_px = run.region_dilation_px;
  stages.recognizer = &recognize;
  stages.refine = run.refine;
  return RunStages(bundle, stages, frame, req);
}

}  // namespace scenepose
