#include "registration/obj_rec_ransac.h"

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <random>
#include <unordered_map>

#include "absl/strings/str_cat.h"
#include "core/mix.h"
#include "core/status_macros.h"
#include "core/timing.h"

namespace scenepose {
namespace {

/// Uniform grid over the scene points with cells as large as the pair search radius, so the
/// partners of a point at distance d lie in its 27 neighbouring cells.
class ShellGrid {
 public:
  ShellGrid(const std::vector<Vec3f>& pts, float cell) : pts_(pts), inv_(1.0f / cell) {
    for (size_t i = 0; i < pts.size(); ++i)
      cells_[Key(Cell(pts[i]))].push_back(static_cast<int>(i));
  }
  /// Indices j with lo <= |p_j - p| <= hi.
  void Shell(const Vec3f& p, float lo, float hi, std::vector<int>* out) const {
    out->clear();
    const Eigen::Vector3i c = Cell(p);
    const float lo2 = lo * lo, hi2 = hi * hi;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          auto it = cells_.find(Key(c + Eigen::Vector3i(dx, dy, dz)));
          if (it == cells_.end()) continue;
          for (int j : it->second) {
            const float d2 = (pts_[j] - p).squaredNorm();
            if (d2 >= lo2 && d2 <= hi2) out->push_back(j);
          }
        }
  }

 private:
  Eigen::Vector3i Cell(const Vec3f& p) const { return CellOf(p, inv_); }
  static uint64_t Key(const Eigen::Vector3i& c) { return CellKey(c); }
  const std::vector<Vec3f>& pts_;
  float inv_;
  std::unordered_map<uint64_t, std::vector<int>> cells_;
};

struct Hypothesis {
  const ModelLibrary::Object* object = nullptr;
  Eigen::Isometry3f pose;
  PoseEvaluation eval;
  std::vector<int> blocks;  // sorted unique conflict blocks of the matched pixels
  uint64_t order = 0;       // deterministic tie-break: (sample, candidate)
  double Weight() const { return eval.matched; }
};

std::vector<int> Blocks(const std::vector<int>& pixels, int width, int block) {
  const int bw = (width + block - 1) / block;
  std::vector<int> out;
  out.reserve(pixels.size());
  for (int idx : pixels) out.push_back((idx / width) / block * bw + (idx % width) / block);
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

/// Greedy maximum-weight independent set of the conflict graph (an edge joins hypotheses
/// sharing more than `max_overlap` of the smaller one's pixel blocks): hypotheses in
/// decreasing weight, each kept unless it conflicts with a kept one.
std::vector<Hypothesis> FilterConflicts(std::vector<Hypothesis> hyps,
                                        double max_overlap,
                                        size_t limit) {
  std::sort(hyps.begin(), hyps.end(), [](const Hypothesis& a, const Hypothesis& b) {
    return a.Weight() != b.Weight() ? a.Weight() > b.Weight() : a.order < b.order;
  });
  std::vector<Hypothesis> kept;
  std::unordered_map<int, int> owner;  // block -> index of the kept hypothesis claiming it
  std::vector<int> shared;
  for (auto& h : hyps) {
    if (kept.size() >= limit) break;
    if (h.blocks.empty()) continue;
    shared.assign(kept.size(), 0);
    for (int b : h.blocks) {
      auto it = owner.find(b);
      if (it != owner.end()) ++shared[it->second];
    }
    bool conflict = false;
    for (size_t k = 0; k < kept.size() && !conflict; ++k) {
      const double smaller = static_cast<double>(std::min(h.blocks.size(), kept[k].blocks.size()));
      conflict = shared[k] > max_overlap * smaller;
    }
    if (conflict) continue;
    for (int b : h.blocks) owner.emplace(b, static_cast<int>(kept.size()));
    kept.push_back(std::move(h));
  }
  return kept;
}

/// Pixel blocks both hypotheses claim (their sorted block lists merged).
size_t SharedBlocks(const Hypothesis& h, const Hypothesis& k) {
  size_t common = 0;
  auto a = h.blocks.begin(), b = k.blocks.begin();
  while (a != h.blocks.end() && b != k.blocks.end()) {
    if (*a < *b) {
      ++a;
    } else if (*b < *a) {
      ++b;
    } else {
      ++common, ++a, ++b;
    }
  }
  return common;
}

bool Conflicts(const Hypothesis& h, const std::vector<Hypothesis>& kept, double max_overlap) {
  for (const auto& k : kept)
    if (SharedBlocks(h, k) > max_overlap * std::min(h.blocks.size(), k.blocks.size())) return true;
  return false;
}

/// The rotations of a and b differ by less than 10 degrees: the angle of R_a^T R_b is below
/// theta exactly when its trace, the sum of the element products of R_a and R_b, exceeds
/// 1 + 2 cos(theta) (nine products instead of an axis-angle conversion).
bool WithinAngle(const Eigen::Isometry3f& a, const Eigen::Isometry3f& b) {
  constexpr float kMinTrace = 1.0f + 2.0f * 0.98480775f;  // cos(10 degrees)
  return a.linear().cwiseProduct(b.linear()).sum() > kMinTrace;
}

/// Poses within 1 cm and 10 degrees: for one object, one hypothesis twice.
bool SamePose(const Eigen::Isometry3f& a, const Eigen::Isometry3f& b) {
  return (a.translation() - b.translation()).norm() <= 0.01f && WithinAngle(a, b);
}

/// Share of a's matched pixel blocks that b claims too.
double Covered(const Hypothesis& a, const Hypothesis& b) {
  return a.blocks.empty() ? 0.0 : static_cast<double>(SharedBlocks(a, b)) / a.blocks.size();
}

/// Hypothesis a of a symmetric object explains what b does: b claims at least `share` of a's
/// matched pixel blocks (and, `both_ways`, a of b's) and their model centroids lie within
/// 1 cm. Its equivalent poses are that, whatever their rotations. An unrefined hypothesis has
/// matched only the acceptance test's points, so its blocks are sparse beside a refined one's:
/// against a refined b it is tested one way. (An asymmetric object's poses that explain the
/// same pixels, a flip of a nearly symmetric part, are not equivalent: the verifier chooses.)
bool SameExplanation(const Hypothesis& a, const Hypothesis& b, double share, bool both_ways) {
  if (share <= 0.0 || !a.object->symmetric) return false;
  const Vec3f& c = a.object->centroid;
  if ((a.pose * c - b.pose * c).norm() > 0.01f) return false;
  return Covered(a, b) >= share && (!both_ways || Covered(b, a) >= share);
}

/// h duplicates a kept (refined) hypothesis; `refined`: h is refined too.
bool Duplicates(const Hypothesis& h,
                const std::vector<Hypothesis>& kept,
                double share,
                bool refined) {
  for (const auto& k : kept)
    if (SamePose(h.pose, k.pose) || SameExplanation(h, k, share, refined)) return true;
  return false;
}

std::vector<Hypothesis> SelectRefined(std::vector<Hypothesis> hyps,
                                      const SceneView& view,
                                      int width,
                                      int threads,
                                      const ObjRecRansacOptions& o,
                                      bool keep_overlapping,
                                      bool whole_scene) {
  // Greedy selection over one object's accepted hypotheses, heaviest first, where only
  // refined, re-accepted hypotheses may suppress others: an unrefined hypothesis straddling
  // two touching instances would otherwise remove both and then fail after ICP itself.
  // Candidates are refined in fixed batches of 4 (parallel inside a batch, so the result
  // does not depend on the thread count).
  std::sort(hyps.begin(), hyps.end(), [](const Hypothesis& a, const Hypothesis& b) {
    return a.Weight() != b.Weight() ? a.Weight() > b.Weight() : a.order < b.order;
  });
  // With verification to follow (keep_overlapping), only duplicates of a kept hypothesis are
  // passed over: an overlapping wrong fit must not suppress the right one, the verifier
  // chooses between them with more evidence than the matched-point count.
  std::vector<Hypothesis> kept;
  // Both ours, on whole scenes only (inside class regions each cost F; see the options).
  const bool distinct = o.cluster_before_refinement && whole_scene;
  const double share = keep_overlapping && whole_scene ? o.duplicate_block_share : 0.0;
  auto passed_over = [&](const Hypothesis& h, bool refined) {
    return keep_overlapping ? Duplicates(h, kept, share, refined)
                            : Conflicts(h, kept, o.max_overlap_fraction);
  };
  // The accepted hypotheses are thousands; a heavier one within 1 cm and 10 degrees has
  // already been refined (or is in the batch), and refining this one too would spend the
  // budget on the same pose twice: pass over duplicates of the unrefined poses as well
  // (with verification to follow, a symmetric object's equivalent ones too).
  std::vector<Hypothesis> refined_from;
  auto same_start = [&](const Hypothesis& h) {
    for (const auto& s : refined_from)
      if (SamePose(h.pose, s.pose) || SameExplanation(h, s, share, true)) return true;
    return false;
  };
  const int budget = keep_overlapping ? o.max_refined_verified : o.max_refined;
  constexpr size_t kBatch = 4;
  int refinements = 0;
  size_t next = 0;
  while (next < hyps.size() && refinements < budget) {
    std::vector<Hypothesis> batch;
    while (next < hyps.size() && batch.size() < kBatch &&
           refinements + static_cast<int>(batch.size()) < budget) {
      if (!passed_over(hyps[next], false) && !(distinct && same_start(hyps[next]))) {
        refined_from.push_back(hyps[next]);
        batch.push_back(std::move(hyps[next]));
      }
      ++next;
    }
    refinements += static_cast<int>(batch.size());
#pragma omp parallel for num_threads(threads) schedule(dynamic, 1)
    for (size_t i = 0; i < batch.size(); ++i) {
      Hypothesis& h = batch[i];
      h.pose = view.Refine(h.object->test_points, h.pose, o.icp_iterations);
      std::vector<int> pixels;
      h.eval = view.Evaluate(h.object->test_points, h.object->test_points.size(), h.pose, &pixels);
      h.blocks = h.eval.Accepted(o.acceptance) ? Blocks(pixels, width, o.conflict_block_px)
                                               : std::vector<int>{};
    }
    for (auto& h : batch) {
      if (!h.blocks.empty() && !passed_over(h, true)) kept.push_back(std::move(h));
    }
  }
  return kept;
}

// The objects a request names, all of the library's when it names none, in order.
absl::StatusOr<std::vector<const ModelLibrary::Object*>> RequestedObjects(
    const ModelLibrary& library, const RecognitionRequest& req) {
  std::vector<const ModelLibrary::Object*> objects;
  if (req.object_ids.empty()) {
    for (const auto& o : library.objects()) objects.push_back(&o);
  } else {
    for (int id : req.object_ids) {
      const auto* o = library.Find(id);
      if (o == nullptr) return absl::InvalidArgumentError(absl::StrCat("unknown object id ", id));
      objects.push_back(o);
    }
  }
  return objects;
}

// Scene points still to be explained (GB/GO rounds drop the explained ones), with normals.
void UnexplainedPoints(const RecognitionScene& scene,
                       const RecognitionRequest& req,
                       std::vector<Vec3f>* P,
                       std::vector<Vec3f>* N) {
  for (size_t i = 0; i < scene.points->size(); ++i) {
    const Vec3f& p = scene.points->points[i];
    if (req.already_explained != nullptr && p.z() > 0.0f) {
      const Eigen::Vector2d uv = scene.intrinsics->Project(p.cast<double>());
      const int u = static_cast<int>(std::lround(uv.x())),
                v = static_cast<int>(std::lround(uv.y()));
      if (scene.depth->Contains(u, v) && (*req.already_explained)[v * scene.depth->width + u])
        continue;
    }
    P->push_back(p);
    N->push_back(scene.points->normals[i]);
  }
}

// What every object's RANSAC reads: the scene points, the view, the library and the bounds.
struct SampleContext {
  const std::vector<Vec3f>& P;
  const std::vector<Vec3f>& N;
  const SceneView& view;
  const ModelLibrary& library;
  const ObjRecRansacOptions& options;
  const EarlyRejection quick_bounds, full_bounds;
  const float tol;
  const int width, cap;
};

// Tests the aligned pose of each candidate model pair of scene sample s, keeping the accepted.
void TestCandidates(const SampleContext& ctx,
                    const ModelLibrary::Object* obj,
                    const std::vector<const ModelPair*>& cands,
                    const PairFrame& frame,
                    int s,
                    std::vector<int>* pixels_scratch,
                    std::vector<Hypothesis>* out,
                    int64_t* tested_out) {
  const ObjRecRansacOptions& o = ctx.options;
  std::vector<int>& pixels = *pixels_scratch;
  int64_t& tested = *tested_out;
  for (size_t c = 0; c < cands.size(); ++c) {
    const Eigen::Isometry3f T = AlignFrames(cands[c]->frame, frame);
    ++tested;
    // The quick test, then the full one continuing from it (Screen): each point once.
    PoseEvaluation e;
    pixels.clear();
    ctx.view.Screen(obj->test_points, o.quick_test_points, T, &e, &pixels, &ctx.quick_bounds);
    if (e.rejected_early || e.score() < o.quick_min_score ||
        e.penalty_fraction() > ctx.quick_bounds.max_penalty_fraction) {
      continue;
    }
    ctx.view.Screen(obj->test_points, o.acceptance_test_points, T, &e, &pixels, &ctx.full_bounds);
    if (e.rejected_early || !e.Accepted(o.acceptance)) continue;
    Hypothesis h;
    h.object = obj;
    h.pose = T;
    h.eval = e;
    h.blocks = Blocks(pixels, ctx.width, o.conflict_block_px);
    h.order = (static_cast<uint64_t>(obj->id) << 48) | (static_cast<uint64_t>(s) << 16) | c;
    out->push_back(std::move(h));
  }
}

// RANSAC for one object: its accepted hypotheses in thread order, the count tested.
absl::StatusOr<std::vector<Hypothesis>> SampleHypotheses(const SampleContext& ctx,
                                                         const ModelLibrary::Object* obj,
                                                         int samples,
                                                         const RecognitionRequest& req,
                                                         int64_t* tested_out) {
  const std::vector<Vec3f>& P = ctx.P;
  const std::vector<Vec3f>& N = ctx.N;
  const float d = static_cast<float>(obj->pair_width_m);
  const float dtol = static_cast<float>(ctx.library.options().pair_width_tolerance_m);
  const ShellGrid grid(P, d + dtol);
  std::vector<std::vector<Hypothesis>> per_thread(req.threads);
  int64_t tested = 0;
  std::atomic<bool> stop{false};
#pragma omp parallel num_threads(req.threads) reduction(+ : tested)
  {
    std::vector<int> shell;
    std::vector<const ModelPair*> cands;
    std::vector<int> pixels;
    auto& out = per_thread[omp_get_thread_num()];
#pragma omp for schedule(dynamic, 16)
    for (int s = 0; s < samples; ++s) {
      if (req.cancelled && (s & 63) == 0 && req.cancelled())
        stop.store(true, std::memory_order_relaxed);
      if (stop.load(std::memory_order_relaxed)) continue;  // an OpenMP loop cannot break
      std::mt19937_64 rng(
          SplitMix(req.seed ^ SplitMix((static_cast<uint64_t>(obj->id) << 32) + s)));
      const int u = static_cast<int>(rng() % P.size());
      grid.Shell(P[u], d - dtol, d + dtol, &shell);
      if (shell.empty()) continue;
      const int v = shell[rng() % shell.size()];
      PairDescriptor desc;
      PairFrame frame;
      if (!DescribePair(P[u], N[u], P[v], N[v], ctx.library.options().limits, &desc, &frame))
        continue;
      cands.clear();
      ctx.library.Candidates(*obj, desc, ctx.tol, &cands);
      if (static_cast<int>(cands.size()) > ctx.cap) {
        std::shuffle(cands.begin(), cands.end(), rng);
        cands.resize(ctx.cap);
      }
      TestCandidates(ctx, obj, cands, frame, s, &pixels, &out, &tested);
    }
  }
  if (stop.load()) return absl::CancelledError("stopped while sampling");
  *tested_out = tested;
  std::vector<Hypothesis> mine;
  for (auto& v : per_thread)
    for (auto& h : v) mine.push_back(std::move(h));
  return mine;
}

// One object's refined selection from its accepted hypotheses `mine`.
std::vector<Hypothesis> SelectForObject(std::vector<Hypothesis> mine,
                                        const SceneView& view,
                                        int width,
                                        const ObjRecRansacOptions& options,
                                        const RecognitionRequest& req) {
  std::vector<Hypothesis> chosen;
  if (req.keep_overlapping && !req.whole_scene && options.with_published_selection) {
    // The published selection (conflicts suppressed, 30 refinements spread over distinct
    // places) and the duplicate-only one (60 refinements, which the periodic truss parts
    // of LN-66 spend on overlapping fits of one place): verification gets both, so it never
    // sees less than the recogniser's own output.
    chosen = SelectRefined(mine, view, width, req.threads, options, false, req.whole_scene);
    std::vector<Hypothesis> more =
        SelectRefined(std::move(mine), view, width, req.threads, options, true, req.whole_scene);
    for (auto& h : more) {
      bool seen = false;
      for (const auto& c : chosen) seen = seen || SamePose(h.pose, c.pose);
      if (!seen) chosen.push_back(std::move(h));
    }
  } else {
    chosen = SelectRefined(std::move(mine), view, width, req.threads, options, req.keep_overlapping,
                           req.whole_scene);
  }
  return chosen;
}

}  // namespace

absl::Status ObjRecRansacOptions::Validate() const {
  SP_RETURN_IF_ERROR(acceptance.Validate());
  if (!(angle_tolerance_rad > 0.0 && angle_tolerance_rad < M_PI / 2))
    return absl::InvalidArgumentError("angle_tolerance_rad must be in (0, pi/2)");
  if (!(relative_object_size > 0.0 && relative_object_size <= 1.0))
    return absl::InvalidArgumentError("relative_object_size must be in (0, 1]");
  if (!(success_probability > 0.0 && success_probability < 1.0))
    return absl::InvalidArgumentError("success_probability must be in (0, 1)");
  if (min_samples < 1 || max_samples < min_samples)
    return absl::InvalidArgumentError("need 1 <= min_samples <= max_samples");
  if (max_hypotheses_per_sample < 1 || whole_scene_max_hypotheses_per_sample < 1)
    return absl::InvalidArgumentError(
        "max_hypotheses_per_sample and whole_scene_max_hypotheses_per_sample must be >= 1");
  if (quick_test_points < 1 || acceptance_test_points < quick_test_points)
    return absl::InvalidArgumentError("need 1 <= quick_test_points <= acceptance_test_points");
  if (!(quick_min_score >= 0.0 && quick_min_score <= 1.0))
    return absl::InvalidArgumentError("quick_min_score must be in [0, 1]");
  if (!(max_overlap_fraction >= 0.0 && max_overlap_fraction <= 1.0))
    return absl::InvalidArgumentError("max_overlap_fraction must be in [0, 1]");
  if (!(duplicate_block_share >= 0.0 && duplicate_block_share <= 1.0))
    return absl::InvalidArgumentError("duplicate_block_share must be in [0, 1]");
  if (conflict_block_px < 1 || max_refined < 1 || max_refined_verified < 1 || icp_iterations < 0)
    return absl::InvalidArgumentError(
        "conflict_block_px and max_refined must be >= 1, icp_iterations >= 0");
  return absl::OkStatus();
}

ObjRecRansac::ObjRecRansac(std::shared_ptr<const ModelLibrary> library, ObjRecRansacOptions options)
    : library_(std::move(library)), options_(std::move(options)) {}

absl::StatusOr<double> ObjRecRansac::RawScore(const RecognitionScene& scene,
                                              int object_id,
                                              const Eigen::Isometry3d& pose) const {
  SP_RETURN_IF_ERROR(scene.Validate());
  const ModelLibrary::Object* o = library_->Find(object_id);
  if (o == nullptr)
    return absl::InvalidArgumentError(absl::StrCat("unknown object id ", object_id));
  const SceneView view(*scene.intrinsics, *scene.depth, *scene.explainable, nullptr,
                       options_.acceptance.match_tolerance_m);
  return view.Evaluate(o->test_points, o->test_points.size(), pose.cast<float>()).score();
}

int ObjRecRansac::SampleCount(size_t scene_points) const {
  (void)scene_points;  // the formula depends on the relative size only
  const double p_pair = options_.relative_object_size * 0.5;
  const double n = std::log(1.0 - options_.success_probability) / std::log(1.0 - p_pair);
  // n is +inf for a vanishing pair probability: clamp before converting.
  return CeilClamped(n, options_.min_samples, options_.max_samples);
}

absl::StatusOr<RecognitionResult> ObjRecRansac::Recognize(const RecognitionScene& scene,
                                                          const RecognitionRequest& req) const {
  const SteadyTime t0 = Now();
  SP_RETURN_IF_ERROR(options_.Validate());
  SP_RETURN_IF_ERROR(scene.Validate());
  if (req.threads < 1) return absl::InvalidArgumentError("recognition threads must be >= 1");
  SP_ASSIGN_OR_RETURN(const std::vector<const ModelLibrary::Object*> objects,
                      RequestedObjects(*library_, req));
  const SceneView view(*scene.intrinsics, *scene.depth, *scene.explainable, req.already_explained,
                       options_.acceptance.match_tolerance_m);
  // Scene points still to be explained (GB/GO rounds drop the explained ones).
  std::vector<Vec3f> P, N;
  UnexplainedPoints(scene, req, &P, &N);
  RecognitionResult result;
  if (P.size() < 10) return result;  // nothing left to explain is a result

  const float tol = static_cast<float>(options_.angle_tolerance_rad);
  // The quick test allows twice the penalty of the full one (40 points are a noisy sample).
  const EarlyRejection quick_bounds{options_.quick_min_score,
                                    2.0 * options_.acceptance.max_penalty_fraction, 0.0};
  const EarlyRejection full_bounds{options_.acceptance.min_score,
                                   options_.acceptance.max_penalty_fraction,
                                   options_.acceptance.min_visible_fraction};
  const int width = scene.depth->width;
  const int cap = req.whole_scene ? options_.whole_scene_max_hypotheses_per_sample
                                  : options_.max_hypotheses_per_sample;
  const SampleContext ctx{
      P, N, view, *library_, options_, quick_bounds, full_bounds, tol, width, cap,
  };
  std::vector<Hypothesis> survivors;
  for (const auto* obj : objects) {
    const int samples = SampleCount(P.size());
    int64_t tested = 0;
    SP_ASSIGN_OR_RETURN(std::vector<Hypothesis> mine,
                        SampleHypotheses(ctx, obj, samples, req, &tested));
    result.stats.samples += samples;
    result.stats.hypotheses += tested;
    result.stats.accepted += static_cast<int64_t>(mine.size());
    std::vector<Hypothesis> chosen = SelectForObject(std::move(mine), view, width, options_, req);
    for (auto& h : chosen) survivors.push_back(std::move(h));
  }
  // The conflict graph over all objects, on refined and re-accepted hypotheses only.
  std::vector<Hypothesis> final_set =
      req.keep_overlapping ? std::move(survivors)
                           : FilterConflicts(std::move(survivors), options_.max_overlap_fraction,
                                             std::numeric_limits<size_t>::max());

  for (const auto& h : final_set) {
    result.detections.push_back(
        view.Describe(h.object->id, h.object->name, h.object->test_points, h.pose));
  }
  std::stable_sort(result.detections.begin(), result.detections.end(),
                   [](const Detection& a, const Detection& b) { return a.score > b.score; });
  result.stats.ms = MsSince(t0);
  return result;
}

}  // namespace scenepose
