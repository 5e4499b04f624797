// Tracking streams measured on rendered sequences (issue 15): runs pipeline/tracking.h's
// Tracker over a BOP dataset's frames in order (one stream per scene, or with --one-stream
// one over all scenes, so a new scene is a scene whose objects moved) beside per-frame full
// detection, and reports time per tracked and per full frame, precision / recall of both,
// track identity switches, and pose jitter: the standard deviation over a ground-truth
// instance's frames of the pose error (estimate against ground truth), mean over instances.
//
//   scenepose-track-bench --dataset DIR --models BUNDLE [--pipeline NAME] [--threads N]
//                         [--full-every N] [--one-stream] [--dump FILE]
//
// --dump writes every detection of both runs (pose, scores, explained pixels, track id) and a
// hash of each frame's label image, at full precision and without times: the golden runs
// (scripts/golden.sh) compare these files byte for byte before and after a refactor.
//
// A benchmark, not a test: figures are printed, nothing is asserted.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "core/timing.h"
#include "eval/model_points.h"
#include "eval/pose_metric.h"
#include "io/bop_dataset.h"
#include "pipeline/pipeline.h"
#include "pipeline/tracking.h"
#include "pipelines/registry.h"
#include "workflow/evaluator.h"

namespace scenepose {
namespace {

/// Pose errors of one ground-truth instance over the frames where it was found.
struct Errors {
  std::vector<Eigen::Vector3d> dt;  // metres
  std::vector<Eigen::Matrix3d> dr;  // rotation errors G^T R
  std::vector<uint64_t> tracks;     // track id per found frame (tracking only)
  int object_id = 0;
};

/// Rotation errors as rotation vectors relative to the first one (so a constant offset, such
/// as a symmetric equivalent, is no jitter, and no vector sits near the pi flip).
std::vector<Eigen::Vector3d> Relative(const std::vector<Eigen::Matrix3d>& r) {
  std::vector<Eigen::Vector3d> out;
  for (const auto& m : r) {
    const Eigen::AngleAxisd aa(r.front().transpose() * m);
    out.push_back(aa.angle() * aa.axis());
  }
  return out;
}

/// Standard deviation of vectors: sqrt(mean |v - mean|^2).
double Spread(const std::vector<Eigen::Vector3d>& v) {
  if (v.size() < 2) return 0.0;
  Eigen::Vector3d m = Eigen::Vector3d::Zero();
  for (const auto& x : v) m += x;
  m /= static_cast<double>(v.size());
  double s = 0.0;
  for (const auto& x : v) s += (x - m).squaredNorm();
  return std::sqrt(s / static_cast<double>(v.size()));
}

struct Run {
  int tp = 0, predictions = 0, gt = 0;
  std::vector<double> ms_tracked, ms_full;
  std::map<std::pair<int, int>, Errors> per_instance;  // (scene, gt index)
  const std::map<int, EvalModel>* models = nullptr;    // for the symmetric flags
  void Add(const BopFrame& f, const std::vector<Detection>& dets, const FrameMatch& m) {
    tp += m.tp;
    predictions += m.predictions;
    gt += m.gt;
    for (size_t k = 0; k < dets.size(); ++k) {
      const int g = m.matched_gt[k];
      if (g < 0) continue;
      const Eigen::Isometry3d& T = dets[k].pose;
      const Eigen::Isometry3d& G = f.gt[g].pose;
      Errors& e = per_instance[{f.ref.scene_id, g}];
      e.object_id = f.gt[g].object_id;
      e.dt.push_back(T.translation() - G.translation());
      e.dr.push_back(G.linear().transpose() * T.linear());
      e.tracks.push_back(dets[k].track_id);
    }
  }
  void Print(const char* name) const {
    double jt = 0.0, jr = 0.0;
    int n = 0, nr = 0, switches = 0;
    for (const auto& [key, e] : per_instance) {
      if (e.dt.size() < 2) continue;
      jt += Spread(e.dt);
      ++n;
      // A symmetric object's rotation is only defined up to its symmetry: no rotation jitter.
      auto m = models->find(e.object_id);
      if (m != models->end() && !m->second.symmetric) {
        jr += Spread(Relative(e.dr));
        ++nr;
      }
      for (size_t i = 1; i < e.tracks.size(); ++i) switches += e.tracks[i] != e.tracks[i - 1];
    }
    const double p = predictions ? static_cast<double>(tp) / predictions : 0.0,
                 r = gt ? static_cast<double>(tp) / gt : 0.0;
    std::printf(
        "%-9s P %.3f R %.3f F %.3f (%d/%d found, %d predictions); jitter: %.2f mm over %d "
        "instances, "
        "%.2f deg over the %d of asymmetric objects",
        name, p, r, p + r > 0 ? 2 * p * r / (p + r) : 0.0, tp, gt, predictions,
        n ? 1e3 * jt / n : 0.0, n, nr ? jr / nr * 180.0 / M_PI : 0.0, nr);
    if (!ms_tracked.empty() || name[0] == 't') std::printf("; identity switches %d", switches);
    std::printf("\n          median ms: tracked frames %.1f (%zu), full frames %.1f (%zu)\n",
                Percentile(ms_tracked, 0.5), ms_tracked.size(), Percentile(ms_full, 0.5),
                ms_full.size());
  }
};

/// FNV-1a over bytes: a label image's or a pixel list's fingerprint in the dump.
uint64_t Fnv(const void* data, size_t n, uint64_t h = 1469598103934665603ull) {
  const auto* b = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 1099511628211ull;
  return h;
}

/// One run's answer for one frame, as a line per detection plus one for the labels.
void Dump(std::ofstream& out, const char* run, const BopFrameRef& ref, const PipelineResult& r) {
  char buf[64];
  out << run << ' ' << ref.scene_id << ' ' << ref.im_id << " labels " << r.labels.width << 'x'
      << r.labels.height << ' ' << Fnv(r.labels.data.data(), r.labels.data.size() * sizeof(int32_t))
      << '\n';
  for (const Detection& d : r.detections) {
    out << run << ' ' << ref.scene_id << ' ' << ref.im_id << " det " << d.object_id << " track "
        << d.track_id;
    for (double v : {d.score, d.raw_score, d.fit_error_m, d.visible_fraction}) {
      std::snprintf(buf, sizeof buf, " %.17g", v);
      out << buf;
    }
    const Eigen::Matrix4d m = d.pose.matrix();
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 4; ++j) {
        std::snprintf(buf, sizeof buf, " %.17g", m(i, j));
        out << buf;
      }
    out << " pixels " << d.pixels.size() << ' '
        << Fnv(d.pixels.data(), d.pixels.size() * sizeof(int)) << '\n';
  }
}

}  // namespace
}  // namespace scenepose

int main(int argc, char** argv) {
  using namespace scenepose;
  CLI::App app{"tracking streams against per-frame detection on a BOP dataset's sequences"};
  std::string dataset_dir, models, pipeline_name;
  int threads = 2;
  bool one_stream = false;
  TrackingOptions to;
  app.add_option("--dataset", dataset_dir, "BOP root or split folder (frames in order)")
      ->required();
  app.add_option("--models", models, "model bundle")->required();
  app.add_option("--pipeline", pipeline_name, "pipeline (default: the bundle's)");
  app.add_option("--threads", threads, "threads per frame")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--full-every", to.full_every, "full detection every N frames")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option(
         "--new-region-pixels", to.new_region_pixels,
         "full detection when this many more pixels than at the last one are unexplained (0 = off)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_flag("--one-stream", one_stream,
               "one stream over every scene (a new scene: objects moved)");
  std::string dump_path;
  app.add_option(
      "--dump", dump_path,
      "write every detection and label image hash of both runs here (golden runs; no times)");
  CLI11_PARSE(app, argc, argv);
  auto bundle = LoadBundle(models);
  if (!bundle.ok()) return std::fprintf(stderr, "%s\n", bundle.status().ToString().c_str()), 1;
  auto dataset = BopDataset::Open(dataset_dir);
  if (!dataset.ok()) return std::fprintf(stderr, "%s\n", dataset.status().ToString().c_str()), 1;
  auto eval = LoadEvalModels(dataset->models_dir());
  if (!eval.ok()) return std::fprintf(stderr, "%s\n", eval.status().ToString().c_str()), 1;
  const auto points = PointsOf(*eval);
  const Pipeline pipeline(*bundle);
  PipelineRequest req;
  req.pipeline = pipeline_name;
  req.threads = threads;
  std::ofstream dump;
  if (!dump_path.empty()) {
    dump.open(dump_path);
    if (!dump) return std::fprintf(stderr, "cannot write %s\n", dump_path.c_str()), 1;
    req.want_labels = true;
  }
  Run tracked, full;
  tracked.models = full.models = &*eval;
  int lost = 0, new_regions = 0;
  std::unique_ptr<Tracker> tracker;
  int scene = -1;
  for (const auto& ref : dataset->frames()) {
    auto f = dataset->Read(ref);
    if (!f.ok()) return std::fprintf(stderr, "%s\n", f.status().ToString().c_str()), 1;
    if (!tracker || (!one_stream && ref.scene_id != scene)) tracker = std::make_unique<Tracker>(to);
    scene = ref.scene_id;
    SteadyTime t = Now();
    auto step = tracker->Step(pipeline, f->frame, req);
    const double ms = MsSince(t);
    if (!step.ok()) return std::fprintf(stderr, "%s\n", step.status().ToString().c_str()), 1;
    (step->full_detection ? tracked.ms_full : tracked.ms_tracked).push_back(ms);
    lost += step->lost;
    new_regions += step->new_region;
    tracked.Add(*f, step->result.detections, MatchFrame(step->result.detections, f->gt, points));
    if (dump.is_open())
      Dump(dump, step->full_detection ? "tracked-full" : "tracked", ref, step->result);
    t = Now();
    auto r = pipeline.Run(f->frame, req);
    full.ms_full.push_back(MsSince(t));
    if (!r.ok()) return std::fprintf(stderr, "%s\n", r.status().ToString().c_str()), 1;
    full.Add(*f, r->detections, MatchFrame(r->detections, f->gt, points));
    if (dump.is_open()) Dump(dump, "per-frame", ref, *r);
  }
  std::printf("%s: %zu frames, full detection every %d frames%s; tracks lost %d; new regions %d\n",
              dataset_dir.c_str(), dataset->frames().size(), to.full_every,
              one_stream ? ", one stream" : ", a stream per scene", lost, new_regions);
  tracked.Print("tracked");
  full.Print("per-frame");
  return 0;
}
