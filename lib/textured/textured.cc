#include "textured/textured.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <numeric>
#include <opencv2/features2d.hpp>
#include <opencv2/flann.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "core/timing.h"
#include "geometry/depth_cloud.h"

namespace scenepose {

absl::Status SiftOptions::Validate() const {
  if (max_features < 0) return absl::InvalidArgumentError("sift max_features must be >= 0");
  if (octave_layers < 1 || octave_layers > 10)
    return absl::InvalidArgumentError("sift octave_layers must be in [1, 10]");
  if (!(contrast_threshold > 0) || !(edge_threshold > 0) || !(sigma > 0)) {
    return absl::InvalidArgumentError(
        "sift contrast_threshold, edge_threshold and sigma must be > 0");
  }
  return absl::OkStatus();
}

absl::Status MatchOptions::Validate() const {
  if (!(ratio > 0 && ratio <= 1))
    return absl::InvalidArgumentError(
        absl::StrCat("match ratio ", ratio, "; expected (0, 1] (1 = no ratio test)"));
  if (!(ratio_distinct_m >= 0) || !std::isfinite(ratio_distinct_m))
    return absl::InvalidArgumentError("match ratio_distinct_m must be >= 0");
  if (ratio_neighbours < 2 || ratio_neighbours > 64)
    return absl::InvalidArgumentError("match ratio_neighbours must be in [2, 64]");
  if (kd_trees < 1 || kd_trees > 64)
    return absl::InvalidArgumentError("match kd_trees must be in [1, 64]");
  if (checks < 1) return absl::InvalidArgumentError("match checks must be >= 1");
  if (shared_neighbours < 2 || shared_neighbours > 256)
    return absl::InvalidArgumentError("match shared_neighbours must be in [2, 256]");
  if (shared_checks < 1) return absl::InvalidArgumentError("match shared_checks must be >= 1");
  return absl::OkStatus();
}

absl::Status CombineOptions::Validate() const {
  if (!(merge_agreement > 0 && merge_agreement <= 1))
    return absl::InvalidArgumentError("combine merge_agreement must be in (0, 1]");
  if (!(overlap_fraction > 0 && overlap_fraction <= 1))
    return absl::InvalidArgumentError("combine overlap_fraction must be in (0, 1]");
  if (!(box_shrink > 0 && box_shrink <= 1))
    return absl::InvalidArgumentError("combine box_shrink must be in (0, 1]");
  return absl::OkStatus();
}

absl::Status TexturedOptions::Validate() const {
  SP_RETURN_IF_ERROR(plane.Validate());
  SP_RETURN_IF_ERROR(sift.Validate());
  SP_RETURN_IF_ERROR(match.Validate());
  SP_RETURN_IF_ERROR(mean_shift.Validate());
  SP_RETURN_IF_ERROR(sorsac.Validate());
  SP_RETURN_IF_ERROR(combine.Validate());
  if (!(score.half_score_inliers > 0))
    return absl::InvalidArgumentError("score half_score_inliers must be > 0");
  return absl::OkStatus();
}

// ---------------------------------------------------------------------------------------------
// SIFT in the mask, lifted to 3-D.

absl::StatusOr<Features3d> ExtractFeatures3d(const Frame& frame,
                                             const std::vector<uint8_t>& mask,
                                             const SiftOptions& o) {
  SP_RETURN_IF_ERROR(o.Validate());
  const int w = frame.intrinsics.width, h = frame.intrinsics.height;
  if (frame.color.width != w || frame.color.height != h || frame.color.empty()) {
    return absl::InvalidArgumentError(
        "the textured pipeline needs a colour image registered to the depth image");
  }
  if (frame.depth.width != w || frame.depth.height != h)
    return absl::InvalidArgumentError("depth differs in size from the intrinsics");
  if (!mask.empty() && mask.size() != size_t(w) * h)
    return absl::InvalidArgumentError("mask differs in size from the frame");
  // Region to run SIFT on: the mask's bounding box plus a margin for the DoG support.
  int x0 = 0, y0 = 0, x1 = w, y1 = h;
  if (!mask.empty() && o.crop_to_mask) {
    x0 = w, y0 = h, x1 = 0, y1 = 0;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        if (mask[size_t(y) * w + x]) {
          x0 = std::min(x0, x), x1 = std::max(x1, x + 1);
          y0 = std::min(y0, y), y1 = std::max(y1, y + 1);
        }
    if (x1 <= x0) return Features3d{};
    constexpr int kMargin = 16;
    x0 = std::max(0, x0 - kMargin), y0 = std::max(0, y0 - kMargin);
    x1 = std::min(w, x1 + kMargin), y1 = std::min(h, y1 + kMargin);
  }
  const int cw = x1 - x0, ch = y1 - y0;
  cv::Mat grey(ch, cw, CV_8UC1), cmask;
  for (int y = 0; y < ch; ++y) {
    for (int x = 0; x < cw; ++x) {
      const Rgb8& c = frame.color.at(x + x0, y + y0);
      grey.at<uint8_t>(y, x) =
          static_cast<uint8_t>((299 * c.r + 587 * c.g + 114 * c.b + 500) / 1000);
    }
  }
  if (!mask.empty()) {
    cmask.create(ch, cw, CV_8UC1);
    for (int y = 0; y < ch; ++y)
      for (int x = 0; x < cw; ++x)
        cmask.at<uint8_t>(y, x) = mask[size_t(y + y0) * w + x + x0] ? 255 : 0;
  }
  auto sift = cv::SIFT::create(o.max_features, o.octave_layers, o.contrast_threshold,
                               o.edge_threshold, o.sigma);
  std::vector<cv::KeyPoint> kps;
  cv::Mat desc;
  sift->detectAndCompute(grey, cmask, kps, desc);
  Features3d out;
  out.points.reserve(kps.size());
  out.pixels.reserve(kps.size());
  out.descriptors.reserve(kps.size() * Features3d::kDim);
  for (size_t i = 0; i < kps.size(); ++i) {
    const float u = kps[i].pt.x + x0, v = kps[i].pt.y + y0;
    const int ui = static_cast<int>(std::lround(u)), vi = static_cast<int>(std::lround(v));
    if (ui < 0 || vi < 0 || ui >= w || vi >= h) continue;
    const float z = frame.depth.at(ui, vi);
    if (!(z > 0) || !std::isfinite(z)) continue;
    if (!mask.empty() && !mask[size_t(vi) * w + ui]) continue;
    out.points.push_back(frame.intrinsics.BackProject(u, v, z).cast<float>());
    out.pixels.emplace_back(u, v);
    const float* d = desc.ptr<float>(static_cast<int>(i));
    out.descriptors.insert(out.descriptors.end(), d, d + Features3d::kDim);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Models and their FLANN indices.

struct TexturedModel::Index {
  cv::Mat data;  // n x 128 float, owned (the index refers to it)
  std::unique_ptr<cv::flann::Index> index;
};

TexturedModel::TexturedModel() = default;
TexturedModel::~TexturedModel() = default;
TexturedModel::TexturedModel(TexturedModel&&) noexcept = default;
TexturedModel& TexturedModel::operator=(TexturedModel&&) noexcept = default;

namespace {

// OpenCV 4.6's FLANN draws its kd-tree splits from cv::theRNG(), the calling thread's own
// generator (not the C library's rand(), unless built with OPENCV_FLANN_USE_STD_RAND), so its
// state is whatever this thread drew before. Seed it per index for the build and give the
// thread its generator back afterwards.
std::unique_ptr<cv::flann::Index> BuildIndex(const cv::Mat& data, int kd_trees, uint64_t seed) {
  const cv::RNG thread_rng = cv::theRNG();
  cv::theRNG() = cv::RNG(seed);
  auto index = std::make_unique<cv::flann::Index>(data, cv::flann::KDTreeIndexParams(kd_trees),
                                                  cvflann::FLANN_DIST_L2);
  cv::theRNG() = thread_rng;
  return index;
}

// knnSearch of `q`'s rows on up to `threads` threads, each on its own block of rows.
void Search(cv::flann::Index& index,
            const cv::Mat& q,
            int k,
            int checks,
            int threads,
            cv::Mat* nn,
            cv::Mat* dist) {
  nn->create(q.rows, k, CV_32S);
  dist->create(q.rows, k, CV_32F);
  const int blocks = std::max(1, std::min(threads, q.rows / 64));
#pragma omp parallel for num_threads(blocks) schedule(static, 1)
  for (int b = 0; b < blocks; ++b) {
    const int r0 = static_cast<int>(int64_t(q.rows) * b / blocks),
              r1 = static_cast<int>(int64_t(q.rows) * (b + 1) / blocks);
    if (r1 <= r0) continue;
    cv::Mat nb = nn->rowRange(r0, r1), db = dist->rowRange(r0, r1);
    index.knnSearch(q.rowRange(r0, r1), nb, db, k, cv::flann::SearchParams(checks));
  }
}

}  // namespace

absl::StatusOr<TexturedModel> TexturedModel::Build(std::vector<TexturedObjectModel> objects,
                                                   const MatchOptions& o) {
  SP_RETURN_IF_ERROR(o.Validate());
  std::set<int> ids;
  TexturedModel m;
  size_t rows = 0;
  for (auto& obj : objects) {
    const Features3d& f = obj.features;
    if (!ids.insert(obj.id).second)
      return absl::InvalidArgumentError(
          absl::StrCat("textured model: object ", obj.id, " appears twice"));
    if (f.size() < 4)
      return absl::InvalidArgumentError(absl::StrCat("textured model: object ", obj.id, " has ",
                                                     f.size(), " features; need >= 4"));
    if (f.descriptors.size() != f.size() * Features3d::kDim) {
      return absl::InvalidArgumentError(
          absl::StrCat("textured model: object ", obj.id, " has ", f.descriptors.size(),
                       " descriptor values for ", f.size(), " features"));
    }
    for (float v : f.descriptors)
      if (!std::isfinite(v))
        return absl::InvalidArgumentError(
            absl::StrCat("textured model: object ", obj.id, " has non-finite descriptors"));
    for (const auto& p : f.points)
      if (!p.allFinite())
        return absl::InvalidArgumentError(
            absl::StrCat("textured model: object ", obj.id, " has non-finite points"));
    if (!(obj.extent.min.array() <= obj.extent.max.array()).all()) {
      return absl::InvalidArgumentError(
          absl::StrCat("textured model: object ", obj.id, " has an empty extent"));
    }
    rows += f.size();
  }
  if (rows > size_t(std::numeric_limits<int>::max()))
    return absl::InvalidArgumentError("textured model: too many features for one index");
  if (o.one_index) {
    auto idx = std::make_unique<Index>();
    idx->data = cv::Mat(static_cast<int>(rows), Features3d::kDim, CV_32F);
    int at = 0;
    for (size_t oi = 0; oi < objects.size(); ++oi) {
      const Features3d& f = objects[oi].features;
      std::memcpy(idx->data.ptr<float>(at), f.descriptors.data(),
                  f.descriptors.size() * sizeof(float));
      m.first_row_.push_back(at);
      m.owner_.insert(m.owner_.end(), f.size(), static_cast<int>(oi));
      at += static_cast<int>(f.size());
    }
    idx->index = BuildIndex(idx->data, o.kd_trees, 0x5348415245ull);  // "SHARE"
    m.shared_ = std::move(idx);
  } else {
    for (const auto& obj : objects) {
      const Features3d& f = obj.features;
      auto idx = std::make_unique<Index>();
      idx->data = cv::Mat(static_cast<int>(f.size()), Features3d::kDim, CV_32F);
      std::memcpy(idx->data.ptr<float>(0), f.descriptors.data(),
                  f.descriptors.size() * sizeof(float));
      idx->index =
          BuildIndex(idx->data, o.kd_trees, static_cast<uint64_t>(obj.id) * 2654435761ull + 1ull);
      m.indices_.push_back(std::move(idx));
    }
  }
  m.objects_ = std::move(objects);
  return m;
}

const TexturedObjectModel* TexturedModel::Find(int id) const {
  for (const auto& o : objects_)
    if (o.id == id) return &o;
  return nullptr;
}

TexturedModel::Matches TexturedModel::Match(size_t index,
                                            const Features3d& scene,
                                            const MatchOptions& o) const {
  return Match(std::vector<size_t>{index}, scene, o).front();
}

// Per-object index: the paper's matching, one search per object.
TexturedModel::Matches TexturedModel::MatchOwn(size_t index,
                                               const Features3d& scene,
                                               const MatchOptions& o,
                                               int threads) const {
  Matches out;
  if (index >= indices_.size() || scene.size() == 0) return out;
  Index& idx = *indices_[index];
  const std::vector<Vec3f>& where = objects_[index].features.points;
  const bool ratio = o.ratio < 1.0 && idx.data.rows >= 2;
  const int k =
      !ratio ? 1 : std::min(idx.data.rows, o.ratio_distinct_m > 0 ? o.ratio_neighbours : 2);
  const cv::Mat q(static_cast<int>(scene.size()), Features3d::kDim, CV_32F,
                  const_cast<float*>(scene.descriptors.data()));
  cv::Mat nn, dist;
  Search(*idx.index, q, k, o.checks, threads, &nn, &dist);
  const double r2 = o.ratio * o.ratio;  // FLANN L2 returns squared distances
  const float distinct2 = static_cast<float>(o.ratio_distinct_m * o.ratio_distinct_m);
  for (int i = 0; i < q.rows; ++i) {
    const int j = nn.at<int>(i, 0);
    if (j < 0 || j >= idx.data.rows) continue;
    if (ratio) {
      int second = -1;  // the nearest neighbour that is another physical point
      for (int c = 1; c < k && second < 0; ++c) {
        const int jc = nn.at<int>(i, c);
        if (jc >= 0 && jc < idx.data.rows && (where[jc] - where[j]).squaredNorm() > distinct2)
          second = c;
      }
      if (second > 0 && !(dist.at<float>(i, 0) < r2 * dist.at<float>(i, second))) continue;
    }
    out.emplace_back(i, j);
  }
  return out;
}

std::vector<TexturedModel::Matches> TexturedModel::Match(const std::vector<size_t>& objects,
                                                         const Features3d& scene,
                                                         const MatchOptions& o,
                                                         int threads) const {
  std::vector<Matches> out(objects.size());
  threads = std::max(1, threads);
  if (scene.size() == 0) return out;
  if (!shared_) {
    for (size_t k = 0; k < objects.size(); ++k) out[k] = MatchOwn(objects[k], scene, o, threads);
    return out;
  }
  // One search over all objects; then, per object among each feature's neighbours, the
  // per-object ratio test on that object's neighbours in distance order.
  std::vector<int> slot(objects_.size(), -1);  // object index -> position in `objects`
  for (size_t k = 0; k < objects.size(); ++k)
    if (objects[k] < objects_.size()) slot[objects[k]] = static_cast<int>(k);
  const int rows = shared_->data.rows;
  const bool ratio = o.ratio < 1.0;
  const int k = std::min(rows, o.shared_neighbours);
  const cv::Mat q(static_cast<int>(scene.size()), Features3d::kDim, CV_32F,
                  const_cast<float*>(scene.descriptors.data()));
  cv::Mat nn, dist;
  Search(*shared_->index, q, k, o.shared_checks, threads, &nn, &dist);
  const double r2 = o.ratio * o.ratio;
  const float distinct2 = static_cast<float>(o.ratio_distinct_m * o.ratio_distinct_m);
  std::vector<int> first(objects_.size(), -1), second(objects_.size(), -1), seen;
  for (int i = 0; i < q.rows; ++i) {
    seen.clear();
    const int* ni = nn.ptr<int>(i);
    const float* di = dist.ptr<float>(i);
    int found = 0;  // neighbours FLANN returned (it pads with -1 when the index is small)
    for (int c = 0; c < k; ++c) {
      const int r = ni[c];
      if (r < 0 || r >= rows) break;
      found = c + 1;
      const int ob = owner_[r];
      if (slot[ob] < 0) continue;
      if (first[ob] < 0) {
        first[ob] = c;
        seen.push_back(ob);
      } else if (second[ob] < 0 && ratio) {
        const int j0 = ni[first[ob]] - first_row_[ob], jc = r - first_row_[ob];
        const auto& where = objects_[ob].features.points;
        if ((where[jc] - where[j0]).squaredNorm() > distinct2) second[ob] = c;
      }
    }
    for (int ob : seen) {
      const int c0 = first[ob], c1 = second[ob];
      bool keep = true;
      if (ratio) {
        // The object's second distinct neighbour, or, when it is not among the k fetched, a
        // lower bound on its distance: the k-th neighbour's (none when the index ran out).
        if (c1 >= 0)
          keep = di[c0] < r2 * di[c1];
        else if (found == k && k < rows)
          keep = di[c0] < r2 * di[k - 1];
      }
      if (keep) out[slot[ob]].emplace_back(i, ni[c0] - first_row_[ob]);
      first[ob] = second[ob] = -1;
    }
  }
  return out;
}

namespace {
constexpr char kMagic[4] = {'S', 'P', 'T', 'X'};
constexpr uint32_t kVersion = 1;
constexpr uint32_t kMaxObjects = 100000, kMaxFeatures = 5000000;
}  // namespace

absl::Status TexturedModel::Save(const std::string& path) const {
  std::ofstream f(path, std::ios::binary);
  if (!f) return absl::InternalError("cannot write " + path);
  const uint32_t n = static_cast<uint32_t>(objects_.size());
  f.write(kMagic, 4);
  f.write(reinterpret_cast<const char*>(&kVersion), 4);
  f.write(reinterpret_cast<const char*>(&n), 4);
  for (const auto& o : objects_) {
    const int32_t id = o.id;
    const uint32_t count = static_cast<uint32_t>(o.features.size());
    f.write(reinterpret_cast<const char*>(&id), 4);
    f.write(reinterpret_cast<const char*>(&count), 4);
    f.write(reinterpret_cast<const char*>(o.extent.min.data()), 12);
    f.write(reinterpret_cast<const char*>(o.extent.max.data()), 12);
    for (const auto& p : o.features.points) f.write(reinterpret_cast<const char*>(p.data()), 12);
    f.write(reinterpret_cast<const char*>(o.features.descriptors.data()),
            static_cast<std::streamsize>(o.features.descriptors.size() * sizeof(float)));
  }
  if (!f) return absl::InternalError("error writing " + path);
  return absl::OkStatus();
}

absl::StatusOr<TexturedModel> TexturedModel::Load(const std::string& path, const MatchOptions& o) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    return absl::NotFoundError("textured model " + path + " is missing");
  const uint64_t bytes = std::filesystem::file_size(path, ec);
  std::ifstream f(path, std::ios::binary);
  char magic[4] = {};
  uint32_t version = 0, n = 0;
  f.read(magic, 4);
  f.read(reinterpret_cast<char*>(&version), 4);
  f.read(reinterpret_cast<char*>(&n), 4);
  if (!f || std::memcmp(magic, kMagic, 4) != 0 || version != kVersion) {
    return absl::InvalidArgumentError("textured model " + path +
                                      ": not a scenepose textured model (magic SPTX, version 1)");
  }
  if (n == 0 || n > kMaxObjects)
    return absl::InvalidArgumentError(absl::StrCat("textured model ", path, ": ", n, " objects"));
  uint64_t at = 12;
  std::vector<TexturedObjectModel> objects(n);
  for (auto& obj : objects) {
    int32_t id = 0;
    uint32_t count = 0;
    f.read(reinterpret_cast<char*>(&id), 4);
    f.read(reinterpret_cast<char*>(&count), 4);
    f.read(reinterpret_cast<char*>(obj.extent.min.data()), 12);
    f.read(reinterpret_cast<char*>(obj.extent.max.data()), 12);
    at += 32;
    const uint64_t need = uint64_t(count) * (12 + 4 * Features3d::kDim);
    if (!f || count > kMaxFeatures || at + need > bytes) {
      return absl::InvalidArgumentError(
          absl::StrCat("textured model ", path, " is truncated or its header is corrupt (object ",
                       id, ", ", count, " features)"));
    }
    obj.id = id;
    obj.features.points.resize(count);
    for (auto& p : obj.features.points) f.read(reinterpret_cast<char*>(p.data()), 12);
    obj.features.descriptors.resize(size_t(count) * Features3d::kDim);
    f.read(reinterpret_cast<char*>(obj.features.descriptors.data()),
           static_cast<std::streamsize>(obj.features.descriptors.size() * 4));
    at += need;
    if (!f) return absl::InvalidArgumentError("textured model " + path + " is truncated");
  }
  if (at != bytes)
    return absl::InvalidArgumentError(
        absl::StrCat("textured model ", path, ": ", bytes - at, " trailing bytes"));
  auto m = Build(std::move(objects), o);
  if (!m.ok()) return absl::InvalidArgumentError(absl::StrCat(path, ": ", m.status().message()));
  return m;
}

// ---------------------------------------------------------------------------------------------
// Eq. 1 mask.

absl::StatusOr<std::vector<uint8_t>> SupportPlaneMask(
    const OrganizedCloud& cloud,
    const SupportPlaneOptions& o,
    bool* found,
    const std::optional<SupportWorkspaceOptions>& support) {
  std::vector<Vec3f> pts;
  std::vector<int> pix;
  pts.reserve(cloud.points.size());
  for (size_t i = 0; i < cloud.points.size(); ++i) {
    if (!cloud.valid(i)) continue;
    pts.push_back(cloud.points[i]);
    pix.push_back(static_cast<int>(i));
  }
  std::vector<uint8_t> mask(cloud.points.size(), 0);
  SP_ASSIGN_OR_RETURN(SupportPlaneResult plane, FindSupportPlane(pts, o));
  if (found) *found = plane.found;
  if (support) {
    const SupportOutline outline = SupportOutline::Of(plane, pts, o.inlier_distance_m);
    for (int i : plane.kept)
      if (outline.Contains(pts[i], o.keep_above_m, *support)) mask[pix[i]] = 1;
    return mask;
  }
  for (int i : plane.kept) mask[pix[i]] = 1;  // all points when no plane was found
  return mask;
}

// ---------------------------------------------------------------------------------------------
// Pose combination.

namespace {

Eigen::Vector3f BoxCentre(const Box3& b) { return 0.5f * (b.min + b.max); }

// Fraction of `pts` (object frame of A, posed by pa) inside B's box (posed by pb, shrunk).
double InsideFraction(const std::vector<Vec3f>& pts,
                      const Eigen::Isometry3d& pa,
                      const Box3& box_b,
                      const Eigen::Isometry3d& pb,
                      double shrink) {
  if (pts.empty()) return 0.0;
  const Eigen::Isometry3d b_from_a = pb.inverse() * pa;
  const Eigen::Vector3f c = BoxCentre(box_b), half = 0.5f * shrink * (box_b.max - box_b.min);
  const size_t step = std::max<size_t>(1, pts.size() / 300);
  int inside = 0, total = 0;
  for (size_t i = 0; i < pts.size(); i += step) {
    const Eigen::Vector3f q = (b_from_a * pts[i].cast<double>()).cast<float>() - c;
    ++total;
    if ((q.array().abs() <= half.array()).all()) ++inside;
  }
  return static_cast<double>(inside) / total;
}

// Re-estimate on every consistent pair of the merged set (Alg. 1's final estimation).
void Refit(TexturedHypothesis* h, const HypothesisPoints& p, const SorsacOptions& s) {
  const PoseFit fit = RefinePose(p.model, p.scene, h->pose, s);
  if (!fit.found) return;
  h->pose = fit.pose;
  h->inliers = static_cast<int>(fit.inliers.size());
  h->mean_residual_m = fit.mean_residual_m;
}

}  // namespace

std::vector<TexturedHypothesis> CombineHypotheses(std::vector<TexturedHypothesis> hyps,
                                                  std::vector<HypothesisPoints> pairs,
                                                  const TexturedModel& model,
                                                  const TexturedOptions& o) {
  const double agree_m = 2.0 * o.sorsac.epsilon_m;
  // 1) One instance split over clusters: merge same-object hypotheses whose inliers agree.
  bool merged = true;
  while (merged) {
    merged = false;
    std::vector<size_t> order(hyps.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(),
                     [&](size_t a, size_t b) { return hyps[a].inliers > hyps[b].inliers; });
    for (size_t ia = 0; ia < order.size() && !merged; ++ia) {
      for (size_t ib = ia + 1; ib < order.size() && !merged; ++ib) {
        const size_t a = order[ia], b = order[ib];
        if (hyps[a].object_id != hyps[b].object_id) continue;
        auto agrees = [&](size_t x, size_t y) {  // y's pairs under x's pose
          int n = 0;
          for (size_t i = 0; i < pairs[y].model.size(); ++i)
            if ((hyps[x].pose * pairs[y].model[i].cast<double>() - pairs[y].scene[i].cast<double>())
                    .norm() < agree_m)
              ++n;
          return pairs[y].model.empty() ? 0.0 : static_cast<double>(n) / pairs[y].model.size();
        };
        if (agrees(a, b) < o.combine.merge_agreement && agrees(b, a) < o.combine.merge_agreement)
          continue;
        pairs[a].model.insert(pairs[a].model.end(), pairs[b].model.begin(), pairs[b].model.end());
        pairs[a].scene.insert(pairs[a].scene.end(), pairs[b].scene.begin(), pairs[b].scene.end());
        hyps[a].matches += hyps[b].matches;
        hyps[a].scene_features.insert(hyps[a].scene_features.end(), hyps[b].scene_features.begin(),
                                      hyps[b].scene_features.end());
        Refit(&hyps[a], pairs[a], o.sorsac);
        hyps.erase(hyps.begin() + static_cast<long>(b));
        pairs.erase(pairs.begin() + static_cast<long>(b));
        merged = true;
      }
    }
  }
  // 2) Hypotheses that occupy the same space cannot both be right: keep more inliers.
  std::vector<size_t> order(hyps.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    if (hyps[a].inliers != hyps[b].inliers) return hyps[a].inliers > hyps[b].inliers;
    return hyps[a].mean_residual_m < hyps[b].mean_residual_m;
  });
  std::vector<TexturedHypothesis> kept;
  for (size_t k : order) {
    const TexturedObjectModel* mk = model.Find(hyps[k].object_id);
    bool overlaps = false;
    for (const auto& h : kept) {
      const TexturedObjectModel* mh = model.Find(h.object_id);
      if (mk == nullptr || mh == nullptr) continue;
      const double f1 = InsideFraction(mk->features.points, hyps[k].pose, mh->extent, h.pose,
                                       o.combine.box_shrink);
      const double f2 = InsideFraction(mh->features.points, h.pose, mk->extent, hyps[k].pose,
                                       o.combine.box_shrink);
      if (std::max(f1, f2) > o.combine.overlap_fraction) {
        overlaps = true;
        break;
      }
    }
    if (!overlaps) kept.push_back(std::move(hyps[k]));
  }
  return kept;
}

// ---------------------------------------------------------------------------------------------
// The pipeline.

namespace {

// The indices of the model's objects the request asks for (all when it names none).
std::vector<size_t> WantedObjects(const TexturedModel& model, const TexturedRequest& req) {
  std::vector<size_t> wanted;
  for (size_t oi = 0; oi < model.objects().size(); ++oi) {
    const int id = model.objects()[oi].id;
    if (req.object_ids.empty() ||
        std::find(req.object_ids.begin(), req.object_ids.end(), id) != req.object_ids.end())
      wanted.push_back(oi);
  }
  return wanted;
}

// Clusters one object's matches and fits a pose to each cluster, appending the hypotheses.
void FitObjectHypotheses(const TexturedObjectModel& obj,
                         size_t oi,
                         const TexturedModel::Matches& matches,
                         const Features3d& scene,
                         const TexturedOptions& o,
                         const TexturedRequest& req,
                         TexturedResult* out,
                         std::vector<TexturedHypothesis>* hyps,
                         std::vector<HypothesisPoints>* pairs) {
  auto t = Now();
  std::vector<Vec3f> where(matches.size());
  for (size_t i = 0; i < matches.size(); ++i) where[i] = scene.points[matches[i].first];
  const auto clusters = MeanShiftClusters(where, o.mean_shift);
  out->cluster_ms += MsSince(t);
  out->clusters += static_cast<int>(clusters.size());
  t = Now();
  for (size_t ci = 0; ci < clusters.size(); ++ci) {
    HypothesisPoints hp;
    for (int i : clusters[ci]) {
      hp.model.push_back(obj.features.points[matches[i].second]);
      hp.scene.push_back(scene.points[matches[i].first]);
    }
    const PoseFit fit =
        FitPose(hp.model, hp.scene, o.sorsac, req.sampler, req.seed + 7919 * oi + ci);
    out->iterations += fit.iterations;
    if (!fit.found) continue;
    out->iterations_accepted += fit.iterations;
    TexturedHypothesis h;
    h.object_id = obj.id;
    h.pose = fit.pose;
    h.inliers = static_cast<int>(fit.inliers.size());
    h.matches = static_cast<int>(clusters[ci].size());
    h.mean_residual_m = fit.mean_residual_m;
    for (int i : fit.inliers) h.scene_features.push_back(matches[clusters[ci][i]].first);
    hyps->push_back(std::move(h));
    pairs->push_back(std::move(hp));
  }
  out->pose_ms += MsSince(t);
}

// The detection of a kept hypothesis: its score and the box of its scene features.
Detection TexturedDetection(const TexturedHypothesis& h,
                            const Features3d& scene,
                            const TexturedOptions& o) {
  Detection d;
  d.object_id = h.object_id;
  d.pose = h.pose;
  d.inliers = h.inliers;
  d.inlier_fraction =
      h.matches > 0 ? std::min(1.0, static_cast<double>(h.inliers) / h.matches) : 0.0;
  d.fit_error_m = h.mean_residual_m;
  const double n = h.inliers;
  d.score = n / (n + o.score.half_score_inliers) *
            (1.0 - 0.5 * std::min(1.0, h.mean_residual_m / o.sorsac.epsilon_m));
  d.raw_score = d.score;
  for (int f : h.scene_features) {
    const auto& p = scene.pixels[f];
    const int u = static_cast<int>(p.x()), v = static_cast<int>(p.y());
    if (d.box.empty()) d.box = {u, v, u, v};
    d.box.x_min = std::min(d.box.x_min, u), d.box.x_max = std::max(d.box.x_max, u);
    d.box.y_min = std::min(d.box.y_min, v), d.box.y_max = std::max(d.box.y_max, v);
  }
  return d;
}

}  // namespace

absl::StatusOr<TexturedResult> RunTextured(const Frame& frame,
                                           const TexturedModel& model,
                                           const TexturedOptions& o,
                                           const TexturedRequest& req) {
  SP_RETURN_IF_ERROR(o.Validate());
  SP_RETURN_IF_ERROR(frame.Validate());
  if (frame.color.empty())
    return absl::InvalidArgumentError("the textured pipeline needs a colour image (SIFT on grey)");
  if (req.threads < 1) return absl::InvalidArgumentError("textured: threads must be >= 1");
  auto stop = [&]() { return req.cancelled && req.cancelled(); };
  TexturedResult out;
  auto t = Now();
  SP_ASSIGN_OR_RETURN(const OrganizedCloud cloud, BackProject(frame.depth, frame.intrinsics));
  SP_ASSIGN_OR_RETURN(out.mask,
                      SupportPlaneMask(cloud, o.plane, &out.plane_found, req.support_workspace));
  if (req.workspace) {
    for (size_t i = 0; i < out.mask.size(); ++i)
      if (out.mask[i] && !req.workspace->Contains(cloud.points[i])) out.mask[i] = 0;
  }
  out.plane_ms = MsSince(t);
  if (stop()) return absl::CancelledError("cancelled after the support plane");

  t = Now();
  SP_ASSIGN_OR_RETURN(Features3d scene, ExtractFeatures3d(frame, out.mask, o.sift));
  out.scene_features = static_cast<int>(scene.size());
  out.sift_ms = MsSince(t);
  if (stop()) return absl::CancelledError("cancelled after SIFT");

  const std::vector<size_t> wanted = WantedObjects(model, req);
  t = Now();
  const std::vector<TexturedModel::Matches> all = model.Match(wanted, scene, o.match, req.threads);
  out.match_ms = MsSince(t);
  if (stop()) return absl::CancelledError("cancelled after matching");

  std::vector<TexturedHypothesis> hyps;
  std::vector<HypothesisPoints> pairs;
  for (size_t w = 0; w < wanted.size(); ++w) {
    const size_t oi = wanted[w];
    const TexturedObjectModel& obj = model.objects()[oi];
    const TexturedModel::Matches& matches = all[w];
    out.matches += static_cast<int>(matches.size());
    if (matches.size() < 4) continue;
    FitObjectHypotheses(obj, oi, matches, scene, o, req, &out, &hyps, &pairs);
    if (stop()) return absl::CancelledError("cancelled during pose estimation");
  }
  out.hypotheses = static_cast<int>(hyps.size());
  t = Now();
  std::vector<TexturedHypothesis> kept =
      CombineHypotheses(std::move(hyps), std::move(pairs), model, o);
  out.combine_ms = MsSince(t);
  for (const auto& h : kept) out.detections.push_back(TexturedDetection(h, scene, o));
  std::stable_sort(out.detections.begin(), out.detections.end(),
                   [](const Detection& a, const Detection& b) { return a.score > b.score; });
  return out;
}

}  // namespace scenepose
