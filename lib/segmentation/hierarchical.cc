#include "segmentation/hierarchical.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <opencv2/features2d.hpp>
#include <opencv2/flann.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <unordered_map>

#include "absl/strings/str_cat.h"
#include "core/mix.h"
#include "core/status_macros.h"
#include "core/timing.h"
#include "features/cshot.h"
#include "features/fpfh.h"
#include "pooling/lab_pooling.h"
#include "segmentation/midlevel.h"

namespace scenepose {
namespace fs = std::filesystem;

absl::Status HierarchicalOptions::Validate() const {
  auto bad = [](const std::string& what) {
    return absl::InvalidArgumentError("hierarchical: " + what);
  };
  if (!(voxel_m > 0) || !(normal_radius_m > 0) || !(cshot_radius_m > 0) || !(fpfh_radius_m > 0)) {
    return bad("voxel_m and the radii must be > 0");
  }
  if (codewords < 1 || codebook_samples < codewords)
    return bad("codewords >= 1 and codebook_samples >= codewords");
  if (soft_knn < 1 || soft_knn > codewords) return bad("soft_knn must be in [1, codewords]");
  if (!(beta < 0)) return bad("beta of Eq. 1 must be < 0");
  if (lab_levels < 1 || lab_levels > kMaxLabLevels) return bad("lab_levels must be in [1, 8]");
  if (sift_seeds < 1 || fpfh_seeds < 1 || seed_samples < std::max(sift_seeds, fpfh_seeds)) {
    return bad("sift_seeds, fpfh_seeds >= 1 and seed_samples >= both");
  }
  if (sift_sigmas.empty()) return bad("sift_sigmas needs at least one detector");
  for (double s : sift_sigmas)
    if (!(s > 0)) return bad("sift_sigmas must be > 0");
  if (sift_max_keypoints < 1 || seed_trees < 1 || seed_checks < 1)
    return bad("sift_max_keypoints, seed_trees, seed_checks >= 1");
  SP_RETURN_IF_ERROR(supervoxels.Validate());
  if (foreground_orders < 1 || foreground_orders > 5)
    return bad("foreground_orders must be in [1, 5]");
  if (object_orders < 2 || object_orders > 6) return bad("object_orders must be in [2, 6]");
  if (regions_per_order < 1 || max_regions_per_order < 1)
    return bad("regions_per_order, max_regions_per_order >= 1");
  if (!use_lab && !use_sift && !use_fpfh)
    return bad("the object stage needs at least one pooling domain");
  return svm.Validate();
}

PoolingLayout HierarchicalModel::layout() const {
  PoolingLayout l;
  l.codes = color.size() + shape.size();
  l.lab_regions = LabRegionCount(options.lab_levels);
  l.sift_regions = sift_seeds.size();
  l.fpfh_regions = fpfh_seeds.size();
  return l;
}

absl::Status HierarchicalModel::Validate() const {
  SP_RETURN_IF_ERROR(options.Validate());
  const PoolingLayout l = layout();
  if (color.size() == 0 || shape.size() == 0 || sift_seeds.size() == 0 || fpfh_seeds.size() == 0) {
    return absl::FailedPreconditionError("hierarchical: codebooks and seeds must not be empty");
  }
  if (color.dim() != CshotDescriptors::kColorDim || shape.dim() != CshotDescriptors::kShapeDim ||
      sift_seeds.dim() != 128 || fpfh_seeds.dim() != FpfhDescriptors::kDim) {
    return absl::InvalidArgumentError(
        "hierarchical: codebook or seed dimensions do not match CSHOT / SIFT / FPFH");
  }
  if (static_cast<int>(objects.size()) != options.object_orders - 1) {
    return absl::InvalidArgumentError(absl::StrCat(
        "hierarchical: ", objects.size(), " object SVMs for orders 2..", options.object_orders));
  }
  for (const auto& svm : objects)
    if (svm.dim() != l.dim())
      return absl::InvalidArgumentError("hierarchical: an object SVM has the wrong dimension");
  if (environments.empty())
    return absl::InvalidArgumentError(
        "hierarchical: no environment (train with background frames)");
  for (const auto& e : environments) {
    if (static_cast<int>(e.foreground.size()) != options.foreground_orders) {
      return absl::InvalidArgumentError("hierarchical: environment " + e.name +
                                        " lacks a foreground SVM per order");
    }
    for (const auto& svm : e.foreground)
      if (svm.dim() != l.lab_dim())
        return absl::InvalidArgumentError("hierarchical: a foreground SVM has the wrong dimension");
    if (static_cast<int>(e.lab_histogram.size()) != l.lab_regions) {
      return absl::InvalidArgumentError("hierarchical: environment " + e.name +
                                        " has a LAB histogram of the wrong size");
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<int> HierarchicalModel::ChooseEnvironment(const std::string& name,
                                                         const std::vector<float>& h) const {
  if (!name.empty()) {
    for (size_t e = 0; e < environments.size(); ++e)
      if (environments[e].name == name) return static_cast<int>(e);
    std::string known;
    for (const auto& e : environments) absl::StrAppend(&known, known.empty() ? "" : ", ", e.name);
    return absl::NotFoundError("unknown environment '" + name + "'; the bundle has " + known);
  }
  int best = 0;
  double best_overlap = -1;
  for (size_t e = 0; e < environments.size(); ++e) {
    double overlap = 0;
    const auto& eh = environments[e].lab_histogram;
    for (size_t i = 0; i < eh.size() && i < h.size(); ++i) overlap += std::min(eh[i], h[i]);
    if (overlap > best_overlap) {
      best_overlap = overlap;
      best = static_cast<int>(e);
    }
  }
  return best;
}

void SoftAssign(
    const Codebook& cb, const float* row, int knn, double beta, int offset, SparseFeature* out) {
  const int k = cb.size(), dim = cb.dim();
  if (k == 0) return;
  std::vector<std::pair<float, int>> d(k);
  const float* c = cb.centers().data();
  for (int j = 0; j < k; ++j) {
    double s = 0;
    for (int t = 0; t < dim; ++t) {
      const double e = double(row[t]) - c[size_t(j) * dim + t];
      s += e * e;
    }
    d[j] = {static_cast<float>(std::sqrt(s)), j};
  }
  const int n = std::min(knn, k);
  std::partial_sort(d.begin(), d.begin() + n, d.end());
  // exp(beta d_j) / sum_k exp(beta d_k): shifted by the nearest distance (same ratios, no
  // underflow).
  double sum = 0;
  std::vector<double> w(n);
  for (int j = 0; j < n; ++j) sum += (w[j] = std::exp(beta * (double(d[j].first) - d[0].first)));
  const size_t first = out->size();
  for (int j = 0; j < n; ++j)
    out->emplace_back(offset + d[j].second, static_cast<float>(w[j] / sum));
  std::sort(out->begin() + first, out->end());
}

namespace {

// Nearest seed of each valid row (-1 for invalid rows), by a kd-tree forest (OpenCV FLANN),
// built per call: the seeds are few and the index is not shared between threads.
std::vector<int> NearestSeeds(const Codebook& seeds,
                              const float* rows,
                              int n,
                              const std::vector<uint8_t>& valid,
                              int trees,
                              int checks) {
  std::vector<int> out(n, -1);
  if (n == 0 || seeds.size() == 0) return out;
  cv::Mat centers(seeds.size(), seeds.dim(), CV_32F, const_cast<float*>(seeds.centers().data()));
  std::vector<int> idx;
  for (int i = 0; i < n; ++i)
    if (valid[i]) idx.push_back(i);
  if (idx.empty()) return out;
  cv::Mat q(static_cast<int>(idx.size()), seeds.dim(), CV_32F);
  for (size_t r = 0; r < idx.size(); ++r)
    std::copy_n(rows + size_t(idx[r]) * seeds.dim(), seeds.dim(), q.ptr<float>(int(r)));
  cv::Mat nn, dist;
  cv::flann::Index index(centers, cv::flann::KDTreeIndexParams(trees));
  index.knnSearch(q, nn, dist, 1, cv::flann::SearchParams(checks));
  for (size_t r = 0; r < idx.size(); ++r) out[idx[r]] = nn.at<int>(int(r), 0);
  return out;
}

struct SiftKeypoints {
  std::vector<int32_t> pixel;      // linear pixel
  std::vector<float> descriptors;  // n x 128
};

// Several SIFT detectors (one per sigma), no contrast and no edge threshold (ICRA'16 Sec. VI).
SiftKeypoints DetectSift(const ColorImage& color,
                         const std::vector<uint8_t>& mask,
                         const HierarchicalOptions& o) {
  SiftKeypoints out;
  cv::Mat rgb(color.height, color.width, CV_8UC3, const_cast<Rgb8*>(color.data.data()));
  cv::Mat grey;
  cv::cvtColor(rgb, grey, cv::COLOR_RGB2GRAY);
  cv::Mat m;
  if (!mask.empty()) {
    m = cv::Mat(color.height, color.width, CV_8U);
    for (size_t i = 0; i < mask.size(); ++i) m.data[i] = mask[i] ? 255 : 0;
  }
  for (double sigma : o.sift_sigmas) {
    auto sift = cv::SIFT::create(o.sift_max_keypoints, 3, /*contrastThreshold=*/0.0,
                                 /*edgeThreshold=*/1e9, sigma);
    std::vector<cv::KeyPoint> kp;
    cv::Mat desc;
    sift->detectAndCompute(grey, m, kp, desc);
    for (size_t i = 0; i < kp.size() && int(i) < desc.rows; ++i) {
      const int u = static_cast<int>(std::lround(kp[i].pt.x)),
                v = static_cast<int>(std::lround(kp[i].pt.y));
      if (u < 0 || v < 0 || u >= color.width || v >= color.height) continue;
      out.pixel.push_back(v * color.width + u);
      const float* d = desc.ptr<float>(static_cast<int>(i));
      double n2 = 0;
      for (int t = 0; t < 128; ++t) n2 += double(d[t]) * d[t];
      const float inv = n2 > 0 ? static_cast<float>(1.0 / std::sqrt(n2)) : 0.0f;
      for (int t = 0; t < 128; ++t) out.descriptors.push_back(d[t] * inv);
    }
  }
  return out;
}

// Sparse (region * codes + code) -> value entries of one supervoxel, into sorted blocks.
PooledFeature ToBlocks(std::vector<std::pair<int64_t, float>>& entries, int codes) {
  std::sort(entries.begin(), entries.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  PooledFeature f;
  for (size_t i = 0; i < entries.size();) {
    const int64_t key = entries[i].first;
    float v = 0;
    for (; i < entries.size() && entries[i].first == key; ++i) v += entries[i].second;
    const int32_t region = static_cast<int32_t>(key / codes);
    if (f.empty() || f.back().region != region) f.push_back({region, {}, 0.0});
    f.back().codes.emplace_back(static_cast<int32_t>(key % codes), v);
  }
  for (auto& b : f) {
    double n2 = 0;
    for (const auto& [c, v] : b.codes) n2 += double(v) * v;
    b.norm = std::sqrt(n2);
  }
  return f;
}

// The points of `d` with a valid CSHOT and z > 0 into s->cloud and s->pixel; returns their ids.
std::vector<int> KeepDescribed(const MidlevelDescriptors& d,
                               const Intrinsics& k,
                               HierarchicalScene* s) {
  std::vector<int> keep;
  for (int i = 0; i < d.cshot.count; ++i)
    if (d.cshot.valid[i] && d.cloud.points[i].z() > 0) keep.push_back(i);
  s->cloud.points.reserve(keep.size());
  for (int i : keep) {
    s->cloud.points.push_back(d.cloud.points[i]);
    s->cloud.normals.push_back(d.cloud.normals[i]);
    s->cloud.colors.push_back(d.cloud.colors[i]);
    const Vec3f& p = d.cloud.points[i];
    const int u =
        std::clamp(static_cast<int>(std::lround(k.fx * p.x() / p.z() + k.cx)), 0, k.width - 1);
    const int v =
        std::clamp(static_cast<int>(std::lround(k.fy * p.y() / p.z() + k.cy)), 0, k.height - 1);
    s->pixel.push_back(v * k.width + u);
  }
  return keep;
}

// Eq. 1 per kept point: its colour responses, then its shape ones (offset by the colour codes).
std::vector<SparseFeature> SoftCodes(const MidlevelDescriptors& d,
                                     const std::vector<int>& keep,
                                     const HierarchicalModel& model,
                                     int threads) {
  const HierarchicalOptions& o = model.options;
  const int n = static_cast<int>(keep.size());
  const int kc = model.color.size();
  std::vector<SparseFeature> x(n);
#pragma omp parallel for num_threads(threads) schedule(dynamic, 64)
  for (int i = 0; i < n; ++i) {
    x[i].reserve(2 * o.soft_knn);
    SoftAssign(model.color, &d.cshot.color[size_t(keep[i]) * CshotDescriptors::kColorDim],
               o.soft_knn, o.beta, 0, &x[i]);
    SoftAssign(model.shape, &d.cshot.shape[size_t(keep[i]) * CshotDescriptors::kShapeDim],
               o.soft_knn, o.beta, kc, &x[i]);
  }
  return x;
}

// Each point's LAB pooling region at every level, and the normalised s->lab_histogram.
std::vector<std::vector<int32_t>> LabIndicators(const HierarchicalOptions& o,
                                                const PoolingLayout& layout,
                                                int n,
                                                HierarchicalScene* s) {
  std::vector<std::vector<int32_t>> regions(n);
  s->lab_histogram.assign(layout.lab_regions, 0.0f);
  std::vector<int> lab(o.lab_levels);
  for (int i = 0; i < n; ++i) {
    LabRegions(RgbToLab(s->cloud.colors[i]), o.lab_levels, lab.data());
    for (int r : lab) {
      regions[i].push_back(r);
      s->lab_histogram[r] += 1.0f;
    }
  }
  const float total = std::accumulate(s->lab_histogram.begin(), s->lab_histogram.end(), 0.0f);
  if (total > 0)
    for (float& h : s->lab_histogram) h /= total;
  return regions;
}

// Adds each SIFT keypoint's nearest seed to the point projected nearest it (within 2 px).
void AddSiftIndicators(const Frame& frame,
                       const std::vector<uint8_t>& mask,
                       const HierarchicalModel& model,
                       const PoolingLayout& layout,
                       const HierarchicalScene& s,
                       std::vector<std::vector<int32_t>>* regions) {
  const HierarchicalOptions& o = model.options;
  const Intrinsics& k = frame.intrinsics;
  const int n = static_cast<int>(regions->size());
  // Which point a keypoint lands on: the point projected nearest its pixel (within 2 px).
  std::vector<int32_t> at(size_t(k.width) * k.height, -1);
  for (int i = 0; i < n; ++i) at[s.pixel[i]] = i;
  const SiftKeypoints kp = DetectSift(frame.color, mask, o);
  const int nk = static_cast<int>(kp.pixel.size());
  std::vector<uint8_t> valid(nk, 1);
  const std::vector<int> sseed =
      NearestSeeds(model.sift_seeds, kp.descriptors.data(), nk, valid, o.seed_trees, o.seed_checks);
  for (int j = 0; j < nk; ++j) {
    const int u0 = kp.pixel[j] % k.width, v0 = kp.pixel[j] / k.width;
    int best = -1, best_d = 1 << 30;
    for (int dv = -2; dv <= 2; ++dv)
      for (int du = -2; du <= 2; ++du) {
        const int u = u0 + du, v = v0 + dv;
        if (u < 0 || v < 0 || u >= k.width || v >= k.height) continue;
        const int32_t p = at[size_t(v) * k.width + u];
        if (p >= 0 && du * du + dv * dv < best_d) {
          best = p;
          best_d = du * du + dv * dv;
        }
      }
    if (best >= 0 && sseed[j] >= 0) (*regions)[best].push_back(layout.lab_regions + sseed[j]);
  }
}

// The object stage's indicators: each point's nearest FPFH seed, then the SIFT keypoints.
absl::Status AddFpfhSiftIndicators(const Frame& frame,
                                   const std::vector<uint8_t>& mask,
                                   const HierarchicalModel& model,
                                   const PoolingLayout& layout,
                                   int threads,
                                   const HierarchicalScene& s,
                                   std::vector<std::vector<int32_t>>* regions) {
  const HierarchicalOptions& o = model.options;
  const int n = static_cast<int>(regions->size());
  SP_ASSIGN_OR_RETURN(FpfhDescriptors fpfh,
                      ComputeFpfh(s.cloud, FpfhOptions{o.fpfh_radius_m, threads}));
  const std::vector<int> seed =
      NearestSeeds(model.fpfh_seeds, fpfh.rows.data(), n, fpfh.valid, o.seed_trees, o.seed_checks);
  for (int i = 0; i < n; ++i)
    if (seed[i] >= 0) (*regions)[i].push_back(layout.lab_regions + layout.sift_regions + seed[i]);
  if (!frame.color.empty()) AddSiftIndicators(frame, mask, model, layout, s, regions);
  return absl::OkStatus();
}

// Sum-pooling per supervoxel (Eq. 3 before the normalisation; Eq. 5's parts) into s->pooled.
void PoolSupervoxels(const std::vector<std::vector<int32_t>>& regions,
                     const std::vector<SparseFeature>& x,
                     int codes,
                     int threads,
                     HierarchicalScene* s) {
  const int n = static_cast<int>(regions.size());
  std::vector<std::vector<std::pair<int64_t, float>>> entries(s->supervoxels.count);
  for (int i = 0; i < n; ++i) {
    const int sv = s->supervoxels.label[i];
    if (sv < 0) continue;
    for (int32_t r : regions[i])
      for (const auto& [c, v] : x[i]) entries[sv].emplace_back(int64_t(r) * codes + c, v);
  }
  s->pooled.resize(s->supervoxels.count);
#pragma omp parallel for num_threads(threads) schedule(dynamic, 8)
  for (int sv = 0; sv < s->supervoxels.count; ++sv) {
    s->pooled[sv] = ToBlocks(entries[sv], codes);
    std::vector<std::pair<int64_t, float>>().swap(entries[sv]);
  }
}

}  // namespace

absl::StatusOr<HierarchicalScene> DescribeScene(const Frame& frame,
                                                const std::vector<uint8_t>& mask,
                                                const HierarchicalModel& model,
                                                bool full,
                                                int threads,
                                                ScratchBudget* budget) {
  const HierarchicalOptions& o = model.options;
  if (model.color.size() == 0 || model.shape.size() == 0)
    return absl::FailedPreconditionError("hierarchical: no codebooks");
  if (threads < 1) return absl::InvalidArgumentError("threads must be >= 1");
  HierarchicalScene s;
  auto t = Now();
  MidlevelOptions mo;
  mo.voxel_m = o.voxel_m;
  mo.normal_radius_m = o.normal_radius_m;
  mo.cshot_radius_m = o.cshot_radius_m;
  SP_ASSIGN_OR_RETURN(MidlevelDescriptors d,
                      ComputeMidlevelDescriptors(frame, mask, mo, threads, budget));
  s.descriptor_bytes = (d.cshot.color.size() + d.cshot.shape.size()) * sizeof(float);
  // Keep the points with a valid CSHOT (the responses are all that is pooled).
  const std::vector<int> keep = KeepDescribed(d, frame.intrinsics, &s);
  s.descriptors_ms = MsSince(t);
  t = Now();
  const int n = static_cast<int>(keep.size());
  const int kc = model.color.size(), codes = kc + model.shape.size();
  const std::vector<SparseFeature> x = SoftCodes(d, keep, model, threads);
  s.codes_ms = MsSince(t);
  t = Now();
  SP_ASSIGN_OR_RETURN(s.supervoxels, ComputeSupervoxels(s.cloud, o.supervoxels));
  SP_ASSIGN_OR_RETURN(s.graph,
                      SupervoxelGraph::FromEdges(s.supervoxels.count, s.supervoxels.edges));
  s.supervoxels_ms = MsSince(t);
  t = Now();
  const PoolingLayout layout = model.layout();
  // Pooling indicators c_i^t of each point: LAB at every level, FPFH's nearest seed, and the
  // SIFT keypoints that land on the point.
  std::vector<std::vector<int32_t>> regions = LabIndicators(o, layout, n, &s);
  if (full && n > 0) {
    SP_RETURN_IF_ERROR(AddFpfhSiftIndicators(frame, mask, model, layout, threads, s, &regions));
  }
  PoolSupervoxels(regions, x, codes, threads, &s);
  s.pooling_ms = MsSince(t);
  return s;
}

SparseFeature RegionFeature(const std::vector<PooledFeature>& pooled,
                            const Region& region,
                            const PoolingLayout& layout,
                            const PoolingDomains& domains) {
  std::vector<std::pair<int64_t, float>> all;
  for (int sv : region)
    for (const auto& b : pooled[sv])
      if (domains.Uses(b.region, layout))
        for (const auto& [c, v] : b.codes)
          all.emplace_back(int64_t(b.region) * layout.codes + c, v);
  std::sort(all.begin(), all.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  SparseFeature f;
  for (size_t i = 0; i < all.size();) {  // one pooling region at a time
    const int64_t region_id = all[i].first / layout.codes;
    const size_t start = f.size();
    double n2 = 0;
    while (i < all.size() && all[i].first / layout.codes == region_id) {
      const int64_t key = all[i].first;
      float v = 0;
      for (; i < all.size() && all[i].first == key; ++i) v += all[i].second;
      f.emplace_back(static_cast<int32_t>(key), v);
      n2 += double(v) * v;
    }
    const float inv = n2 > 0 ? static_cast<float>(1.0 / std::sqrt(n2)) : 0.0f;
    for (size_t j = start; j < f.size(); ++j) f[j].second *= inv;
  }
  return f;
}

RegionScorer::RegionScorer(const std::vector<PooledFeature>& pooled,
                           const LinearClassifier& svm,
                           const PoolingLayout& layout,
                           const PoolingDomains& domains)
    : pooled_(pooled), svm_(svm), codes_(layout.codes), dots_(pooled.size()) {
  const int nc = static_cast<int>(svm.classes().size());
  for (size_t s = 0; s < pooled.size(); ++s) {
    for (size_t b = 0; b < pooled[s].size(); ++b) {
      const PooledBlock& blk = pooled[s][b];
      if (!domains.Uses(blk.region, layout)) continue;
      BlockDots bd{blk.region, static_cast<int>(b), std::vector<float>(nc, 0.0f)};
      const size_t base = size_t(blk.region) * codes_;
      for (int c = 0; c < nc; ++c) {
        const float* w = svm.weights(c) + base;
        double dot = 0;
        for (const auto& [code, v] : blk.codes) dot += double(w[code]) * v;
        bd.dots[c] = static_cast<float>(dot);
      }
      dots_[s].push_back(std::move(bd));
    }
  }
}

std::vector<float> RegionScorer::Scores(const Region& region) const {
  const int nc = static_cast<int>(svm_.classes().size());
  std::vector<double> score(nc, 0.0);
  // k-way merge of the members' blocks by pooling region.
  std::vector<size_t> pos(region.size(), 0);
  std::vector<float> sum(codes_, 0.0f);
  std::vector<int32_t> touched;
  std::vector<int> members;
  while (true) {
    int32_t r = INT32_MAX;
    for (size_t m = 0; m < region.size(); ++m)
      if (pos[m] < dots_[region[m]].size()) r = std::min(r, dots_[region[m]][pos[m]].region);
    if (r == INT32_MAX) break;
    members.clear();
    for (size_t m = 0; m < region.size(); ++m)
      if (pos[m] < dots_[region[m]].size() && dots_[region[m]][pos[m]].region == r)
        members.push_back(static_cast<int>(m));
    double norm;
    if (members.size() == 1) {
      norm = pooled_[region[members[0]]][dots_[region[members[0]]][pos[members[0]]].block].norm;
    } else {
      double n2 = 0;
      for (int m : members) {
        const PooledBlock& blk = pooled_[region[m]][dots_[region[m]][pos[m]].block];
        for (const auto& [c, v] : blk.codes) {
          if (sum[c] == 0.0f) touched.push_back(c);
          sum[c] += v;
        }
      }
      for (int32_t c : touched) {
        n2 += double(sum[c]) * sum[c];
        sum[c] = 0.0f;
      }
      touched.clear();
      norm = std::sqrt(n2);
    }
    if (norm > 0) {
      for (int m : members) {
        const auto& dots = dots_[region[m]][pos[m]].dots;
        for (int c = 0; c < nc; ++c) score[c] += dots[c] / norm;
      }
    }
    for (int m : members) ++pos[m];
  }
  std::vector<float> out(nc);
  for (int c = 0; c < nc; ++c) out[c] = static_cast<float>(score[c] + svm_.bias(c));
  return out;
}

namespace {

// Per supervoxel: the best (score, class index) over the regions of one order set that
// contain it, updated in place (a supervoxel keeps the label of its best-scoring region).
void ScoreOrder(const std::vector<Region>& regions,
                const RegionScorer& scorer,
                std::vector<float>* best,
                std::vector<int>* label,
                int threads) {
  std::vector<std::pair<float, int>> region_best(regions.size());
#pragma omp parallel for num_threads(threads) schedule(dynamic, 64)
  for (size_t i = 0; i < regions.size(); ++i) {
    const std::vector<float> s = scorer.Scores(regions[i]);
    const auto it = std::max_element(s.begin(), s.end());
    region_best[i] = {*it, static_cast<int>(it - s.begin())};
  }
  for (size_t i = 0; i < regions.size(); ++i)
    for (int sv : regions[i]) {
      if (region_best[i].first > (*best)[sv]) {
        (*best)[sv] = region_best[i].first;
        (*label)[sv] = region_best[i].second;
      }
    }
}

// Per voxel point of the scene: the value of its supervoxel in `per_sv` (`none` off them all).
std::vector<int> PerPoint(const HierarchicalScene& s, const std::vector<int>& per_sv, int none) {
  std::vector<int> p(s.cloud.size(), none);
  for (size_t i = 0; i < p.size(); ++i)
    if (s.supervoxels.label[i] >= 0) p[i] = per_sv[s.supervoxels.label[i]];
  return p;
}

// Stage 1 on H_f with environment e's SVMs; per supervoxel, its index into the classes {0, 1}.
absl::StatusOr<std::vector<int>> ForegroundStage(const HierarchicalScene& s,
                                                 const HierarchicalModel& model,
                                                 const HierarchicalEnvironment& e,
                                                 int threads,
                                                 HierarchicalSegmentation* out) {
  const HierarchicalOptions& o = model.options;
  const PoolingLayout layout = model.layout();
  const int nsv = s.supervoxels.count;
  SP_ASSIGN_OR_RETURN(auto hf,
                      BuildHierarchy(s.graph, o.foreground_orders, o.max_regions_per_order));
  std::vector<float> fbest(nsv, -std::numeric_limits<float>::infinity());
  std::vector<int> fclass(nsv, 0);  // index into the SVM's classes {0, 1}
  const PoolingDomains lab_only{true, false, false};
  for (int k = 1; k <= o.foreground_orders; ++k) {
    const RegionScorer scorer(s.pooled, e.foreground[k - 1], layout, lab_only);
    ScoreOrder(hf[k - 1], scorer, &fbest, &fclass, threads);
    out->regions_per_order.push_back(static_cast<int>(hf[k - 1].size()));
    std::vector<int> fg(nsv);
    for (int v = 0; v < nsv; ++v) fg[v] = e.foreground[k - 1].classes()[fclass[v]] == 1;
    std::vector<int> pts = PerPoint(s, fg, 0);
    out->foreground_by_order.emplace_back(pts.begin(), pts.end());
  }
  return fclass;
}

// H_m over the foreground supervoxels as far as max_regions_per_order allows, in scene ids.
absl::StatusOr<std::vector<std::vector<Region>>> ObjectHierarchy(const HierarchicalScene& s,
                                                                 const std::vector<int>& to_scene,
                                                                 const std::vector<int>& to_sub,
                                                                 const HierarchicalOptions& o,
                                                                 HierarchicalSegmentation* out) {
  std::vector<std::pair<int, int>> sub_edges;
  for (const auto& [a, b] : s.supervoxels.edges)
    if (to_sub[a] >= 0 && to_sub[b] >= 0) sub_edges.emplace_back(to_sub[a], to_sub[b]);
  SP_ASSIGN_OR_RETURN(SupervoxelGraph sub,
                      SupervoxelGraph::FromEdges(static_cast<int>(to_scene.size()), sub_edges));
  // H_m grows order by order; an order that would exceed max_regions_per_order is not built
  // and the higher ones neither (the labels then come from the orders below it).
  std::vector<std::vector<Region>> hm(1);
  for (int v = 0; v < sub.size(); ++v) hm[0].push_back({v});
  out->object_orders_used = 1;
  for (int k = 2; k <= o.object_orders; ++k) {
    auto next = GrowRegions(hm.back(), sub, o.max_regions_per_order);
    if (!next.ok() && next.status().code() == absl::StatusCode::kResourceExhausted) break;
    if (!next.ok()) return next.status();
    hm.push_back(std::move(*next));
    out->object_orders_used = k;
  }
  for (auto& order : hm)  // back to scene supervoxel ids (what the pooled features are indexed by)
    for (Region& r : order)
      for (int& v : r) v = to_scene[v];
  return hm;
}

// Stage 2's labels per supervoxel: the best object score and its object id (0 = none).
struct ObjectLabels {
  std::vector<float> obest;
  std::vector<int> object_id;
};

// Stage 2: each order of H_m scored by its object SVM (orders not built keep the ones below).
ObjectLabels ScoreObjects(const HierarchicalScene& s,
                          const HierarchicalModel& model,
                          const std::vector<std::vector<Region>>& hm,
                          int threads,
                          HierarchicalSegmentation* out) {
  const HierarchicalOptions& o = model.options;
  const PoolingLayout layout = model.layout();
  const int nsv = s.supervoxels.count;
  std::vector<float> obest(nsv, -std::numeric_limits<float>::infinity());
  std::vector<int> oclass(nsv, -1);
  std::vector<int> object_id(nsv, 0);
  for (int k = 2; k <= o.object_orders; ++k) {
    if (k > out->object_orders_used) {  // not built: the labels of the orders below stand
      out->object_by_order.push_back(out->object_by_order.empty() ? PerPoint(s, object_id, 0)
                                                                  : out->object_by_order.back());
      out->regions_per_order.push_back(0);
      continue;
    }
    const LinearClassifier& svm = model.objects[k - 2];
    const RegionScorer scorer(s.pooled, svm, layout, model.object_domains());
    ScoreOrder(hm[k - 1], scorer, &obest, &oclass, threads);
    out->regions_per_order.push_back(static_cast<int>(hm[k - 1].size()));
    // Every object SVM has the same classes (the bundle's objects), so indices agree.
    for (int v = 0; v < nsv; ++v) object_id[v] = oclass[v] >= 0 ? svm.classes()[oclass[v]] : 0;
    out->object_by_order.push_back(PerPoint(s, object_id, 0));
  }
  return ObjectLabels{std::move(obest), std::move(object_id)};
}

// Pixels: each masked pixel with depth takes the label of the voxel point it falls in.
void LabelPixels(const Frame& frame,
                 const std::vector<uint8_t>& mask,
                 const HierarchicalOptions& o,
                 const HierarchicalScene& s,
                 const std::vector<uint8_t>& is_fg,
                 const ObjectLabels& labels,
                 HierarchicalSegmentation* out) {
  const std::vector<int>& object_id = labels.object_id;
  const std::vector<float>& obest = labels.obest;
  const Intrinsics& k = frame.intrinsics;
  out->labels = LabelImage(k.width, k.height, 0);
  out->foreground = LabelImage(k.width, k.height, 0);
  out->confidence = Image<float>(k.width, k.height, 0.0f);
  std::unordered_map<int64_t, int> voxel;
  auto key = [&](const Vec3f& p) {
    const int64_t x = static_cast<int64_t>(std::floor(p.x() / o.voxel_m)) + (1 << 20);
    const int64_t y = static_cast<int64_t>(std::floor(p.y() / o.voxel_m)) + (1 << 20);
    const int64_t z = static_cast<int64_t>(std::floor(p.z() / o.voxel_m));
    return (x << 42) | (y << 21) | (z & ((1 << 21) - 1));
  };
  for (size_t i = 0; i < s.cloud.size(); ++i) voxel[key(s.cloud.points[i])] = static_cast<int>(i);
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      const size_t px = size_t(v) * k.width + u;
      if ((!mask.empty() && !mask[px])) continue;
      const float z = frame.depth.data[px];
      if (!(z > 0)) continue;
      const Vec3f p(static_cast<float>((u - k.cx) * z / k.fx),
                    static_cast<float>((v - k.cy) * z / k.fy), z);
      int best = -1;
      float best_d = std::numeric_limits<float>::infinity();
      const Vec3f c = p / static_cast<float>(o.voxel_m);
      for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const Vec3f q = (c + Vec3f(dx, dy, dz)) * static_cast<float>(o.voxel_m);
            auto it = voxel.find(key(q));
            if (it == voxel.end()) continue;
            const float d2 = (s.cloud.points[it->second] - p).squaredNorm();
            if (d2 < best_d) {
              best_d = d2;
              best = it->second;
            }
          }
      if (best < 0) continue;
      const int sv = s.supervoxels.label[best];
      if (sv < 0) continue;
      out->foreground.data[px] = is_fg[sv];
      if (object_id[sv] == 0) continue;
      out->labels.data[px] = object_id[sv];
      out->confidence.data[px] = 1.0f / (1.0f + std::exp(-obest[sv]));
    }
}

}  // namespace

absl::StatusOr<HierarchicalSegmentation> SegmentHierarchical(const Frame& frame,
                                                             const std::vector<uint8_t>& mask,
                                                             const HierarchicalModel& model,
                                                             const std::string& environment,
                                                             int threads,
                                                             ScratchBudget* budget) {
  SP_RETURN_IF_ERROR(model.Validate());
  const HierarchicalOptions& o = model.options;
  HierarchicalSegmentation out;
  SP_ASSIGN_OR_RETURN(HierarchicalScene s,
                      DescribeScene(frame, mask, model, /*full=*/true, threads, budget));
  out.descriptors_ms = s.descriptors_ms + s.codes_ms;
  out.supervoxels_ms = s.supervoxels_ms;
  out.pooling_ms = s.pooling_ms;
  out.descriptor_bytes = s.descriptor_bytes;
  out.supervoxels = s.supervoxels.count;
  out.point_pixel = s.pixel;
  SP_ASSIGN_OR_RETURN(const int env, model.ChooseEnvironment(environment, s.lab_histogram));
  out.environment = model.environments[env].name;
  const int nsv = s.supervoxels.count;

  // Stage 1: foreground / background on H_f = O_1..O_F over the whole scene, LAB features.
  auto t = Now();
  const HierarchicalEnvironment& e = model.environments[env];
  SP_ASSIGN_OR_RETURN(const std::vector<int> fclass, ForegroundStage(s, model, e, threads, &out));
  out.foreground_ms = MsSince(t);

  // Stage 2: objects on H_m = O_2..O_M of the foreground supervoxels, all domains.
  t = Now();
  std::vector<int> to_scene, to_sub(nsv, -1);
  std::vector<uint8_t> is_fg(nsv, 0);
  for (int v = 0; v < nsv; ++v)
    if (e.foreground[o.foreground_orders - 1].classes()[fclass[v]] == 1) {
      is_fg[v] = 1;
      to_sub[v] = static_cast<int>(to_scene.size());
      to_scene.push_back(v);
    }
  out.foreground_supervoxels = static_cast<int>(to_scene.size());
  SP_ASSIGN_OR_RETURN(const std::vector<std::vector<Region>> hm,
                      ObjectHierarchy(s, to_scene, to_sub, o, &out));
  const ObjectLabels labels = ScoreObjects(s, model, hm, threads, &out);
  out.objects_ms = MsSince(t);

  LabelPixels(frame, mask, o, s, is_fg, labels, &out);
  return out;
}

// --- training ---------------------------------------------------------------------------------

namespace {

template <class T>
std::vector<T> Sample(std::vector<T> v, size_t n, std::mt19937_64* rng) {
  if (v.size() <= n) return v;
  std::shuffle(v.begin(), v.end(), *rng);
  v.resize(n);
  return v;
}

absl::Status SaveJson(const fs::path& p, const nlohmann::json& j) {
  std::ofstream f(p);
  f << j.dump(1) << "\n";
  return f ? absl::OkStatus() : absl::InternalError("cannot write " + p.string());
}

// Passes a progress line on when there is a progress callback.
void Say(const std::function<void(const std::string&)>& progress, const std::string& s) {
  if (progress) progress(s);
}

// The generator of view or frame i in one pass, so that the model ignores the thread count.
std::mt19937_64 ViewRng(uint64_t seed, uint64_t pass, int i) {
  return std::mt19937_64(SplitMix(seed ^ SplitMix((pass << 32) + uint64_t(i))));
}

// The pixels of a training view that show its object.
std::vector<uint8_t> ViewMask(const HierarchicalObjectView& view) {
  std::vector<uint8_t> mask(view.labels.size());
  for (size_t p = 0; p < mask.size(); ++p) mask[p] = view.labels.data[p] == view.class_id;
  return mask;
}

// The checks of the training input beyond the options: views, environments and their frames.
absl::Status ValidateTrainingInput(const HierarchicalTrainingInput& in) {
  if (in.views < 1) return absl::InvalidArgumentError("hierarchical: no object views");
  if (in.environments.empty() || in.environments.size() != in.background_frames.size()) {
    return absl::InvalidArgumentError(
        "hierarchical: needs the background frames of at least one environment");
  }
  for (size_t e = 0; e < in.environments.size(); ++e)
    if (in.background_frames[e] < 1)
      return absl::InvalidArgumentError("hierarchical: environment " + in.environments[e] +
                                        " has no frames");
  return absl::OkStatus();
}

// Descriptor rows of pass 1: CSHOT colour (c) and shape (s) parts, FPFH (f) and SIFT (k).
struct DescriptorRows {
  std::vector<float> c, s, f, k;
};

// Pass 1 on view i: CSHOT and FPFH at sampled voxels and sampled SIFT keypoints, into `out`.
absl::Status ViewDescriptorRows(const HierarchicalTrainingInput& in,
                                int i,
                                const HierarchicalOptions& o,
                                const MidlevelOptions& mo,
                                int per_view,
                                int seeds_per_view,
                                DescriptorRows* out) {
  SP_ASSIGN_OR_RETURN(HierarchicalObjectView view, in.view(i));
  const std::vector<uint8_t> mask = ViewMask(view);
  std::mt19937_64 rng = ViewRng(o.seed, 1, i);
  SP_ASSIGN_OR_RETURN(OrientedPoints cloud, MidlevelVoxels(view.frame, mask, mo, 1));
  std::vector<int> all(cloud.size());
  std::iota(all.begin(), all.end(), 0);
  SP_ASSIGN_OR_RETURN(CshotDescriptors cshot, ComputeCshotAt(cloud, Sample(all, per_view, &rng),
                                                             CshotOptions{o.cshot_radius_m, 1}));
  DescriptorRows& r = *out;
  for (int p = 0; p < cshot.count; ++p) {
    if (!cshot.valid[p]) continue;
    r.c.insert(r.c.end(), &cshot.color[size_t(p) * CshotDescriptors::kColorDim],
               &cshot.color[size_t(p + 1) * CshotDescriptors::kColorDim]);
    r.s.insert(r.s.end(), &cshot.shape[size_t(p) * CshotDescriptors::kShapeDim],
               &cshot.shape[size_t(p + 1) * CshotDescriptors::kShapeDim]);
  }
  SP_ASSIGN_OR_RETURN(FpfhDescriptors f, ComputeFpfhAt(cloud, Sample(all, seeds_per_view, &rng),
                                                       FpfhOptions{o.fpfh_radius_m, 1}));
  for (int p = 0; p < f.count; ++p)
    if (f.valid[p])
      r.f.insert(r.f.end(), &f.rows[size_t(p) * FpfhDescriptors::kDim],
                 &f.rows[size_t(p + 1) * FpfhDescriptors::kDim]);
  if (!view.frame.color.empty()) {
    const SiftKeypoints kp = DetectSift(view.frame.color, mask, o);
    std::vector<int> keys(kp.pixel.size());
    std::iota(keys.begin(), keys.end(), 0);
    for (int p : Sample(keys, seeds_per_view, &rng))
      r.k.insert(r.k.end(), &kp.descriptors[size_t(p) * 128], &kp.descriptors[size_t(p + 1) * 128]);
  }
  return absl::OkStatus();
}

// Pass 1 over the views, one view per thread: their descriptor rows in view order.
absl::StatusOr<DescriptorRows> CollectDescriptorRows(
    const HierarchicalTrainingInput& in,
    const HierarchicalOptions& o,
    int threads,
    const std::function<void(const std::string&)>& progress) {
  const int per_view = std::max(1, o.codebook_samples / in.views + 1);
  const int seeds_per_view = std::max(1, o.seed_samples / in.views + 1);
  std::vector<DescriptorRows> rows(in.views);
  std::vector<absl::Status> errors(in.views);
  MidlevelOptions mo;
  mo.voxel_m = o.voxel_m;
  mo.normal_radius_m = o.normal_radius_m;
  mo.cshot_radius_m = o.cshot_radius_m;
  std::atomic<int> done{0};
#pragma omp parallel for num_threads(threads) schedule(dynamic, 1)
  for (int i = 0; i < in.views; ++i) {
    errors[i] = ViewDescriptorRows(in, i, o, mo, per_view, seeds_per_view, &rows[i]);
    if (const int n = ++done; n % 50 == 0)
      Say(progress, absl::StrCat("hierarchical: descriptors of ", n, " / ", in.views, " views"));
  }
  for (const auto& e : errors) SP_RETURN_IF_ERROR(e);
  DescriptorRows all;
  for (DescriptorRows& r : rows) {
    all.c.insert(all.c.end(), r.c.begin(), r.c.end());
    all.s.insert(all.s.end(), r.s.begin(), r.s.end());
    all.f.insert(all.f.end(), r.f.begin(), r.f.end());
    all.k.insert(all.k.end(), r.k.begin(), r.k.end());
  }
  return all;
}

// The CSHOT codebooks and the FPFH and SIFT seeds of `model`, by k-means on the pass-1 rows.
absl::Status TrainCodebooks(const DescriptorRows& rows,
                            const HierarchicalOptions& o,
                            HierarchicalModel* model) {
  CodebookOptions co;
  co.codewords = o.codewords;
  co.seed = o.seed;
  SP_ASSIGN_OR_RETURN(model->color, Codebook::Train(rows.c, CshotDescriptors::kColorDim, co));
  SP_ASSIGN_OR_RETURN(model->shape, Codebook::Train(rows.s, CshotDescriptors::kShapeDim, co));
  co.codewords = o.fpfh_seeds;
  SP_ASSIGN_OR_RETURN(model->fpfh_seeds, Codebook::Train(rows.f, FpfhDescriptors::kDim, co));
  co.codewords = o.sift_seeds;
  if (rows.k.empty())
    return absl::InvalidArgumentError("hierarchical: no SIFT keypoints in the views (no colour?)");
  SP_ASSIGN_OR_RETURN(model->sift_seeds, Codebook::Train(rows.k, 128, co));
  return absl::OkStatus();
}

// One view's sampled region features per order: LAB only (fg) and the object domains (obj).
struct ViewFeatures {
  std::vector<std::vector<SparseFeature>> fg, obj;  // per order
  int class_id = 0;
};

// Pass 2 on view i: the features of regions sampled from every order of its hierarchy.
absl::Status ViewRegionFeatures(const HierarchicalTrainingInput& in,
                                int i,
                                const HierarchicalOptions& o,
                                const HierarchicalModel& model,
                                int orders,
                                ViewFeatures* out) {
  const PoolingLayout layout = model.layout();
  const PoolingDomains lab_only{true, false, false};
  SP_ASSIGN_OR_RETURN(HierarchicalObjectView view, in.view(i));
  SP_ASSIGN_OR_RETURN(HierarchicalScene s,
                      DescribeScene(view.frame, ViewMask(view), model, true, 1));
  SP_ASSIGN_OR_RETURN(auto h, BuildHierarchy(s.graph, orders, o.max_regions_per_order));
  std::mt19937_64 rng = ViewRng(o.seed, 2, i);
  ViewFeatures& f = *out;
  f.class_id = view.class_id;
  f.fg.resize(o.foreground_orders);
  f.obj.resize(o.object_orders + 1);
  for (int k = 1; k <= orders; ++k) {
    for (const Region& r : Sample(h[k - 1], o.regions_per_order, &rng)) {
      if (k <= o.foreground_orders)
        f.fg[k - 1].push_back(RegionFeature(s.pooled, r, layout, lab_only));
      if (k >= 2 && k <= o.object_orders)
        f.obj[k].push_back(RegionFeature(s.pooled, r, layout, model.object_domains()));
    }
  }
  return absl::OkStatus();
}

// The views' region features: foreground positives (at k-1) and object samples (at k).
struct RegionSamples {
  std::vector<std::vector<SparseFeature>> fg_pos, obj_x;
  std::vector<std::vector<int>> obj_y;
};

// Pass 2 over the views, one view per thread, gathered in view order.
absl::StatusOr<RegionSamples> CollectRegionSamples(
    const HierarchicalTrainingInput& in,
    const HierarchicalOptions& o,
    const HierarchicalModel& model,
    int threads,
    const std::function<void(const std::string&)>& progress) {
  const int orders = std::max(o.foreground_orders, o.object_orders);
  std::vector<ViewFeatures> vf(in.views);
  std::vector<absl::Status> errors(in.views);
  std::atomic<int> done{0};
#pragma omp parallel for num_threads(threads) schedule(dynamic, 1)
  for (int i = 0; i < in.views; ++i) {
    errors[i] = ViewRegionFeatures(in, i, o, model, orders, &vf[i]);
    if (const int n = ++done; n % 50 == 0)
      Say(progress,
          absl::StrCat("hierarchical: region features of ", n, " / ", in.views, " views"));
  }
  for (const auto& e : errors) SP_RETURN_IF_ERROR(e);
  RegionSamples out;
  out.fg_pos.resize(o.foreground_orders);
  out.obj_x.resize(o.object_orders + 1);
  out.obj_y.resize(o.object_orders + 1);
  for (ViewFeatures& f : vf) {
    for (int k = 1; k <= o.foreground_orders; ++k)
      for (auto& x : f.fg[k - 1]) out.fg_pos[k - 1].push_back(std::move(x));
    for (int k = 2; k <= o.object_orders; ++k)
      for (auto& x : f.obj[k]) {
        out.obj_x[k].push_back(std::move(x));
        out.obj_y[k].push_back(f.class_id);
      }
  }
  return out;
}

// The object SVMs O_2..O_M into model->objects, each order's samples freed once trained.
absl::Status TrainObjectSvms(const HierarchicalOptions& o,
                             const PoolingLayout& layout,
                             const std::function<void(const std::string&)>& progress,
                             RegionSamples* samples,
                             HierarchicalModel* model,
                             HierarchicalTrainingReport* rep) {
  auto& obj_x = samples->obj_x;
  const auto& obj_y = samples->obj_y;
  for (int k = 2; k <= o.object_orders; ++k) {
    rep->object_samples.push_back(static_cast<int>(obj_x[k].size()));
    const auto ts = Now();
    SP_ASSIGN_OR_RETURN(LinearClassifier svm,
                        LinearClassifier::Train(obj_x[k], obj_y[k], layout.dim(), o.svm));
    rep->svm_s_per_order.push_back(MsSince(ts) / 1e3);
    Say(progress, absl::StrCat("hierarchical: object SVM O_", k, " on ", obj_x[k].size(),
                               " regions in ", rep->svm_s_per_order.back(), " s"));
    model->objects.push_back(std::move(svm));
    std::vector<SparseFeature>().swap(obj_x[k]);
  }
  return absl::OkStatus();
}

// Background frame i of environment e: its LAB histogram and its sampled regions per order.
absl::Status FrameNegatives(const HierarchicalTrainingInput& in,
                            size_t e,
                            int i,
                            const HierarchicalOptions& o,
                            const HierarchicalModel& model,
                            int per_frame,
                            std::vector<float>* hist,
                            std::vector<std::vector<SparseFeature>>* neg) {
  const PoolingLayout layout = model.layout();
  const PoolingDomains lab_only{true, false, false};
  SP_ASSIGN_OR_RETURN(HierarchicalBackgroundFrame bg, in.background(static_cast<int>(e), i));
  SP_ASSIGN_OR_RETURN(HierarchicalScene s, DescribeScene(bg.frame, bg.mask, model, false, 1));
  *hist = s.lab_histogram;
  SP_ASSIGN_OR_RETURN(auto h,
                      BuildHierarchy(s.graph, o.foreground_orders, o.max_regions_per_order));
  std::mt19937_64 rng = ViewRng(o.seed, 3 + e, i);
  neg->resize(o.foreground_orders);
  for (int k = 1; k <= o.foreground_orders; ++k)
    for (const Region& r : Sample(h[k - 1], per_frame, &rng))
      (*neg)[k - 1].push_back(RegionFeature(s.pooled, r, layout, lab_only));
  return absl::OkStatus();
}

// Environment e: its frames' negatives, LAB histogram and foreground SVMs O_1..O_F.
absl::StatusOr<HierarchicalEnvironment> TrainEnvironment(
    const HierarchicalTrainingInput& in,
    size_t e,
    const HierarchicalOptions& o,
    const HierarchicalModel& model,
    const std::vector<std::vector<SparseFeature>>& fg_pos,
    int threads,
    HierarchicalTrainingReport* rep) {
  const PoolingLayout layout = model.layout();
  HierarchicalEnvironment env;
  env.name = in.environments[e];
  env.lab_histogram.assign(layout.lab_regions, 0.0f);
  std::vector<std::vector<SparseFeature>> neg(o.foreground_orders);
  const int per_frame =
      std::max(1, o.regions_per_order * in.views / in.background_frames[e]);  // balanced classes
  const int frames = in.background_frames[e];
  std::vector<std::vector<std::vector<SparseFeature>>> frame_neg(frames);
  std::vector<std::vector<float>> frame_hist(frames);
  std::vector<absl::Status> frame_errors(frames);
#pragma omp parallel for num_threads(threads) schedule(dynamic, 1)
  for (int i = 0; i < frames; ++i)
    frame_errors[i] = FrameNegatives(in, e, i, o, model, per_frame, &frame_hist[i], &frame_neg[i]);
  for (const auto& err : frame_errors) SP_RETURN_IF_ERROR(err);
  for (int i = 0; i < frames; ++i) {
    for (size_t r = 0; r < frame_hist[i].size() && r < env.lab_histogram.size(); ++r)
      env.lab_histogram[r] += frame_hist[i][r];
    for (int k = 1; k <= o.foreground_orders; ++k)
      for (auto& x : frame_neg[i][k - 1]) neg[k - 1].push_back(std::move(x));
    ++rep->background_frames;
  }
  const float total = std::accumulate(env.lab_histogram.begin(), env.lab_histogram.end(), 0.0f);
  if (total > 0)
    for (float& v : env.lab_histogram) v /= total;
  for (int k = 1; k <= o.foreground_orders; ++k) {
    std::vector<SparseFeature> x = fg_pos[k - 1];
    std::vector<int> y(x.size(), 1);
    for (auto& f : neg[k - 1]) {
      x.push_back(std::move(f));
      y.push_back(0);
    }
    if (neg[k - 1].empty())
      return absl::InvalidArgumentError("hierarchical: environment " + env.name +
                                        " gave no background regions");
    const auto ts = Now();
    SP_ASSIGN_OR_RETURN(LinearClassifier svm,
                        LinearClassifier::Train(x, y, layout.lab_dim(), o.svm));
    rep->svm_s_per_order.push_back(MsSince(ts) / 1e3);
    env.foreground.push_back(std::move(svm));
  }
  return env;
}

}  // namespace

absl::StatusOr<HierarchicalModel> TrainHierarchical(
    const HierarchicalTrainingInput& in,
    const HierarchicalOptions& o,
    int threads,
    const std::function<void(const std::string&)>& progress,
    HierarchicalTrainingReport* rep) {
  SP_RETURN_IF_ERROR(o.Validate());
  SP_RETURN_IF_ERROR(ValidateTrainingInput(in));
  HierarchicalModel model;
  model.options = o;
  rep->views = in.views;
  if (threads < 1) return absl::InvalidArgumentError("threads must be >= 1");

  // 1. Codebooks (CSHOT parts) and seeds (SIFT, FPFH) from descriptors sampled across the views.
  // CSHOT and FPFH are computed only at the sampled voxels (with all of them as the support):
  // the codebooks and seeds read nothing else of pass 1.
  auto t = Now();
  SP_ASSIGN_OR_RETURN(DescriptorRows rows, CollectDescriptorRows(in, o, threads, progress));
  rep->descriptors_s = MsSince(t) / 1e3;
  t = Now();
  SP_RETURN_IF_ERROR(TrainCodebooks(rows, o, &model));
  rep->codebooks_s = MsSince(t) / 1e3;
  Say(progress, absl::StrCat("hierarchical: codebooks ", model.color.size(), " + ",
                             model.shape.size(), ", seeds SIFT ", model.sift_seeds.size(), " FPFH ",
                             model.fpfh_seeds.size(), " in ", rep->codebooks_s, " s"));

  // 2. Region features: sampled regions of every order from the views (objects; positives of
  // the foreground SVMs) and from each environment's frames (negatives), one view per thread.
  t = Now();
  const PoolingLayout layout = model.layout();
  SP_ASSIGN_OR_RETURN(RegionSamples samples, CollectRegionSamples(in, o, model, threads, progress));
  SP_RETURN_IF_ERROR(TrainObjectSvms(o, layout, progress, &samples, &model, rep));
  for (int k = 1; k <= o.foreground_orders; ++k)
    rep->foreground_samples.push_back(static_cast<int>(samples.fg_pos[k - 1].size()));
  for (size_t e = 0; e < in.environments.size(); ++e) {
    SP_ASSIGN_OR_RETURN(HierarchicalEnvironment env,
                        TrainEnvironment(in, e, o, model, samples.fg_pos, threads, rep));
    Say(progress, absl::StrCat("hierarchical: foreground SVMs of ", env.name, " from ",
                               in.background_frames[e], " frames"));
    model.environments.push_back(std::move(env));
  }
  rep->features_s = MsSince(t) / 1e3;
  for (double s : rep->svm_s_per_order) rep->svm_s += s;
  SP_RETURN_IF_ERROR(model.Validate());
  return model;
}

// --- files ------------------------------------------------------------------------------------

absl::Status HierarchicalModel::Save(const std::string& dir_str) const {
  const fs::path dir(dir_str);
  std::error_code ec;
  fs::create_directories(dir, ec);
  SP_RETURN_IF_ERROR(color.Save((dir / "codebook_color.bin").string()));
  SP_RETURN_IF_ERROR(shape.Save((dir / "codebook_shape.bin").string()));
  SP_RETURN_IF_ERROR(sift_seeds.Save((dir / "seeds_sift.bin").string()));
  SP_RETURN_IF_ERROR(fpfh_seeds.Save((dir / "seeds_fpfh.bin").string()));
  for (size_t k = 0; k < objects.size(); ++k)
    SP_RETURN_IF_ERROR(objects[k].Save((dir / absl::StrCat("objects_o", k + 2, ".svm")).string()));
  nlohmann::json envs = nlohmann::json::array();
  for (size_t e = 0; e < environments.size(); ++e) {
    for (size_t k = 0; k < environments[e].foreground.size(); ++k)
      SP_RETURN_IF_ERROR(environments[e].foreground[k].Save(
          (dir / absl::StrCat("env_", e + 1, "_o", k + 1, ".svm")).string()));
    envs.push_back(
        {{"name", environments[e].name}, {"lab_histogram", environments[e].lab_histogram}});
  }
  return SaveJson(dir / "environments.json", envs);
}

absl::StatusOr<HierarchicalModel> HierarchicalModel::Load(const std::string& dir_str,
                                                          const HierarchicalOptions& o) {
  const fs::path dir(dir_str);
  HierarchicalModel m;
  m.options = o;
  SP_RETURN_IF_ERROR(o.Validate());
  SP_ASSIGN_OR_RETURN(
      m.color, Codebook::Load((dir / "codebook_color.bin").string(), CshotDescriptors::kColorDim));
  SP_ASSIGN_OR_RETURN(
      m.shape, Codebook::Load((dir / "codebook_shape.bin").string(), CshotDescriptors::kShapeDim));
  SP_ASSIGN_OR_RETURN(m.sift_seeds, Codebook::Load((dir / "seeds_sift.bin").string(), 128));
  SP_ASSIGN_OR_RETURN(m.fpfh_seeds,
                      Codebook::Load((dir / "seeds_fpfh.bin").string(), FpfhDescriptors::kDim));
  const PoolingLayout l = m.layout();
  for (int k = 2; k <= o.object_orders; ++k) {
    SP_ASSIGN_OR_RETURN(
        LinearClassifier svm,
        LinearClassifier::Load((dir / absl::StrCat("objects_o", k, ".svm")).string(), l.dim()));
    m.objects.push_back(std::move(svm));
  }
  std::ifstream in(dir / "environments.json");
  if (!in) return absl::NotFoundError("missing " + (dir / "environments.json").string());
  const nlohmann::json envs = nlohmann::json::parse(in, nullptr, false);
  if (envs.is_discarded() || !envs.is_array())
    return absl::InvalidArgumentError((dir / "environments.json").string() + ": not a JSON array");
  try {
    for (size_t e = 0; e < envs.size(); ++e) {
      HierarchicalEnvironment env;
      env.name = envs[e].at("name").get<std::string>();
      env.lab_histogram = envs[e].at("lab_histogram").get<std::vector<float>>();
      for (int k = 1; k <= o.foreground_orders; ++k) {
        SP_ASSIGN_OR_RETURN(
            LinearClassifier svm,
            LinearClassifier::Load((dir / absl::StrCat("env_", e + 1, "_o", k, ".svm")).string(),
                                   l.lab_dim()));
        env.foreground.push_back(std::move(svm));
      }
      m.environments.push_back(std::move(env));
    }
  } catch (const std::exception& ex) {
    return absl::InvalidArgumentError((dir / "environments.json").string() + ": " + ex.what());
  }
  SP_RETURN_IF_ERROR(m.Validate());
  return m;
}

}  // namespace scenepose
