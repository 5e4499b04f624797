#include "pipeline/fusion.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "core/timing.h"
#include "geometry/depth_cloud.h"
#include "model/model_bundle.h"
#include "verification/verification_object.h"

namespace scenepose {
namespace {

double Logit(double p) {
  p = std::clamp(p, 0.01, 0.99);
  return std::log(p / (1.0 - p));
}

double Sigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }

/// The pixel of the subsampled view nearest the projection of camera point q (q.z > 0).
bool PixelOf(const Intrinsics& k, const Eigen::Vector3d& q, int* u, int* v) {
  const double uf = k.fx * q.x() / q.z() + k.cx + 0.5, vf = k.fy * q.y() / q.z() + k.cy + 0.5;
  if (!(uf >= 0.0 && uf < k.width && vf >= 0.0 && vf < k.height)) return false;
  *u = static_cast<int>(uf);
  *v = static_cast<int>(vf);
  return true;
}

/// Every model point of `model` at `object_to_world` that `view` sees facing it with a
/// measurement within `gate` of its depth: f(x, n, m) with the point, its normal and the
/// measured point, all in the world frame.
template <typename F>
void ForEachCorrespondence(const SceneFusion::View& view,
                           const OrientedPoints& model,
                           const Eigen::Isometry3d& object_to_world,
                           double gate,
                           F&& f) {
  const Eigen::Isometry3d T = view.camera_to_world.inverse() * object_to_world;
  const Intrinsics& k = view.intrinsics;
  for (size_t i = 0; i < model.size(); ++i) {
    const Eigen::Vector3d q = T * model.points[i].cast<double>();
    if (!(q.z() > 0.0)) continue;
    const Eigen::Vector3d nc = T.linear() * model.normals[i].cast<double>();
    if (nc.dot(q) >= 0.0) continue;
    int u, v;
    if (!PixelOf(k, q, &u, &v)) continue;
    const float z = view.depth.at(u, v);
    if (!(z > 0.0f) || std::abs(z - q.z()) > gate) continue;
    const Eigen::Vector3d mc((u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z);
    f(view.camera_to_world * q, view.camera_to_world.linear() * nc, view.camera_to_world * mc);
  }
}

/// exp([w, t]) * T for the twist d = (w, t), with T's rotation kept orthonormal.
Eigen::Isometry3d TwistStep(const Eigen::Matrix<double, 6, 1>& d, const Eigen::Isometry3d& T) {
  Eigen::Isometry3d step = Eigen::Isometry3d::Identity();
  const Eigen::Vector3d w = d.head<3>();
  if (w.norm() > 1e-12)
    step.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
  step.translation() = d.tail<3>();
  Eigen::Isometry3d out = step * T;
  out.linear() = Eigen::Quaterniond(out.rotation()).normalized().toRotationMatrix();
  return out;
}

}  // namespace

absl::Status FusionOptions::Validate() const {
  if (!(associate_m > 0.0)) return absl::InvalidArgumentError("fusion: associate_m must be > 0");
  if (!(min_candidate_probability >= 0.0 && min_candidate_probability < 1.0))
    return absl::InvalidArgumentError("fusion: min_candidate_probability must be in [0, 1)");
  if (!(prior > 0.0 && prior < 1.0))
    return absl::InvalidArgumentError("fusion: prior must be in (0, 1)");
  if (max_views < 1) return absl::InvalidArgumentError("fusion: max_views must be >= 1");
  if (max_instances < 1) return absl::InvalidArgumentError("fusion: max_instances must be >= 1");
  if (view_stride < 1) return absl::InvalidArgumentError("fusion: view_stride must be >= 1");
  if (model_points < 50) return absl::InvalidArgumentError("fusion: model_points must be >= 50");
  if (!(agree_m > 0.0) || !(free_space_m > 0.0))
    return absl::InvalidArgumentError("fusion: agree_m and free_space_m must be > 0");
  if (!(free_space_fraction > 0.0 && free_space_fraction <= 1.0))
    return absl::InvalidArgumentError("fusion: free_space_fraction must be in (0, 1]");
  if (min_seen_points < 1)
    return absl::InvalidArgumentError("fusion: min_seen_points must be >= 1");
  if (refine_iterations < 0)
    return absl::InvalidArgumentError("fusion: refine_iterations must be >= 0");
  if (camera_iterations < 0 || !(camera_match_m > 0.0) || camera_min_points < 1 ||
      !(camera_max_m > 0.0) || !(camera_max_deg > 0.0) || !(camera_min_m >= 0.0) ||
      !(camera_min_deg >= 0.0) || !(camera_min_gain > 0.0 && camera_min_gain <= 1.0))
    return absl::InvalidArgumentError(
        "fusion: camera_iterations >= 0, camera_min_points >= 1, camera_match_m, camera_max_m, "
        "camera_max_deg > 0 "
        "camera_min_m, camera_min_deg >= 0 and camera_min_gain in (0, 1]");
  return absl::OkStatus();
}

SceneFusion::SceneFusion(FusionOptions options) : options_(std::move(options)) {}

void SceneFusion::Reset() {
  views_.clear();
  reported_.clear();
  entries_.clear();
  instances_.clear();
}

SceneFusion::Evidence SceneFusion::Observe(const View& view,
                                           const OrientedPoints& model,
                                           const Eigen::Isometry3d& object_to_world,
                                           const FusionOptions& o) {
  Evidence e;
  const Eigen::Isometry3d T = view.camera_to_world.inverse() * object_to_world;
  const Eigen::Matrix3d R = T.linear();
  for (size_t i = 0; i < model.size(); ++i) {
    const Eigen::Vector3d q = T * model.points[i].cast<double>();
    if (!(q.z() > 0.0)) continue;
    if (model.has_normals() && (R * model.normals[i].cast<double>()).dot(q) >= 0.0)
      continue;  // faces away
    int u, v;
    if (!PixelOf(view.intrinsics, q, &u, &v)) continue;
    const float z = view.depth.at(u, v);
    if (!(z > 0.0f)) continue;
    ++e.seen;
    const double d = z - q.z();
    if (std::abs(d) <= o.agree_m) {
      ++e.agree;
    } else if (d < 0.0) {
      ++e.occluded;
    } else if (d > o.free_space_m) {
      // Free only when the whole 3 x 3 neighbourhood lies beyond: a point on the silhouette
      // may fall on the background pixel next to it (the view is subsampled).
      bool beyond = true;
      for (int dv = -1; dv <= 1 && beyond; ++dv)
        for (int du = -1; du <= 1 && beyond; ++du) {
          if (!view.depth.Contains(u + du, v + dv)) continue;
          const float zn = view.depth.at(u + du, v + dv);
          beyond = !(zn > 0.0f) || zn - q.z() > o.free_space_m;
        }
      e.free += beyond;
    }
  }
  return e;
}

const SceneFusion::ObjectModel* SceneFusion::Model(const ModelBundle& bundle, int object_id) {
  if (models_of_ != &bundle) {  // a reloaded bundle: its models
    models_.clear();
    models_of_ = &bundle;
  }
  auto it = models_.find(object_id);
  if (it != models_.end()) return &it->second;
  auto v = bundle.verification_objects().find(object_id);
  if (v == bundle.verification_objects().end()) return nullptr;
  ObjectModel m{EvenSubsample(v->second->points, options_.model_points), v->second->extent,
                v->second->diameter_m};
  return &models_.emplace(object_id, std::move(m)).first->second;
}

bool SceneFusion::RefineAndCheck(Entry* e, const OrientedPoints& model) {
  SceneInstance& inst = e->instance;
  // Joint point-to-plane ICP in the world frame: for each view, each seen model point x (world)
  // with normal n (world) and the measured point m (world) at its pixel, r = n . (x - m); the
  // update exp([w, t]) T changes x by w x x + t, so dr = (x x n) . w + n . t.
  for (int it = 0; it < options_.refine_iterations; ++it) {
    Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
    int n = 0;
    for (const View& view : views_) {
      ForEachCorrespondence(
          view, model, inst.pose_in_world, options_.agree_m,
          [&](const Eigen::Vector3d& x, const Eigen::Vector3d& nw, const Eigen::Vector3d& m) {
            Eigen::Matrix<double, 6, 1> J;
            J << x.cross(nw), nw;
            H += J * J.transpose();
            g += J * nw.dot(x - m);
            ++n;
          });
    }
    if (n < 12) break;
    H.diagonal().array() += 1e-6 * (1.0 + H.diagonal().array());
    const Eigen::Matrix<double, 6, 1> d = -H.ldlt().solve(g);
    if (!d.allFinite()) break;
    inst.pose_in_world = TwistStep(d, inst.pose_in_world);
    if (d.norm() < 1e-6) break;
  }
  if ((inst.pose_in_world.translation() - e->seed.translation()).norm() >
      0.5 * options_.associate_m) {
    inst.pose_in_world = e->seed;
  }
  inst.seen_views = 0;
  inst.free_space_share = 0.0;
  e->agree_share = 0.0;
  bool free = false;
  for (const View& view : views_) {
    const Evidence ev = Observe(view, model, inst.pose_in_world, options_);
    if (ev.seen < options_.min_seen_points) continue;
    ++inst.seen_views;
    const double share = static_cast<double>(ev.free) / ev.seen;
    inst.free_space_share = std::max(inst.free_space_share, share);
    e->agree_share += static_cast<double>(ev.agree) / ev.seen;
    free = free || share >= options_.free_space_fraction;
  }
  if (inst.seen_views > 0) e->agree_share /= inst.seen_views;
  return !free;
}

LogisticModel DefaultFusionCalibration() {
  // scenepose-eval --dataset clutter-2803 --fuse --fuse-fit (see the header).
  static const char* kModel =
      R"json({"bias":-4.806459715506368,"features":["sum_logit","max_logit","kept_views","unsupported_views","agree_share","free_share","inside_share"],"mean":[-1.1535916741400551,-0.8120066364936657,0.6298092466860576,2.796314258001969,0.5783184822293521,0.025659829562348448,0.19730143334411035],"model":"logistic","positives":341,"samples":3093,"scale":[3.085075691270812,1.5616039551264003,1.3292612714551115,2.420389596948323,0.23190024848271965,0.052596839933788886,0.2049397807730864],"weights":[0.45074780991317875,0.462167371815643,1.6552447913777493,-1.1813801272257212,0.17902596745353605,-0.9731919552952284,-1.57369268706438]})json";
  auto m = LogisticModel::FromJson(kModel, FusionFeatureNames());
  if (!m.ok()) std::abort();  // a malformed constant: caught by every fusion test
  return *std::move(m);
}

const std::vector<std::string>& FusionFeatureNames() {
  static const std::vector<std::string> names{"sum_logit",  "max_logit",         "support_views",
                                              "kept_views", "unsupported_views", "agree_share",
                                              "free_share", "inside_share"};
  return names;
}

absl::StatusOr<LogisticModel> FitFusionCalibration(const std::vector<CalibrationSample>& samples) {
  CalibrationOptions co;
  co.signs = {{"sum_logit", 1},   {"max_logit", 1},          {"support_views", 1},
              {"kept_views", 1},  {"unsupported_views", -1}, {"agree_share", 1},
              {"free_share", -1}, {"inside_share", -1}};
  return LogisticModel::Fit(samples, FusionFeatureNames(), co);
}

absl::StatusOr<LogisticModel> ReadFusionCalibration(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError("cannot open fusion calibration " + path);
  std::stringstream text;
  text << in.rdbuf();
  auto m = LogisticModel::FromJson(text.str(), FusionFeatureNames());
  if (!m.ok()) return absl::InvalidArgumentError(absl::StrCat(path, ": ", m.status().message()));
  return m;
}

void SceneFusion::Score(const ModelBundle& bundle) {
  const double prior = Logit(options_.prior);
  // The rule first (it orders the instances for the interpenetration test).
  std::vector<double> rule(entries_.size());
  for (size_t i = 0; i < entries_.size(); ++i) {
    double L = prior;
    for (double l : entries_[i].logits) L += l - prior;
    rule[i] = L;
  }
  for (size_t i = 0; i < entries_.size(); ++i) {
    Entry& a = entries_[i];
    const ObjectModel& ma = *Model(bundle, a.instance.object_id);
    double inside = 0.0;
    for (size_t j = 0; j < entries_.size(); ++j) {
      if (j == i || !(rule[j] > rule[i] || (rule[j] == rule[i] && j < i))) continue;
      const Entry& b = entries_[j];
      const ObjectModel& mb = *Model(bundle, b.instance.object_id);
      const double reach = 0.5 * (ma.diameter_m + mb.diameter_m);
      if ((a.instance.pose_in_world.translation() - b.instance.pose_in_world.translation()).norm() >
          reach)
        continue;
      // a's points in b's frame, inside b's extent shrunk by the margin.
      const Eigen::Isometry3f ab =
          (b.instance.pose_in_world.inverse() * a.instance.pose_in_world).cast<float>();
      const Eigen::Vector3f lo =
          mb.extent.min.array() + static_cast<float>(options_.inside_margin_m);
      const Eigen::Vector3f hi =
          mb.extent.max.array() - static_cast<float>(options_.inside_margin_m);
      int n = 0;
      for (const Vec3f& p : ma.points.points) {
        const Eigen::Vector3f q = ab * p;
        n += (q.array() >= lo.array()).all() && (q.array() <= hi.array()).all();
      }
      inside = std::max(inside, static_cast<double>(n) / std::max<size_t>(1, ma.points.size()));
    }
    double sum = 0.0, mx = -1e9;
    int kept = 0;
    for (size_t k = 0; k < a.logits.size(); ++k) {
      sum += a.logits[k];
      mx = std::max(mx, a.logits[k]);
      kept += a.kept[k];
    }
    const int support = static_cast<int>(a.logits.size());
    a.instance.features = {sum,
                           mx,
                           static_cast<double>(support),
                           static_cast<double>(kept),
                           static_cast<double>(std::max(0, a.instance.seen_views - support)),
                           a.agree_share,
                           a.instance.free_space_share,
                           inside};
    a.instance.probability = options_.calibration.has_value()
                                 ? options_.calibration->Probability(a.instance.features)
                                 : Sigmoid(rule[i]);
  }
}

bool SceneFusion::AlignCamera(const ModelBundle& bundle, View* view) {
  // r = n . (m - x) for a model point x (world, normal n) and the measured point m = C m_c;
  // the update exp([w, t]) C moves m by w x m + t: dr = (m x n) . w + n . t.
  const Eigen::Isometry3d reported = view->camera_to_world;
  Eigen::Isometry3d C = reported;
  bool ok = false;
  double rms_reported = -1.0, rms = -1.0;
  for (int it = 0; it <= options_.camera_iterations; ++it) {  // the last pass only measures
    Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
    int n = 0, instances = 0;
    double sum_sq = 0.0;
    view->camera_to_world = C;
    for (const Entry& e : entries_) {
      if (e.instance.probability < 0.5) continue;
      int here = 0;
      // The measured point m moves with the camera: dr = (m x n) . w + n . t.
      ForEachCorrespondence(
          *view, Model(bundle, e.instance.object_id)->points, e.instance.pose_in_world,
          options_.camera_match_m,
          [&](const Eigen::Vector3d& x, const Eigen::Vector3d& nw, const Eigen::Vector3d& m) {
            Eigen::Matrix<double, 6, 1> J;
            J << m.cross(nw), nw;
            const double r = nw.dot(m - x);
            H += J * J.transpose();
            g += J * r;
            sum_sq += r * r;
            ++here;
          });
      n += here;
      instances += here > 20;
    }
    if (n < options_.camera_min_points || instances < 2) break;
    rms = std::sqrt(sum_sq / n);
    if (it == 0) rms_reported = rms;
    if (it == options_.camera_iterations) break;
    H.diagonal().array() += 1e-6 * (1.0 + H.diagonal().array());
    const Eigen::Matrix<double, 6, 1> d = -H.ldlt().solve(g);
    if (!d.allFinite()) break;
    C = TwistStep(d, C);
    ok = true;
    if (d.norm() < 1e-7) break;
  }
  // Taken only when it explains the instances clearly better than the reported pose (on a
  // pose that is right already, the alignment would only fit the sensor's noise), and when it
  // is neither implausibly large nor too small to matter.
  const double moved_m = (C.translation() - reported.translation()).norm();
  const double turned = Eigen::AngleAxisd((C * reported.inverse()).rotation()).angle();
  const bool take =
      ok && rms >= 0.0 && rms <= options_.camera_min_gain * rms_reported &&
      moved_m <= options_.camera_max_m && turned <= options_.camera_max_deg * M_PI / 180.0 &&
      (moved_m >= options_.camera_min_m || turned >= options_.camera_min_deg * M_PI / 180.0);
  view->camera_to_world = take ? C : reported;
  return take;
}

void SceneFusion::Recentre() {
  // The mean correction (small: its rotation vectors and translations averaged).
  Eigen::Vector3d w = Eigen::Vector3d::Zero(), t = Eigen::Vector3d::Zero();
  for (size_t v = 0; v < views_.size(); ++v) {
    const Eigen::Isometry3d delta = views_[v].camera_to_world * reported_[v].inverse();
    const Eigen::AngleAxisd aa(delta.rotation());
    w += aa.angle() * aa.axis();
    t += delta.translation();
  }
  w /= static_cast<double>(views_.size());
  t /= static_cast<double>(views_.size());
  if (w.norm() < 1e-12 && t.norm() < 1e-12) return;
  Eigen::Isometry3d mean = Eigen::Isometry3d::Identity();
  if (w.norm() > 1e-12)
    mean.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
  mean.translation() = t;
  const Eigen::Isometry3d G = mean.inverse();
  for (View& v : views_) v.camera_to_world = G * v.camera_to_world;
  for (Entry& e : entries_) {
    e.instance.pose_in_world = G * e.instance.pose_in_world;
    e.seed = G * e.seed;
  }
}

namespace {

// One of a frame's candidates for the scene, and whether verification kept it.
struct FrameCandidate {
  const Detection* d;
  bool kept;
};

// The frame's candidates that may start or support instances, most probable first.
std::vector<FrameCandidate> FrameCandidates(const PipelineResult& result,
                                            double min_candidate_probability) {
  // The detections with their final scores, and the candidates verification kept back with
  // their candidate probabilities (a kept candidate is one of the detections).
  std::vector<FrameCandidate> cands;
  for (const Detection& d : result.detections)
    if (d.score >= min_candidate_probability) cands.push_back({&d, true});
  for (size_t i = 0; i < result.candidates.size(); ++i) {
    const bool kept =
        i < result.candidate_verdicts.size() && result.candidate_verdicts[i] == "kept";
    if (!kept && result.candidates[i].score >= min_candidate_probability) {
      cands.push_back({&result.candidates[i], false});
    }
  }
  std::stable_sort(
      cands.begin(), cands.end(),
      [](const FrameCandidate& a, const FrameCandidate& b) { return a.d->score > b.d->score; });
  return cands;
}

}  // namespace

// Associates the frame's candidates with the entries, starting instances where needed.
absl::Status SceneFusion::Associate(const PipelineResult& result,
                                    const Eigen::Isometry3d& camera_to_world,
                                    int view_index,
                                    std::vector<Entry>* entries_out,
                                    std::vector<uint8_t>* touched_out,
                                    FusionStats* stats) const {
  std::vector<Entry>& entries = *entries_out;
  std::vector<uint8_t>& touched = *touched_out;
  for (const FrameCandidate& c : FrameCandidates(result, options_.min_candidate_probability)) {
    const Detection* d = c.d;
    const Eigen::Isometry3d pw = camera_to_world * d->pose;
    int best = -1;
    double best_dist = options_.associate_m;
    for (size_t i = 0; i < entries.size(); ++i) {
      if (entries[i].instance.object_id != d->object_id) continue;
      const double dist =
          (entries[i].instance.pose_in_world.translation() - pw.translation()).norm();
      if (dist <= best_dist) best = static_cast<int>(i), best_dist = dist;
    }
    if (best >= 0 && touched[best]) {  // a weaker candidate of an instance this view supports
      entries[best].kept.back() = entries[best].kept.back() || c.kept;
      continue;
    }
    if (best < 0) {
      if (static_cast<int>(entries.size()) >= options_.max_instances) {
        return absl::ResourceExhaustedError(
            absl::StrCat("fusion: the scene holds at most ", options_.max_instances,
                         " instances (fusion max_instances); reset the scene "
                         "(ResetScene) or start a new stream"));
      }
      Entry e;
      e.instance.id = next_id_ + stats->started;
      e.instance.object_id = d->object_id;
      e.instance.object_name = d->object_name;
      e.instance.pose_in_world = e.seed = pw;
      entries.push_back(std::move(e));
      touched.push_back(0);
      best = static_cast<int>(entries.size()) - 1;
      ++stats->started;
    } else {
      ++stats->associated;
    }
    Entry& e = entries[best];
    touched[best] = 1;
    e.instance.views.push_back(view_index);
    e.logits.push_back(Logit(d->score));
    e.kept.push_back(c.kept);
    if (d->score > e.best_probability) {  // the most probable candidate's pose seeds the refinement
      e.best_probability = d->score;
      e.instance.pose_in_world = e.seed = pw;
    }
  }
  return absl::OkStatus();
}

// Refines and checks the instances, drops the disproved ones and merges coincident ones.
void SceneFusion::RefineAndMerge(const ModelBundle& bundle,
                                 const std::vector<uint8_t>& touched,
                                 FusionStats* stats) {
  // Refine and check the instances this view proposed or sees; drop those it shows to be free
  // space.
  std::vector<Entry> kept;
  for (size_t i = 0; i < entries_.size(); ++i) {
    Entry& e = entries_[i];
    const ObjectModel& model = *Model(bundle, e.instance.object_id);
    const bool sees =
        touched[i] ||
        Observe(views_.back(), model.points, e.instance.pose_in_world, options_).seen >=
            options_.min_seen_points;
    if (sees && !RefineAndCheck(&e, model.points)) {
      ++stats->removed_free_space;
      stats->removed.push_back(e.instance);
      continue;
    }
    kept.push_back(std::move(e));
  }
  // Two instances of one object that refinement brought together are one: the views the
  // weaker adds go to the stronger (each view once).
  std::sort(kept.begin(), kept.end(),
            [](const Entry& a, const Entry& b) { return a.best_probability > b.best_probability; });
  entries_.clear();
  for (Entry& e : kept) {
    Entry* into = nullptr;
    for (Entry& f : entries_) {
      if (f.instance.object_id == e.instance.object_id &&
          (f.instance.pose_in_world.translation() - e.instance.pose_in_world.translation())
                  .norm() <= options_.associate_m) {
        into = &f;
        break;
      }
    }
    if (into == nullptr) {
      entries_.push_back(std::move(e));
      continue;
    }
    for (size_t k = 0; k < e.instance.views.size(); ++k) {
      auto at =
          std::find(into->instance.views.begin(), into->instance.views.end(), e.instance.views[k]);
      if (at != into->instance.views.end()) {
        const size_t j = static_cast<size_t>(at - into->instance.views.begin());
        into->logits[j] = std::max(into->logits[j], e.logits[k]);
        into->kept[j] = into->kept[j] || e.kept[k];
        continue;
      }
      into->instance.views.push_back(e.instance.views[k]);
      into->logits.push_back(e.logits[k]);
      into->kept.push_back(e.kept[k]);
    }
    ++stats->merged;
  }
}

absl::StatusOr<FusionStats> SceneFusion::Step(const ModelBundle& bundle,
                                              const Frame& frame,
                                              const PipelineResult& result) {
  const auto t0 = Now();
  SP_RETURN_IF_ERROR(options_.Validate());
  if (!frame.camera_to_world.has_value()) {
    return absl::InvalidArgumentError(
        "fusion: the frame carries no camera_to_world (the camera's pose in the world)");
  }
  SP_RETURN_IF_ERROR(ValidateRigid(*frame.camera_to_world, "fusion: camera_to_world"));
  if (static_cast<int>(views_.size()) >= options_.max_views) {
    return absl::ResourceExhaustedError(
        absl::StrCat("fusion: the scene keeps at most ", options_.max_views,
                     " views (fusion max_views); reset the scene (ResetScene) or "
                     "start a new stream"));
  }
  // The view, subsampled.
  View view;
  view.depth =
      SubsampleDepth(frame.depth, frame.intrinsics, options_.view_stride, &view.intrinsics);
  view.camera_to_world = *frame.camera_to_world;
  const int view_index = static_cast<int>(views_.size());
  FusionStats stats;
  if (options_.camera_iterations > 0 && AlignCamera(bundle, &view)) {
    stats.camera_corrected = true;
    stats.camera_correction = view.camera_to_world * frame.camera_to_world->inverse();
  }
  const Eigen::Isometry3d camera_to_world = view.camera_to_world;

  // This frame's candidates in the world, most probable first; at most one per instance.
  std::vector<Entry> entries = entries_;  // the scene changes only when the frame is accepted
  std::vector<uint8_t> touched(entries.size(), 0);
  SP_RETURN_IF_ERROR(Associate(result, camera_to_world, view_index, &entries, &touched, &stats));
  for (const Entry& e : entries) {
    if (Model(bundle, e.instance.object_id) == nullptr) {
      return absl::InvalidArgumentError(
          absl::StrCat("fusion: object ", e.instance.object_id, " is not in the bundle"));
    }
  }
  next_id_ += stats.started;
  views_.push_back(std::move(view));
  reported_.push_back(*frame.camera_to_world);
  entries_ = std::move(entries);
  RefineAndMerge(bundle, touched, &stats);
  Score(bundle);
  if (options_.camera_iterations > 0) Recentre();
  instances_.clear();
  for (const Entry& e : entries_) instances_.push_back(e.instance);
  std::sort(
      instances_.begin(), instances_.end(),
      [](const SceneInstance& a, const SceneInstance& b) { return a.probability > b.probability; });
  stats.views = static_cast<int>(views_.size());
  stats.ms = MsSince(t0);
  return stats;
}

}  // namespace scenepose
