#include "segmentation/midlevel.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>

#include "absl/strings/str_cat.h"
#include "core/mix.h"
#include "core/status_macros.h"
#include "core/timing.h"
#include "geometry/depth_cloud.h"
#include "geometry/normals.h"
#include "geometry/voxel_grid.h"

namespace scenepose {

absl::Status MidlevelOptions::Validate() const {
  auto positive = [](double v, const char* name) -> absl::Status {
    if (!std::isfinite(v) || v <= 0.0)
      return absl::InvalidArgumentError(absl::StrCat("midlevel ", name, " ", v, "; expected > 0"));
    return absl::OkStatus();
  };
  SP_RETURN_IF_ERROR(positive(voxel_m, "voxel_m"));
  SP_RETURN_IF_ERROR(positive(normal_radius_m, "normal_radius_m"));
  SP_RETURN_IF_ERROR(positive(cshot_radius_m, "cshot_radius_m"));
  SP_RETURN_IF_ERROR(positive(window_m, "window_m"));
  if (codewords < 1) return absl::InvalidArgumentError("midlevel codewords must be >= 1");
  if (codebook_samples < codewords)
    return absl::InvalidArgumentError("midlevel codebook_samples must be >= codewords");
  if (lab_levels < 1 || lab_levels > kMaxLabLevels) {
    return absl::InvalidArgumentError(
        absl::StrCat("midlevel lab_levels ", lab_levels, "; expected 1..", kMaxLabLevels));
  }
  if (integral_scale < 1) return absl::InvalidArgumentError("midlevel integral_scale must be >= 1");
  if (patches_per_view < 1)
    return absl::InvalidArgumentError("midlevel patches_per_view must be >= 1");
  if (min_window_points < 1)
    return absl::InvalidArgumentError("midlevel min_window_points must be >= 1");
  return svm.Validate();
}

bool MidlevelModel::has_background() const {
  const auto& c = svm.classes();
  return std::find(c.begin(), c.end(), 0) != c.end();
}

absl::Status MidlevelModel::Validate() const {
  SP_RETURN_IF_ERROR(options.Validate());
  if (color.size() == 0 || color.dim() != CshotDescriptors::kColorDim) {
    return absl::InvalidArgumentError(absl::StrCat("midlevel colour codebook: ", color.size(),
                                                   " x ", color.dim(), "; expected K x ",
                                                   CshotDescriptors::kColorDim));
  }
  if (shape.size() == 0 || shape.dim() != CshotDescriptors::kShapeDim) {
    return absl::InvalidArgumentError(absl::StrCat("midlevel shape codebook: ", shape.size(), " x ",
                                                   shape.dim(), "; expected K x ",
                                                   CshotDescriptors::kShapeDim));
  }
  if (svm.classes().size() < 2 || svm.dim() != feature_dim()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "midlevel SVM: ", svm.classes().size(), " classes of dim ", svm.dim(),
        "; expected >= 2 classes of dim ", feature_dim(), " (", LabRegionCount(options.lab_levels),
        " regions x ", codes_per_region(), " codes)"));
  }
  return absl::OkStatus();
}

absl::StatusOr<OrientedPoints> MidlevelVoxels(const Frame& frame,
                                              const std::vector<uint8_t>& mask,
                                              const MidlevelOptions& o,
                                              int threads,
                                              ScratchBudget* budget) {
  SP_RETURN_IF_ERROR(o.Validate());
  if (frame.color.empty() || frame.color.width != frame.depth.width ||
      frame.color.height != frame.depth.height) {
    return absl::InvalidArgumentError(
        "the midlevel segmentation needs a colour image the size of the depth image");
  }
  if (!mask.empty() && mask.size() != frame.depth.size()) {
    return absl::InvalidArgumentError("midlevel: mask size differs from the depth image");
  }
  if (budget != nullptr) {
    // The organised cloud and, at most, every pixel's point and colour in the masked cloud.
    SP_RETURN_IF_ERROR(budget->Reserve("midlevel segmentation: back-projection",
                                       frame.depth.size() * (2 * sizeof(Vec3f) + sizeof(Rgb8))));
  }
  SP_ASSIGN_OR_RETURN(OrganizedCloud cloud, BackProject(frame.depth, frame.intrinsics));
  OrientedPoints fg;
  for (size_t i = 0; i < cloud.points.size(); ++i) {
    if (!cloud.valid(i) || (!mask.empty() && !mask[i])) continue;
    fg.points.push_back(cloud.points[i]);
    fg.colors.push_back(frame.color.data[i]);
  }
  SP_ASSIGN_OR_RETURN(VoxelGridResult vox, VoxelDownsample(fg, VoxelGridOptions{o.voxel_m}));
  OrientedPoints out = std::move(vox.cloud);
  SP_ASSIGN_OR_RETURN(out.normals,
                      EstimateNormals(out.points, NormalOptions{o.normal_radius_m, threads}));
  KeepWithNormals(&out);
  return out;
}

namespace {
// The grid of the integral images for intrinsics `k` (no points yet).
MidlevelScene EmptyGrid(const Intrinsics& k, const MidlevelOptions& o) {
  MidlevelScene s;
  s.grid_width = (k.width + o.integral_scale - 1) / o.integral_scale;
  s.grid_height = (k.height + o.integral_scale - 1) / o.integral_scale;
  s.grid_fx = k.fx / o.integral_scale;
  s.grid_fy = k.fy / o.integral_scale;
  return s;
}

// The grid pixel of point p (false when it projects outside the grid or lies behind the camera).
bool GridPixel(
    const Intrinsics& k, const MidlevelScene& s, int scale, const Vec3f& p, int* gu, int* gv) {
  if (!(p.z() > 0)) return false;
  const double u = k.fx * p.x() / p.z() + k.cx, v = k.fy * p.y() / p.z() + k.cy;
  *gu = FloorClamped((u + 0.5) / scale, -1, s.grid_width);  // outside: dropped below
  *gv = FloorClamped((v + 0.5) / scale, -1, s.grid_height);
  return *gu >= 0 && *gv >= 0 && *gu < s.grid_width && *gv < s.grid_height;
}

// grid_depth from per-cell sums.
void SetGridDepth(const std::vector<double>& zsum, const std::vector<int>& zn, MidlevelScene* s) {
  s->grid_depth.assign(zsum.size(), 0.0f);
  for (size_t g = 0; g < zsum.size(); ++g)
    if (zn[g] > 0) s->grid_depth[g] = static_cast<float>(zsum[g] / zn[g]);
}
}  // namespace

absl::StatusOr<MidlevelDescriptors> ComputeMidlevelDescriptors(const Frame& frame,
                                                               const std::vector<uint8_t>& mask,
                                                               const MidlevelOptions& o,
                                                               int threads,
                                                               ScratchBudget* budget) {
  const auto t0 = Now();
  MidlevelDescriptors d;
  SP_ASSIGN_OR_RETURN(d.cloud, MidlevelVoxels(frame, mask, o, threads, budget));
  if (budget != nullptr) {
    SP_RETURN_IF_ERROR(budget->Reserve(
        absl::StrCat("midlevel segmentation: CSHOT descriptors of ", d.cloud.size(), " points"),
        d.cloud.size() * (CshotDescriptors::kColorDim + CshotDescriptors::kShapeDim) *
            sizeof(float)));
  }
  SP_ASSIGN_OR_RETURN(d.cshot, ComputeCshot(d.cloud, CshotOptions{o.cshot_radius_m, threads}));
  d.ms = MsSince(t0);
  return d;
}

absl::StatusOr<MidlevelScene> BuildMidlevelScene(const Frame& frame,
                                                 const MidlevelDescriptors& d,
                                                 const MidlevelModel& model) {
  const auto t0 = Now();
  const MidlevelOptions& o = model.options;
  if (model.color.size() == 0 || model.shape.size() == 0)
    return absl::FailedPreconditionError("midlevel: no codebooks");
  const Intrinsics& k = frame.intrinsics;
  MidlevelScene s = EmptyGrid(k, o);
  s.cshot_ms = d.ms;
  const std::vector<int> cc =
      model.color.Encode(d.cshot.color.data(), d.cshot.count, &d.cshot.valid);
  const std::vector<int> sc =
      model.shape.Encode(d.cshot.shape.data(), d.cshot.count, &d.cshot.valid);
  const int cpr = model.codes_per_region(), kc = model.color.size();
  std::vector<double> zsum(size_t(s.grid_width) * s.grid_height, 0.0);
  std::vector<int> zn(zsum.size(), 0);
  for (int i = 0; i < d.cshot.count; ++i) {
    if (cc[i] < 0 || sc[i] < 0) continue;
    const Vec3f& p = d.cloud.points[i];
    PoolingPoint pp;
    if (!GridPixel(k, s, o.integral_scale, p, &pp.u, &pp.v)) continue;
    int regions[kMaxLabLevels];
    LabRegions(RgbToLab(d.cloud.colors[i]), o.lab_levels, regions);
    // x_i = [mu_c, mu_d]: a one at the colour code and one at the shape code, in each region.
    for (int l = 0; l < o.lab_levels; ++l) {
      pp.cells[pp.num_cells++] = regions[l] * cpr + cc[i];
      pp.cells[pp.num_cells++] = regions[l] * cpr + kc + sc[i];
    }
    s.points.push_back(pp);
    const size_t g = size_t(pp.v) * s.grid_width + pp.u;
    zsum[g] += p.z();
    ++zn[g];
  }
  SetGridDepth(zsum, zn, &s);
  s.encode_ms = MsSince(t0);
  return s;
}

namespace {
int HalfSize(double f, double window_m, float z) {
  return static_cast<int>(std::lround(0.5 * f * window_m / z));
}
// The largest half-size of any window of the scene: the one at its nearest depth.
int MaxHalfSize(const MidlevelScene& s, double window_m) {
  float zmin = std::numeric_limits<float>::infinity();
  for (float z : s.grid_depth)
    if (z > 0) zmin = std::min(zmin, z);
  if (!std::isfinite(zmin)) return 0;
  return std::max(HalfSize(s.grid_fx, window_m, zmin), HalfSize(s.grid_fy, window_m, zmin));
}
}  // namespace

PoolWindow WindowAt(const MidlevelScene& s, int u, int v, float z, double window_m) {
  // Eq. (6): (w_i, h_i) = f / z_i (w_B, h_B), centred on the point's pixel.
  const int hu = HalfSize(s.grid_fx, window_m, z), hv = HalfSize(s.grid_fy, window_m, z);
  return PoolWindow{u - hu, v - hv, u + hu, v + hv};
}

SparseFeature NormalisePooled(const SparseCounts& counts, int cpr) {
  SparseFeature f;
  f.reserve(counts.size());
  size_t a = 0;
  while (a < counts.size()) {  // counts are sorted by cell, so a region's cells are contiguous
    const int region = counts[a].first / cpr;
    size_t b = a;
    double sq = 0.0;
    for (; b < counts.size() && counts[b].first / cpr == region; ++b)
      sq += double(counts[b].second) * counts[b].second;
    const double inv = 1.0 / std::sqrt(sq);
    for (size_t k = a; k < b; ++k)
      f.emplace_back(counts[k].first, static_cast<float>(counts[k].second * inv));
    a = b;
  }
  return f;
}

namespace {

// The windows centred on the grid pixels with depth, and the class index each votes for.
struct ClassifiedWindows {
  std::vector<PoolWindow> windows;
  std::vector<int> winner;
};

// Pools every window from the integral images and classifies it with the SVM (-1: too few).
ClassifiedWindows ClassifyWindows(const MidlevelScene& s,
                                  const SparseIntegralImages& ii,
                                  const MidlevelModel& model,
                                  int threads) {
  const MidlevelOptions& o = model.options;
  const int gw = s.grid_width, gh = s.grid_height, cpr = model.codes_per_region();
  const int nclass = static_cast<int>(model.svm.classes().size());
  const int cells_per_point = 2 * o.lab_levels;
  std::vector<int> centres;
  for (int g = 0; g < gw * gh; ++g)
    if (s.grid_depth[g] > 0) centres.push_back(g);
  ClassifiedWindows out;
  std::vector<PoolWindow>& windows = out.windows;
  std::vector<int>& winner = out.winner;
  windows.resize(centres.size());
  winner.assign(centres.size(), -1);
  const int regions = LabRegionCount(o.lab_levels);
#pragma omp parallel num_threads(threads)
  {
    SparseCounts counts;
    std::vector<double> sq(regions, 0.0);
    std::vector<double> score(nclass);
#pragma omp for schedule(dynamic, 64)
    for (size_t w = 0; w < centres.size(); ++w) {
      const int u = centres[w] % gw, v = centres[w] / gw;
      windows[w] = WindowAt(s, u, v, s.grid_depth[centres[w]], o.window_m);
      ii.Pool(windows[w], &counts);
      uint64_t total = 0;
      for (const auto& c : counts) total += c.second;
      if (total < uint64_t(o.min_window_points) * cells_per_point) continue;
      for (const auto& c : counts) sq[c.first / cpr] += double(c.second) * c.second;
      for (int k = 0; k < nclass; ++k) score[k] = model.svm.bias(k);
      for (const auto& [cell, n] : counts) {
        const double x = n / std::sqrt(sq[cell / cpr]);
        for (int k = 0; k < nclass; ++k) score[k] += model.svm.weights(k)[cell] * x;
      }
      for (const auto& c : counts) sq[c.first / cpr] = 0.0;
      winner[w] = static_cast<int>(std::max_element(score.begin(), score.end()) - score.begin());
    }
  }
  return out;
}

// Per grid pixel: the class the most windows containing it vote for, and their share.
void VoteGrid(const ClassifiedWindows& cw,
              const MidlevelScene& s,
              const MidlevelModel& model,
              std::vector<int32_t>* grid_label,
              std::vector<float>* grid_conf,
              MidlevelSegmentation* out) {
  const int gw = s.grid_width, gh = s.grid_height;
  const int nclass = static_cast<int>(model.svm.classes().size());
  const int dw = gw + 1;
  std::vector<int32_t> votes(size_t(nclass) * dw * (gh + 1), 0);
  for (size_t w = 0; w < cw.windows.size(); ++w) {
    if (cw.winner[w] < 0) continue;
    ++out->windows;
    const PoolWindow& b = cw.windows[w];
    const int u0 = std::max(0, b.u0), v0 = std::max(0, b.v0), u1 = std::min(gw - 1, b.u1),
              v1 = std::min(gh - 1, b.v1);
    int32_t* g = &votes[size_t(cw.winner[w]) * dw * (gh + 1)];
    g[size_t(v0) * dw + u0] += 1;
    g[size_t(v0) * dw + u1 + 1] -= 1;
    g[size_t(v1 + 1) * dw + u0] -= 1;
    g[size_t(v1 + 1) * dw + u1 + 1] += 1;
  }
  for (int k = 0; k < nclass; ++k) {
    int32_t* g = &votes[size_t(k) * dw * (gh + 1)];
    for (int v = 0; v <= gh; ++v)
      for (int u = 0; u <= gw; ++u) {
        int32_t x = g[size_t(v) * dw + u];
        if (u > 0) x += g[size_t(v) * dw + u - 1];
        if (v > 0) x += g[size_t(v - 1) * dw + u];
        if (u > 0 && v > 0) x -= g[size_t(v - 1) * dw + u - 1];
        g[size_t(v) * dw + u] = x;
      }
  }
  grid_label->assign(size_t(gw) * gh, -1);
  grid_conf->assign(size_t(gw) * gh, 0.0f);
  for (int v = 0; v < gh; ++v)
    for (int u = 0; u < gw; ++u) {
      int best = -1, best_n = 0, total = 0;
      for (int k = 0; k < nclass; ++k) {
        const int n = votes[size_t(k) * dw * (gh + 1) + size_t(v) * dw + u];
        total += n;
        if (n > best_n) best_n = n, best = k;
      }
      if (best < 0) continue;
      (*grid_label)[size_t(v) * gw + u] = model.svm.classes()[best];
      (*grid_conf)[size_t(v) * gw + u] = float(best_n) / float(total);
    }
}

}  // namespace

absl::StatusOr<MidlevelSegmentation> SegmentMidlevel(const Frame& frame,
                                                     const std::vector<uint8_t>& mask,
                                                     const MidlevelModel& model,
                                                     int threads,
                                                     ScratchBudget* budget) {
  SP_RETURN_IF_ERROR(model.Validate());
  if (threads < 1) return absl::InvalidArgumentError("threads must be >= 1");
  const MidlevelOptions& o = model.options;
  MidlevelSegmentation out;
  SP_ASSIGN_OR_RETURN(MidlevelDescriptors d,
                      ComputeMidlevelDescriptors(frame, mask, o, threads, budget));
  out.cshot_ms = d.ms;
  out.descriptor_bytes = (d.cshot.color.size() + d.cshot.shape.size()) * sizeof(float);
  auto t = Now();
  SP_ASSIGN_OR_RETURN(MidlevelScene s, BuildMidlevelScene(frame, d, model));
  const SparseIntegralImages ii = SparseIntegralImages::Build(s.points, s.grid_width, s.grid_height,
                                                              MaxHalfSize(s, o.window_m));
  out.integral_ms = MsSince(t);
  out.integral_bytes = ii.memory_bytes();
  out.occupied_cells = ii.occupied_cells();
  out.points = static_cast<int>(s.points.size());

  t = Now();
  const int gw = s.grid_width;
  const ClassifiedWindows cw = ClassifyWindows(s, ii, model, threads);
  std::vector<int32_t> grid_label;
  std::vector<float> grid_conf;
  VoteGrid(cw, s, model, &grid_label, &grid_conf, &out);
  const Intrinsics& k = frame.intrinsics;
  out.labels = LabelImage(k.width, k.height, 0);
  out.confidence = Image<float>(k.width, k.height, 0.0f);
  for (int y = 0; y < k.height; ++y)
    for (int x = 0; x < k.width; ++x) {
      const size_t i = size_t(y) * k.width + x;
      if (!(frame.depth.data[i] > 0) || (!mask.empty() && !mask[i])) continue;
      const size_t g = size_t(y / o.integral_scale) * gw + x / o.integral_scale;
      if (grid_label[g] < 0) continue;
      out.labels.data[i] = grid_label[g];
      out.confidence.data[i] = grid_conf[g];
    }
  out.windows_ms = MsSince(t);
  return out;
}

namespace {

// What training keeps of one view: its patch windows and the described points inside them.
struct ViewSample {
  Intrinsics intrinsics;
  int class_id = 0;
  std::vector<PoolWindow> windows;  ///< patches_per_view windows centred on random voxels
  MidlevelDescriptors d;            ///< the voxels inside some window, with their CSHOT
  std::vector<int> codebook_rows;   ///< rows of d.cshot sampled for the codebooks (valid ones)
};

// Each view is described once, and only where training reads it: the windows are drawn first
// (centred on random voxels of the view, Eq. 6 at the mean depth of the centre's grid pixel),
// then CSHOT runs only at the voxels inside them, on all voxels as the support. Those voxels
// give both the codebook samples and the pooled patches. A background view of 640 x 480
// pixels has ~40,000 voxels and its 30 windows of 3 cm hold ~1,000 of them.
absl::StatusOr<ViewSample> SampleView(const MidlevelTrainingView& v,
                                      const std::vector<uint8_t>& mask,
                                      const MidlevelOptions& o,
                                      int codebook_per_view,
                                      uint64_t seed) {
  const auto t0 = Now();
  ViewSample out;
  out.intrinsics = v.frame.intrinsics;
  out.class_id = v.class_id;
  SP_ASSIGN_OR_RETURN(OrientedPoints cloud, MidlevelVoxels(v.frame, mask, o, 1, nullptr));
  const Intrinsics& k = v.frame.intrinsics;
  MidlevelScene grid = EmptyGrid(k, o);
  std::vector<double> zsum(size_t(grid.grid_width) * grid.grid_height, 0.0);
  std::vector<int> zn(zsum.size(), 0);
  std::vector<int> cell(cloud.size(), -1), on_grid;
  for (size_t i = 0; i < cloud.size(); ++i) {
    int gu, gv;
    if (!GridPixel(k, grid, o.integral_scale, cloud.points[i], &gu, &gv)) continue;
    cell[i] = gv * grid.grid_width + gu;
    zsum[cell[i]] += cloud.points[i].z();
    ++zn[cell[i]];
    on_grid.push_back(static_cast<int>(i));
  }
  SetGridDepth(zsum, zn, &grid);
  if (on_grid.empty()) return out;
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<size_t> pick(0, on_grid.size() - 1);
  std::vector<uint8_t> in_window(zsum.size(), 0);
  for (int p = 0; p < o.patches_per_view; ++p) {
    const int c = cell[on_grid[pick(rng)]];
    const int gu = c % grid.grid_width, gv = c / grid.grid_width;
    const PoolWindow w = WindowAt(grid, gu, gv, grid.grid_depth[c], o.window_m);
    out.windows.push_back(w);
    for (int y = std::max(0, w.v0); y <= std::min(grid.grid_height - 1, w.v1); ++y)
      for (int x = std::max(0, w.u0); x <= std::min(grid.grid_width - 1, w.u1); ++x)
        in_window[size_t(y) * grid.grid_width + x] = 1;
  }
  std::vector<int> described;
  for (int i : on_grid)
    if (in_window[cell[i]]) described.push_back(i);
  SP_ASSIGN_OR_RETURN(out.d.cshot,
                      ComputeCshotAt(cloud, described, CshotOptions{o.cshot_radius_m, 1}));
  out.d.cloud.points.reserve(described.size());
  for (int i : described) {
    out.d.cloud.points.push_back(cloud.points[i]);
    out.d.cloud.colors.push_back(cloud.colors[i]);
    out.d.cloud.normals.push_back(cloud.normals[i]);
  }
  for (int r = 0; r < out.d.cshot.count; ++r)
    if (out.d.cshot.valid[r]) out.codebook_rows.push_back(r);
  std::shuffle(out.codebook_rows.begin(), out.codebook_rows.end(), rng);
  if (static_cast<int>(out.codebook_rows.size()) > codebook_per_view)
    out.codebook_rows.resize(codebook_per_view);
  out.d.ms = MsSince(t0);
  return out;
}

// Passes a progress line on when there is a progress callback.
void Say(const std::function<void(const std::string&)>& progress, const std::string& line) {
  if (progress) progress(line);
}

// The pixels a training view is described at: with depth, of its object (class 0: any).
std::vector<uint8_t> ViewMask(const MidlevelTrainingView& v) {
  std::vector<uint8_t> m(v.frame.depth.size(), 0);
  for (size_t i = 0; i < m.size(); ++i) {
    m[i] = v.frame.depth.data[i] > 0 &&
           (v.class_id == 0 || (v.labels.size() == m.size() && v.labels.data[i] == v.class_id));
  }
  return m;
}

// Pass 1, one view per thread: each view's windows and descriptors (SampleView).
absl::StatusOr<std::vector<ViewSample>> SampleViews(
    int num_views,
    const std::function<absl::StatusOr<MidlevelTrainingView>(int)>& get,
    const MidlevelOptions& o,
    int threads,
    const std::function<void(const std::string&)>& progress) {
  const int per_view = (o.codebook_samples + num_views - 1) / num_views;
  std::vector<ViewSample> views(num_views);
  std::vector<absl::Status> errors(num_views);
  int done = 0;
#pragma omp parallel for num_threads(threads) schedule(dynamic, 1)
  for (int i = 0; i < num_views; ++i) {
    absl::StatusOr<MidlevelTrainingView> v = get(i);
    absl::StatusOr<ViewSample> vs =
        v.ok() ? SampleView(*v, ViewMask(*v), o, per_view, SplitMix(o.seed ^ SplitMix(uint64_t(i))))
               : absl::StatusOr<ViewSample>(v.status());
    if (vs.ok()) {
      views[i] = std::move(*vs);
    } else {
      errors[i] = vs.status();
    }
#pragma omp critical(midlevel_training_progress)
    {
      ++done;
      if (done % 20 == 0 || done == num_views)
        Say(progress, absl::StrCat("descriptors: view ", done, "/", num_views));
    }
  }
  for (const auto& e : errors) SP_RETURN_IF_ERROR(e);
  return views;
}

// The colour and shape CSHOT rows the views sampled for the codebooks, in view order.
void CodebookRows(const std::vector<ViewSample>& views,
                  std::vector<float>* color_rows,
                  std::vector<float>* shape_rows) {
  for (const ViewSample& v : views) {
    for (int r : v.codebook_rows) {
      color_rows->insert(color_rows->end(),
                         &v.d.cshot.color[size_t(r) * CshotDescriptors::kColorDim],
                         &v.d.cshot.color[size_t(r + 1) * CshotDescriptors::kColorDim]);
      shape_rows->insert(shape_rows->end(),
                         &v.d.cshot.shape[size_t(r) * CshotDescriptors::kShapeDim],
                         &v.d.cshot.shape[size_t(r + 1) * CshotDescriptors::kShapeDim]);
    }
  }
}

// Pass 2, one view per thread: the windows of pass 1 pooled as at test time, as patches.
absl::Status PoolViews(std::vector<ViewSample>* views_in,
                       const MidlevelModel& model,
                       int threads,
                       std::vector<SparseFeature>* features,
                       std::vector<int>* labels,
                       MidlevelTrainingReport* rep) {
  std::vector<ViewSample>& views = *views_in;
  const MidlevelOptions& o = model.options;
  const int num_views = static_cast<int>(views.size());
  const int cpr = model.codes_per_region();
  std::vector<std::vector<SparseFeature>> per_view_features(num_views);
  std::vector<uint8_t> pooled(num_views, 0);  // views with a pooling point
  std::vector<absl::Status> errors(num_views);
#pragma omp parallel for num_threads(threads) schedule(dynamic, 1)
  for (int i = 0; i < num_views; ++i) {
    ViewSample& v = views[i];
    if (v.d.cshot.count == 0) continue;
    Frame f;
    f.intrinsics = v.intrinsics;
    absl::StatusOr<MidlevelScene> s = BuildMidlevelScene(f, v.d, model);
    if (!s.ok()) {
      errors[i] = s.status();
      continue;
    }
    v.d = {};
    if (s->points.empty()) continue;
    pooled[i] = 1;
    const SparseIntegralImages ii = SparseIntegralImages::Build(
        s->points, s->grid_width, s->grid_height, MaxHalfSize(*s, o.window_m));
    SparseCounts counts;
    for (const PoolWindow& w : v.windows) {
      ii.Pool(w, &counts);
      if (counts.empty()) continue;
      per_view_features[i].push_back(NormalisePooled(counts, cpr));
    }
  }
  for (const auto& e : errors) SP_RETURN_IF_ERROR(e);
  for (int i = 0; i < num_views; ++i) {
    if (!pooled[i]) continue;
    ++rep->views;
    for (auto& f : per_view_features[i]) {
      features->push_back(std::move(f));
      labels->push_back(views[i].class_id);
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<MidlevelModel> TrainMidlevel(
    int num_views,
    const std::function<absl::StatusOr<MidlevelTrainingView>(int)>& get,
    const MidlevelOptions& o,
    int threads,
    const std::function<void(const std::string&)>& progress,
    MidlevelTrainingReport* report) {
  SP_RETURN_IF_ERROR(o.Validate());
  if (num_views < 1) return absl::InvalidArgumentError("midlevel training needs at least one view");
  if (threads < 1) return absl::InvalidArgumentError("threads must be >= 1");
  MidlevelTrainingReport rep;
  auto t = Now();
  SP_ASSIGN_OR_RETURN(std::vector<ViewSample> views,
                      SampleViews(num_views, get, o, threads, progress));
  rep.descriptor_s = MsSince(t) / 1e3;
  std::vector<float> color_rows, shape_rows;
  CodebookRows(views, &color_rows, &shape_rows);
  if (color_rows.empty())
    return absl::InvalidArgumentError("midlevel training: no view produced a CSHOT descriptor");

  t = Now();
  MidlevelModel model;
  model.options = o;
  CodebookOptions co;
  co.codewords = o.codewords;
  co.seed = o.seed;
  SP_ASSIGN_OR_RETURN(model.color, Codebook::Train(color_rows, CshotDescriptors::kColorDim, co));
  co.seed = o.seed + 1;
  SP_ASSIGN_OR_RETURN(model.shape, Codebook::Train(shape_rows, CshotDescriptors::kShapeDim, co));
  rep.codebook_s = MsSince(t) / 1e3;
  rep.color_codewords = model.color.size();
  rep.shape_codewords = model.shape.size();
  Say(progress,
      absl::StrCat("codebooks: ", model.color.size(), " colour and ", model.shape.size(),
                   " shape codewords from ", color_rows.size() / CshotDescriptors::kColorDim,
                   " descriptors in ", rep.codebook_s, " s"));
  color_rows = {};
  shape_rows = {};

  t = Now();
  std::vector<SparseFeature> features;
  std::vector<int> labels;
  SP_RETURN_IF_ERROR(PoolViews(&views, model, threads, &features, &labels, &rep));
  Say(progress, absl::StrCat("patches: ", features.size(), " from ", rep.views, " views"));
  rep.patches = static_cast<int>(features.size());
  rep.patches_s = MsSince(t) / 1e3;

  t = Now();
  Say(progress, absl::StrCat("SVM: ", features.size(), " patches of dim ", model.feature_dim()));
  SP_ASSIGN_OR_RETURN(model.svm,
                      LinearClassifier::Train(features, labels, model.feature_dim(), o.svm));
  rep.svm_s = MsSince(t) / 1e3;
  rep.classes = static_cast<int>(model.svm.classes().size());
  int right = 0;
  for (size_t i = 0; i < features.size(); ++i) right += model.svm.Predict(features[i]) == labels[i];
  rep.train_accuracy = features.empty() ? 0.0 : double(right) / features.size();
  Say(progress, absl::StrCat("SVM: ", rep.classes, " classes in ", rep.svm_s,
                             " s, training accuracy ", rep.train_accuracy));
  SP_RETURN_IF_ERROR(model.Validate());
  if (report) *report = rep;
  return model;
}

}  // namespace scenepose
