#include "toy_pipeline.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/status_macros.h"
#include "pipeline/driver.h"
#include "pipeline/settings_kind.h"

namespace scenepose {
namespace fs = std::filesystem;
using nlohmann::json;

template <class V>
void Visit(ToySettings& o, V&& v) {
  v.Enum("default_registration", o.default_registration, ParseToyCentre, ToyCentreName);
  v("depth_offset_m", o.depth_offset_m);
  v("label_tolerance_m", o.label_tolerance_m);
  v("centroids", o.centroids);
}

absl::StatusOr<ToyCentre> ParseToyCentre(const std::string& name) {
  if (name == "CENTROID") return ToyCentre::kCentroid;
  if (name == "MEDIAN") return ToyCentre::kMedian;
  return absl::InvalidArgumentError("unknown registration '" + name +
                                    "' for the toy pipeline; expected CENTROID or MEDIAN");
}

std::string ToyCentreName(ToyCentre c) { return c == ToyCentre::kMedian ? "MEDIAN" : "CENTROID"; }

absl::Status ToySettings::Validate() const {
  if (!std::isfinite(depth_offset_m))
    return absl::InvalidArgumentError("toy depth_offset_m must be finite");
  if (!(label_tolerance_m > 0))
    return absl::InvalidArgumentError("toy label_tolerance_m must be > 0");
  return absl::OkStatus();
}

namespace {

Vec3f Centre(std::vector<Vec3f> points, ToyCentre how) {
  Vec3f c = Vec3f::Zero();
  if (points.empty()) return c;
  if (how == ToyCentre::kCentroid) {
    for (const Vec3f& p : points) c += p;
    return c / static_cast<float>(points.size());
  }
  for (int axis = 0; axis < 3; ++axis) {
    auto mid = points.begin() + static_cast<std::ptrdiff_t>(points.size() / 2);
    std::nth_element(points.begin(), mid, points.end(),
                     [axis](const Vec3f& a, const Vec3f& b) { return a[axis] < b[axis]; });
    c[axis] = (*mid)[axis];
  }
  return c;
}

// The toy's recognition: one unrotated candidate per requested object.
class ToyRecognize final : public RecognizeStage {
 public:
  ToyRecognize(const std::map<int, Vec3f>& centroids, const ToySettings& s, ToyCentre how)
      : centroids_(centroids), settings_(s), how_(how) {}
  std::string name() const override { return "toy"; }
  absl::StatusOr<Proposals> Recognize(const RecognizeInput& in) const override {
    Proposals out;
    if (in.view.points == nullptr || in.view.points->empty()) return out;
    const Vec3f centre = Centre(in.view.points->points, how_);
    for (const auto& [id, centroid] : centroids_) {
      const auto& ids = in.request.object_ids;
      if (!ids.empty() && std::find(ids.begin(), ids.end(), id) == ids.end()) continue;
      Detection d;
      d.object_id = id;
      d.pose.translation() = (centre - centroid).cast<double>();
      d.pose.translation().z() += settings_.depth_offset_m;
      d.raw_score = d.score = 0.5;
      out.detections.push_back(std::move(d));
    }
    return out;
  }

 private:
  const std::map<int, Vec3f>& centroids_;
  const ToySettings& settings_;
  ToyCentre how_;
};

class ToyPipeline final : public LoadedPipeline {
 public:
  ToyPipeline(ToySettings s, std::map<int, Vec3f> centroids)
      : settings_(std::move(s)), centroids_(std::move(centroids)) {}
  const PipelineKind& kind() const override { return *ToyKind(); }
  StageSettings stages() const override {
    return {PreprocessOptions{}, {settings_.label_tolerance_m, SupportPlaneOptions{}}};
  }
  absl::StatusOr<PipelineResult> Run(const ModelBundle& bundle,
                                     const Frame& frame,
                                     const PipelineRequest& req) const override {
    ToyCentre how = settings_.default_registration;
    if (!req.registration.empty()) {
      SP_ASSIGN_OR_RETURN(how, ParseToyCentre(req.registration));
    }
    const ToyRecognize recognize(centroids_, settings_, how);
    StageRun run;
    run.pipeline = "toy";
    run.registration = ToyCentreName(how);
    run.stages = stages();
    run.recognizer = &recognize;
    return RunStages(bundle, run, frame, req);
  }

 private:
  ToySettings settings_;
  std::map<int, Vec3f> centroids_;
};

class Kind : public KindWithSettings<ToySettings> {
 public:
  std::string name() const override { return "toy"; }
  std::string summary() const override {
    return "the plug-in test's pipeline: each object, unrotated, at the centre of the scene";
  }
  std::vector<std::string> registrations() const override { return {"CENTROID", "MEDIAN"}; }
  std::vector<TrainFlag> train_flags() const override {
    return {
        {"--toy-depth-offset", "depth_offset_m", "moves every pose along z, m"},
        {"--toy-median", "default_registration", "MEDIAN when a request names none", "\"MEDIAN\""}};
  }
  absl::StatusOr<json> Train(const TrainContext& ctx, const json& j) const override {
    SP_ASSIGN_OR_RETURN(ToySettings s, Parse(j));
    json centroids = json::object();
    for (const TrainObject& o : ctx.objects) {
      const Vec3f c = Centre(o.surface.points, ToyCentre::kCentroid);
      centroids[std::to_string(o.id)] = {c.x(), c.y(), c.z()};
    }
    const fs::path path = fs::path(ctx.out_dir) / s.centroids;
    fs::create_directories(path.parent_path());
    std::ofstream(path) << centroids.dump();
    if (ctx.report)
      ctx.report->push_back("toy: " + std::to_string(ctx.objects.size()) + " centroids");
    return json{{"objects", ctx.objects.size()}};
  }
  absl::StatusOr<std::shared_ptr<const LoadedPipeline>> Load(
      const json& j,
      const ModelBundle& bundle,
      const LoadedPipelines&,
      const BundleLoadOptions&) const override {
    SP_ASSIGN_OR_RETURN(ToySettings s, Parse(j));
    std::ifstream in(fs::path(bundle.dir()) / s.centroids);
    const json c = json::parse(in, nullptr, false);
    if (!c.is_object())
      return absl::InvalidArgumentError("toy: " + s.centroids + " is missing or not JSON");
    std::map<int, Vec3f> centroids;
    for (const BundleObject& o : bundle.objects()) {
      const auto it = c.find(std::to_string(o.id));
      if (it == c.end() || !it->is_array() || it->size() != 3)
        return absl::InvalidArgumentError("toy: no centroid of object " + std::to_string(o.id));
      centroids[o.id] = Vec3f((*it)[0].get<float>(), (*it)[1].get<float>(), (*it)[2].get<float>());
    }
    return std::shared_ptr<const LoadedPipeline>(
        std::make_shared<ToyPipeline>(std::move(s), std::move(centroids)));
  }
};

}  // namespace

const PipelineKind* ToyKind() {
  static const Kind kind;
  return &kind;
}

}  // namespace scenepose
