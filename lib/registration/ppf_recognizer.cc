#include "registration/ppf_recognizer.h"

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <unordered_map>

#include "absl/strings/str_cat.h"
#include "core/mix.h"
#include "core/scratch_budget.h"
#include "core/status_macros.h"
#include "core/timing.h"
#include "geometry/depth_normals.h"

namespace scenepose {
namespace {

/// Scene points bucketed in cubic cells of the partner radius: the partners of a point lie in
/// its 27 neighbouring cells.
class CellIndex {
 public:
  CellIndex(const std::vector<Vec3f>& pts, float cell) : inv_(1.0f / cell) {
    std::vector<std::pair<uint64_t, int>> keyed(pts.size());
    for (size_t i = 0; i < pts.size(); ++i)
      keyed[i] = {CellKey(CellOf(pts[i], inv_)), static_cast<int>(i)};
    std::sort(keyed.begin(), keyed.end());
    order_.resize(keyed.size());
    for (size_t i = 0; i < keyed.size(); ++i) {
      order_[i] = keyed[i].second;
      if (i == 0 || keyed[i].first != keyed[i - 1].first)
        ranges_[keyed[i].first] = {static_cast<int>(i), 0};
      ++ranges_[keyed[i].first].second;
    }
  }
  template <class F>
  void ForNeighbours(const Vec3f& p, F&& f) const {
    const Eigen::Vector3i c = CellOf(p, inv_);
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          auto it = ranges_.find(CellKey(c + Eigen::Vector3i(dx, dy, dz)));
          if (it == ranges_.end()) continue;
          for (int k = it->second.first; k < it->second.first + it->second.second; ++k)
            f(order_[k]);
        }
  }

 private:
  float inv_;
  std::vector<int> order_;
  std::unordered_map<uint64_t, std::pair<int, int>> ranges_;
};

struct VotedPose {
  Eigen::Matrix3f R;
  Vec3f t;
  int votes = 0;
  int order = 0;  // reference x peaks + rank: a deterministic tie-break
};

/// A cluster of poses (Drost Sec. 3.5): the first (heaviest) pose is its representative; the
/// members' rotations are averaged as sign-aligned quaternions, weighted by votes.
struct Cluster {
  Eigen::Matrix3f rep_R;
  Vec3f rep_t;
  Eigen::Quaternionf rep_q;
  Eigen::Vector4d q_sum = Eigen::Vector4d::Zero();
  Eigen::Vector3d t_sum = Eigen::Vector3d::Zero();
  double votes = 0.0;
  Eigen::Isometry3f Mean() const {
    Eigen::Isometry3f T = Eigen::Isometry3f::Identity();
    Eigen::Quaternionf q(static_cast<float>(q_sum[3]), static_cast<float>(q_sum[0]),
                         static_cast<float>(q_sum[1]), static_cast<float>(q_sum[2]));
    T.linear() = q.normalized().toRotationMatrix();
    T.translation() = (t_sum / votes).cast<float>();
    return T;
  }
};

/// Rotations within `min_trace` (1 + 2 cos(theta)) of each other: the trace of Ra^T Rb.
bool WithinTrace(const Eigen::Matrix3f& a, const Eigen::Matrix3f& b, float min_trace) {
  return a.cwiseProduct(b).sum() > min_trace;
}

std::vector<Cluster> ClusterPoses(std::vector<VotedPose> poses,
                                  float max_dist,
                                  float max_angle_rad) {
  std::sort(poses.begin(), poses.end(), [](const VotedPose& a, const VotedPose& b) {
    return a.votes != b.votes ? a.votes > b.votes : a.order < b.order;
  });
  const float min_trace = 1.0f + 2.0f * std::cos(max_angle_rad);
  const float inv = 1.0f / max_dist;
  std::vector<Cluster> clusters;
  std::unordered_map<uint64_t, std::vector<int>>
      grid;  // representative translation cell -> clusters
  for (const VotedPose& p : poses) {
    const Eigen::Vector3i c = CellOf(p.t, inv);
    int best = -1;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          auto it = grid.find(CellKey(c + Eigen::Vector3i(dx, dy, dz)));
          if (it == grid.end()) continue;
          for (int k : it->second) {
            if (best >= 0 && k > best) continue;  // the earliest (heaviest) matching cluster
            const Cluster& cl = clusters[k];
            if ((cl.rep_t - p.t).norm() <= max_dist && WithinTrace(cl.rep_R, p.R, min_trace))
              best = k;
          }
        }
    if (best < 0) {
      Cluster cl;
      cl.rep_R = p.R;
      cl.rep_t = p.t;
      cl.rep_q = Eigen::Quaternionf(p.R);
      best = static_cast<int>(clusters.size());
      clusters.push_back(cl);
      grid[CellKey(c)].push_back(best);
    }
    Cluster& cl = clusters[best];
    Eigen::Quaternionf q(p.R);
    if (q.dot(cl.rep_q) < 0) q.coeffs() = -q.coeffs();
    cl.q_sum += p.votes * q.coeffs().cast<double>();
    cl.t_sum += p.votes * p.t.cast<double>();
    cl.votes += p.votes;
  }
  std::stable_sort(clusters.begin(), clusters.end(),
                   [](const Cluster& a, const Cluster& b) { return a.votes > b.votes; });
  return clusters;
}

/// Per thread: the accumulator (model point x alpha bin) and the vote-once flags (quantised
/// feature -> 32 scene alpha bins), each with the list of entries to clear.
struct VoteScratch {
  std::vector<uint16_t>
      acc;  // a peak above 65,535 votes would need that many partner pairs x cells
  std::vector<uint32_t> flags;
  std::vector<int> touched, touched_flags;
  std::vector<int> cells;
  std::vector<std::pair<int, uint16_t>> lookups;
};

/// The cells a scene feature is looked up in (its own first).
void SpreadCells(const PpfQuantizer& q,
                 const PpfKey& key,
                 PpfSpreading spreading,
                 float margin,
                 std::vector<int>* out) {
  out->clear();
  int alt[4][3], n[4];
  for (int k = 0; k < 4; ++k) {
    alt[k][0] = key.bin[k];
    n[k] = 1;
    if (spreading == PpfSpreading::kTowardError) {
      if (key.frac[k] < margin) {
        alt[k][n[k]++] = key.bin[k] - 1;
      } else if (key.frac[k] >= 1.0f - margin) {
        alt[k][n[k]++] = key.bin[k] + 1;
      }
    } else if (spreading == PpfSpreading::kAll) {
      alt[k][n[k]++] = key.bin[k] - 1;
      alt[k][n[k]++] = key.bin[k] + 1;
    }
  }
  for (int a = 0; a < n[0]; ++a)
    for (int b = 0; b < n[1]; ++b)
      for (int c = 0; c < n[2]; ++c)
        for (int d = 0; d < n[3]; ++d) {
          const int cell = q.Cell(alt[0][a], alt[1][b], alt[2][c], alt[3][d]);
          if (cell >= 0) out->push_back(cell);
        }
}

struct ObjectRun {
  int64_t pairs = 0, poses = 0;
};

}  // namespace

absl::StatusOr<PpfSpreading> ParsePpfSpreading(const std::string& name) {
  if (name == "none") return PpfSpreading::kNone;
  if (name == "toward_error") return PpfSpreading::kTowardError;
  if (name == "all") return PpfSpreading::kAll;
  return absl::InvalidArgumentError(
      absl::StrCat("ppf spreading '", name, "': expected none, toward_error or all"));
}

std::string PpfSpreadingName(PpfSpreading s) {
  switch (s) {
    case PpfSpreading::kNone:
      return "none";
    case PpfSpreading::kTowardError:
      return "toward_error";
    case PpfSpreading::kAll:
      return "all";
  }
  return "toward_error";
}

absl::Status PpfOptions::Validate() const {
  SP_RETURN_IF_ERROR(acceptance.Validate());
  if (reference_stride < 1 || peaks_per_reference < 1 || min_votes < 1 || max_candidates < 1 ||
      max_clusters < 1 || icp_iterations < 0)
    return absl::InvalidArgumentError(
        "ppf: reference_stride, peaks_per_reference, min_votes, max_clusters and max_candidates "
        "must be >= 1, "
        "icp_iterations >= 0");
  if (!(cluster_distance_fraction > 0.0 && cluster_distance_fraction <= 1.0))
    return absl::InvalidArgumentError("ppf: cluster_distance_fraction must be in (0, 1]");
  if (!(cluster_angle_deg > 0.0 && cluster_angle_deg < 180.0))
    return absl::InvalidArgumentError("ppf: cluster_angle_deg must be in (0, 180)");
  if (!(scene_normal_radius_m > 0.0) || !(match_tolerance_m > 0.0))
    return absl::InvalidArgumentError(
        "ppf: scene_normal_radius_m and match_tolerance_m must be > 0");
  if (!(spread_margin > 0.0 && spread_margin <= 0.5))
    return absl::InvalidArgumentError("ppf: spread_margin must be in (0, 0.5]");
  if (!(max_overlap_fraction >= 0.0 && max_overlap_fraction <= 1.0))
    return absl::InvalidArgumentError("ppf: max_overlap_fraction must be in [0, 1]");
  return absl::OkStatus();
}

PpfRecognizer::PpfRecognizer(PpfLibrary library, PpfOptions options)
    : library_(std::move(library)), options_(std::move(options)) {}

namespace {

// Accumulator rows of 64 entries (>= angle_bins, the options' bound): an index is a shift,
// not a multiplication, in the innermost loop.
constexpr int kRowShift = 6;

// The lookups (feature cell, scene alpha) of reference r's partners, counted in `pairs`.
void GatherLookups(const PpfModel& model,
                   const CellIndex& grid,
                   const OrientedPoints& S,
                   const PpfOptions& o,
                   int r,
                   const Eigen::Matrix3f& Rs,
                   VoteScratch* scratch,
                   PpfKey* key_scratch,
                   int64_t* pairs_out) {
  const PpfQuantizer& q = model.quantizer();
  VoteScratch& w = *scratch;
  PpfKey& key = *key_scratch;
  int64_t& pairs = *pairs_out;
  const Vec3f& sr = S.points[r];
  const Vec3f& nr = S.normals[r];
  w.lookups.clear();
  grid.ForNeighbours(sr, [&](int j) {
    if (j == r || !q.Quantize(sr, nr, S.points[j], S.normals[j], &key)) return;
    ++pairs;
    const uint16_t alpha_s = AlphaOf(Rs * (S.points[j] - sr));
    const uint32_t bit = 1u << ((static_cast<uint32_t>(alpha_s) * 32u) >> 16);
    SpreadCells(q, key, o.spreading, static_cast<float>(o.spread_margin), &w.cells);
    for (int c : w.cells) {
      if (o.vote_once) {
        if (w.flags[c] & bit) continue;
        if (w.flags[c] == 0) w.touched_flags.push_back(c);
        w.flags[c] |= bit;
      }
      if (model.begin(c) != model.end(c)) w.lookups.push_back({c, alpha_s});
    }
  });
}

// Votes through the lookups into the accumulator; returns the entries it touched first.
size_t CastVotes(const PpfModel& model, VoteScratch* scratch, int64_t* votes_out) {
  VoteScratch& w = *scratch;
  int64_t& votes = *votes_out;
  const int n_alpha = model.options().angle_bins;
  size_t touched = 0;
  constexpr size_t kAhead = 8;
  const size_t nl = w.lookups.size();
  for (size_t l = 0; l < std::min(nl, 2 * kAhead); ++l)
    __builtin_prefetch(model.begin(w.lookups[l].first));
  for (size_t l = 0; l < nl; ++l) {
    if (l + 2 * kAhead < nl) __builtin_prefetch(model.begin(w.lookups[l + 2 * kAhead].first));
    const int c = w.lookups[l].first;
    const uint16_t alpha_s = w.lookups[l].second;
    votes += model.end(c) - model.begin(c);
    for (const PpfEntry* e = model.begin(c); e != model.end(c); ++e) {
      const uint16_t diff = static_cast<uint16_t>(e->alpha - alpha_s);
      const int idx = (e->reference << kRowShift) |
                      static_cast<int>((static_cast<uint32_t>(diff) * n_alpha) >> 16);
      const uint16_t before = w.acc[idx];
      // Without a branch: a first vote's index is kept (half of the votes are first
      // ones, and a mispredicted branch per vote cost more than the vote).
      w.touched[touched] = idx;
      touched += before == 0;
      w.acc[idx] = static_cast<uint16_t>(before + (before != 0xffff));  // saturating
    }
  }
  return touched;
}

// The reference's highest peaks (ties: lower index first), then clears what it touched.
int TakePeaks(
    const PpfOptions& o, size_t touched, VoteScratch* scratch, int* best, int* best_votes) {
  VoteScratch& w = *scratch;
  int nb = 0;
  const int want = std::min(o.peaks_per_reference, 8);
  for (size_t t = 0; t < touched; ++t) {
    const int idx = w.touched[t];
    const int v = static_cast<int>(w.acc[idx]);
    if (v < o.min_votes || (nb == want && v < best_votes[want - 1])) continue;
    int pos = nb;
    while (pos > 0 &&
           (best_votes[pos - 1] < v || (best_votes[pos - 1] == v && best[pos - 1] > idx)))
      --pos;
    if (pos >= want) continue;
    for (int m = std::min(nb, want - 1); m > pos; --m)
      best[m] = best[m - 1], best_votes[m] = best_votes[m - 1];
    best[pos] = idx, best_votes[pos] = v;
    nb = std::min(nb + 1, want);
  }
  for (size_t t = 0; t < touched; ++t) w.acc[w.touched[t]] = 0;
  for (int c : w.touched_flags) w.flags[c] = 0;
  w.touched_flags.clear();
  return nb;
}

// The poses of the peaks of reference k, at scene point sr with rotation Rs to the x axis.
void PeakPoses(const PpfModel& model,
               const Vec3f& sr,
               const Eigen::Matrix3f& Rs,
               size_t k,
               const int* best,
               const int* best_votes,
               int nb,
               std::vector<VotedPose>* found) {
  const int n_alpha = model.options().angle_bins;
  for (int p = 0; p < nb; ++p) {
    const int m = best[p] >> kRowShift, bin = best[p] & ((1 << kRowShift) - 1);
    const float alpha = (bin + 0.5f) * static_cast<float>(2.0 * M_PI) / n_alpha;
    // T = T_{s->g}^-1 R_x(alpha) T_{m->g} (Drost Eq. 2).
    VotedPose vp;
    vp.R = Rs.transpose() * Eigen::AngleAxisf(alpha, Vec3f::UnitX()).toRotationMatrix() *
           model.to_x()[m];
    vp.t = sr - vp.R * model.points().points[m];
    vp.votes = best_votes[p];
    vp.order = static_cast<int>(k) * 8 + p;
    found->push_back(vp);
  }
}

/// Votes of every reference point of `S` for `model` (Drost Sec. 3.3-3.4), the peaks of each
/// reference's accumulator as poses.
absl::StatusOr<std::vector<VotedPose>> Vote(const PpfModel& model,
                                            const OrientedPoints& S,
                                            const PpfOptions& o,
                                            const RecognitionRequest& req,
                                            ObjectRun* run) {
  const PpfQuantizer& q = model.quantizer();
  const int n_model = static_cast<int>(model.points().size());
  const CellIndex grid(S.points, q.max_distance_m());
  const int offset =
      static_cast<int>(SplitMix(req.seed ^ (static_cast<uint64_t>(model.object_id()) << 20)) %
                       static_cast<uint64_t>(o.reference_stride));
  std::vector<int> refs;
  for (int r = offset; r < static_cast<int>(S.size()); r += o.reference_stride) refs.push_back(r);
  std::vector<std::vector<VotedPose>> found(refs.size());
  std::atomic<bool> stop{false};
  int64_t pairs = 0, votes = 0, lookups = 0;
#pragma omp parallel num_threads(req.threads) reduction(+ : pairs, votes, lookups)
  {
    VoteScratch w;
    w.acc.assign(static_cast<size_t>(n_model) << kRowShift, 0);
    if (o.vote_once) w.flags.assign(q.cells(), 0);
    w.touched.assign(w.acc.size() + 1, 0);
    PpfKey key;
#pragma omp for schedule(dynamic, 8)
    for (size_t k = 0; k < refs.size(); ++k) {
      if (req.cancelled && (k & 31) == 0 && req.cancelled())
        stop.store(true, std::memory_order_relaxed);
      if (stop.load(std::memory_order_relaxed)) continue;
      const int r = refs[k];
      const Vec3f& sr = S.points[r];
      const Vec3f& nr = S.normals[r];
      const Eigen::Matrix3f Rs = RotationToX(nr);
      // Gather the lookups first (feature cell, scene alpha), then vote through them with the
      // table entries of later lookups prefetched: the cells are scattered over the table, and
      // waiting for each cell's memory was most of the voting time.
      GatherLookups(model, grid, S, o, r, Rs, &w, &key, &pairs);
      const size_t touched = CastVotes(model, &w, &votes);
      lookups += static_cast<int64_t>(w.lookups.size());
      // The reference's highest peaks (ties: lower index first), then clear what it touched.
      int best[8], best_votes[8];
      const int nb = TakePeaks(o, touched, &w, best, best_votes);
      PeakPoses(model, sr, Rs, k, best, best_votes, nb, &found[k]);
    }
  }
  if (stop.load()) return absl::CancelledError("stopped while voting");
  std::vector<VotedPose> poses;
  for (auto& f : found)
    for (auto& p : f) poses.push_back(p);
  run->pairs += pairs;
  run->poses += static_cast<int64_t>(poses.size());
  return poses;
}

/// Shared matched pixels of two sorted lists.
size_t Shared(const std::vector<int>& a, const std::vector<int>& b) {
  size_t n = 0;
  for (auto i = a.begin(), j = b.begin(); i != a.end() && j != b.end();) {
    if (*i < *j) {
      ++i;
    } else if (*j < *i) {
      ++j;
    } else {
      ++n, ++i, ++j;
    }
  }
  return n;
}

// The library entries of the requested objects (all of them when none is named), in order.
absl::StatusOr<std::vector<const PpfLibraryEntry*>> RequestedObjects(
    const PpfLibrary& library, const RecognitionRequest& req) {
  std::vector<const PpfLibraryEntry*> objects;
  std::vector<int> ids;
  if (req.object_ids.empty()) {
    for (const auto& [id, e] : library) ids.push_back(id);
  } else {
    ids = req.object_ids;
  }
  for (int id : ids) {
    auto it = library.find(id);
    if (it == library.end())
      return absl::InvalidArgumentError(absl::StrCat("unknown object id ", id));
    objects.push_back(&it->second);
  }
  return objects;
}

// The normal sampling stride: two samples along the smallest model step at the median depth.
int SampleStride(const std::vector<const PpfLibraryEntry*>& objects,
                 const Intrinsics& K,
                 const DepthImage& depth,
                 float median_z) {
  double min_step = 1e9;
  for (const auto* e : objects) min_step = std::min(min_step, e->model->step_m());
  // A median depth near zero (a corrupt frame) would ask for a stride beyond int: clamp it to
  // the image, which still samples one point.
  const double stride = std::floor(0.5 * min_step * std::min(K.fx, K.fy) / median_z);
  return stride >= 1.0
             ? static_cast<int>(std::min<double>(stride, std::max(depth.width, depth.height)))
             : 1;
}

// Refines each cluster's mean pose, then describes and evaluates it from the camera's view.
void RefineClusters(const std::vector<Cluster>& clusters,
                    const PpfLibraryEntry& entry,
                    const SceneView& view,
                    const PpfOptions& o,
                    int threads,
                    std::vector<Detection>* dets_out,
                    std::vector<PoseEvaluation>* evals_out) {
  const PpfModel& model = *entry.model;
  std::vector<Detection>& dets = *dets_out;
  std::vector<PoseEvaluation>& evals = *evals_out;
  dets.resize(clusters.size());
  evals.resize(clusters.size());
#pragma omp parallel for num_threads(threads) schedule(dynamic, 1)
  for (size_t c = 0; c < clusters.size(); ++c) {
    const Eigen::Isometry3f T =
        view.Refine(model.refine_points(), clusters[c].Mean(), o.icp_iterations);
    dets[c] = view.Describe(model.object_id(), entry.name, model.refine_points(), T);
    evals[c] = view.Evaluate(model.refine_points(), model.refine_points().size(), T);
    dets[c].inliers = static_cast<int>(clusters[c].votes);
    std::sort(dets[c].pixels.begin(), dets[c].pixels.end());
  }
}

// One candidate per refined pose (heavier first), at most max_candidates of them.
std::vector<Detection> DistinctCandidates(std::vector<Detection>* dets_in,
                                          const std::vector<PoseEvaluation>& evals,
                                          const PpfLibraryEntry& entry,
                                          const PpfOptions& o,
                                          const RecognitionRequest& req) {
  const PpfModel& model = *entry.model;
  std::vector<Detection>& dets = *dets_in;
  std::vector<Detection> kept;
  const Vec3f centre = model.refine_points().points.empty() ? Vec3f::Zero() : [&] {
    Vec3f s = Vec3f::Zero();
    for (const auto& p : model.refine_points().points) s += p;
    return Vec3f(s / static_cast<float>(model.refine_points().size()));
  }();
  constexpr float kMinTrace10 = 1.0f + 2.0f * 0.98480775f;
  for (size_t c = 0; c < dets.size(); ++c) {
    if (static_cast<int>(kept.size()) >= o.max_candidates) break;
    Detection& d = dets[c];
    if (d.pixels.empty()) continue;
    if (!req.keep_overlapping && !evals[c].Accepted(o.acceptance)) continue;
    bool dup = false;
    for (const Detection& k : kept) {
      const Eigen::Isometry3f a = d.pose.cast<float>(), b = k.pose.cast<float>();
      if ((a.translation() - b.translation()).norm() <= 0.01f &&
          WithinTrace(a.linear(), b.linear(), kMinTrace10)) {
        dup = true;
      } else if (entry.symmetric && (a * centre - b * centre).norm() <= 0.01f) {
        const size_t s = Shared(d.pixels, k.pixels);
        dup = s >= 0.8 * d.pixels.size() && s >= 0.8 * k.pixels.size();
      }
      if (dup) break;
    }
    if (!dup) kept.push_back(std::move(d));
  }
  return kept;
}

// One object: vote, cluster, refine the heaviest clusters, keep the distinct candidates.
absl::StatusOr<std::vector<Detection>> RecognizeObject(const PpfLibraryEntry& entry,
                                                       const DepthNormalsResult& samples,
                                                       const SceneView& view,
                                                       const PpfOptions& o,
                                                       const RecognitionRequest& req,
                                                       ObjectRun* run) {
  const PpfModel& model = *entry.model;
  SP_ASSIGN_OR_RETURN(OrientedPoints S,
                      SamplePpfPoints(samples.points, model.step_m(), model.options()));
  if (S.size() < 2) return std::vector<Detection>{};
  SP_ASSIGN_OR_RETURN(std::vector<VotedPose> poses, Vote(model, S, o, req, run));
  std::vector<Cluster> clusters = ClusterPoses(
      std::move(poses), static_cast<float>(o.cluster_distance_fraction * model.diameter_m()),
      static_cast<float>(o.cluster_angle_deg * M_PI / 180.0));
  if (static_cast<int>(clusters.size()) > o.max_clusters) clusters.resize(o.max_clusters);
  // The heaviest clusters are refined and re-scored from the camera's view (Vidal's
  // view-dependent re-scoring: the share of the model points facing the camera that the
  // measured surface supports, the acceptance test's score, which is the raw score). They
  // go on in the order of their votes: ranked by the re-score instead, lmo_frame3's glue
  // bottle (12th by votes, re-score 0.77) fell behind fits to flat clutter (0.9-1.0), and
  // verification, which decides, measures that support itself.
  std::vector<Detection> dets;
  std::vector<PoseEvaluation> evals;
  RefineClusters(clusters, entry, view, o, req.threads, &dets, &evals);
  return DistinctCandidates(&dets, evals, entry, o, req);
}

// Without verification: of candidates that claim the same pixels, the better voted one.
std::vector<Detection> NonOverlapping(std::vector<Detection> all, const PpfOptions& o) {
  std::vector<Detection> chosen;
  for (auto& d : all) {
    bool conflict = false;
    for (const Detection& k : chosen)
      if (Shared(d.pixels, k.pixels) >
          o.max_overlap_fraction * std::min(d.pixels.size(), k.pixels.size())) {
        conflict = true;
        break;
      }
    if (!conflict) chosen.push_back(std::move(d));
  }
  return chosen;
}

}  // namespace

absl::StatusOr<double> PpfRecognizer::RawScore(const RecognitionScene& scene,
                                               int object_id,
                                               const Eigen::Isometry3d& pose) const {
  SP_RETURN_IF_ERROR(scene.Validate());
  auto it = library_.find(object_id);
  if (it == library_.end())
    return absl::InvalidArgumentError(absl::StrCat("unknown object id ", object_id));
  const OrientedPoints& pts = it->second.model->refine_points();
  const SceneView view(*scene.intrinsics, *scene.depth, *scene.explainable, nullptr,
                       options_.match_tolerance_m);
  return view.Evaluate(pts, pts.size(), pose.cast<float>()).score();
}

absl::StatusOr<RecognitionResult> PpfRecognizer::Recognize(const RecognitionScene& scene,
                                                           const RecognitionRequest& req) const {
  const SteadyTime t0 = Now();
  SP_RETURN_IF_ERROR(options_.Validate());
  SP_RETURN_IF_ERROR(scene.Validate());
  if (req.threads < 1) return absl::InvalidArgumentError("recognition threads must be >= 1");
  SP_ASSIGN_OR_RETURN(const std::vector<const PpfLibraryEntry*> objects,
                      RequestedObjects(library_, req));
  RecognitionResult result;
  if (objects.empty()) return result;
  const PpfOptions& o = options_;
  const DepthImage& depth = *scene.depth;
  const Intrinsics& K = *scene.intrinsics;

  // The pixels still to explain, and the sampling of their normals: every pixel, or a stride
  // that still puts about two samples along the smallest model step at the median depth.
  std::vector<uint8_t> mask(depth.size(), 0);
  std::vector<float> zs;
  for (size_t i = 0; i < mask.size(); ++i) {
    if (!(*scene.explainable)[i] || !(depth.data[i] > 0.0f)) continue;
    if (req.already_explained != nullptr && (*req.already_explained)[i]) continue;
    mask[i] = 1;
    if ((i & 15) == 0) zs.push_back(depth.data[i]);
  }
  if (zs.empty()) return result;  // nothing to explain is a result
  std::nth_element(zs.begin(), zs.begin() + zs.size() / 2, zs.end());
  size_t largest_table = 0;
  for (const auto* e : objects) {
    largest_table =
        std::max(largest_table, e->model->points().size() * e->model->options().angle_bins * 4 +
                                    e->model->quantizer().cells() * 4u);
  }
  DepthNormalOptions dn;
  dn.radius_m = o.scene_normal_radius_m;
  dn.threads = req.threads;
  dn.stride_px = SampleStride(objects, K, depth, zs[zs.size() / 2]);
  const size_t centres = static_cast<size_t>(std::count(mask.begin(), mask.end(), 1));
  const size_t est = centres / (dn.stride_px * dn.stride_px) * 2 * (sizeof(Vec3f) * 2 + 8) +
                     static_cast<size_t>(req.threads) * largest_table;
  if (req.scratch != nullptr)
    SP_RETURN_IF_ERROR(req.scratch->Reserve("ppf scene sampling and vote tables", est));
  struct Release {
    ScratchBudget* b;
    size_t n;
    ~Release() {
      if (b != nullptr) b->Release(n);
    }
  } release{req.scratch, est};
  SP_ASSIGN_OR_RETURN(DepthNormalsResult samples, DepthNormals(depth, K, mask, dn));

  const SceneView view(K, depth, *scene.explainable, req.already_explained, o.match_tolerance_m);
  std::vector<Detection> all;
  ObjectRun run;
  for (const PpfLibraryEntry* e : objects) {
    SP_ASSIGN_OR_RETURN(std::vector<Detection> kept,
                        RecognizeObject(*e, samples, view, o, req, &run));
    for (auto& d : kept) all.push_back(std::move(d));
  }
  std::stable_sort(all.begin(), all.end(),
                   [](const Detection& a, const Detection& b) { return a.score > b.score; });
  if (!req.keep_overlapping) all = NonOverlapping(std::move(all), o);
  result.detections = std::move(all);
  result.stats.samples = run.pairs;
  result.stats.hypotheses = run.poses;
  result.stats.accepted = static_cast<int64_t>(result.detections.size());
  result.stats.ms = MsSince(t0);
  return result;
}

}  // namespace scenepose
