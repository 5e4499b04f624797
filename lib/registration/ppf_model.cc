#include "registration/ppf_model.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <random>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "geometry/voxel_grid.h"

namespace scenepose {
namespace {

constexpr char kMagic[8] = {'S', 'P', 'P', 'P', 'F', 'M', '0', '1'};
constexpr uint32_t kVersion = 1;
constexpr float kTwoPi = 6.28318530718f;

/// acos on [-1, 1] by Abramowitz and Stegun 4.4.46 (absolute error below 2e-7 rad, far below
/// a 12-degree bin); libm's acos / atan2 were a fifth of the voting time.
float FastAcos(float x) {
  x = std::clamp(x, -1.0f, 1.0f);
  const float a = std::abs(x);
  const float p =
      1.5707963050f +
      a * (-0.2145988016f +
           a * (0.0889789874f +
                a * (-0.0501743046f +
                     a * (0.0308918810f +
                          a * (-0.0170881256f + a * (0.0066700901f - 0.0012624911f * a))))));
  const float r = std::sqrt(1.0f - a) * p;
  return x >= 0.0f ? r : static_cast<float>(M_PI) - r;
}

/// atan2 by a minimax polynomial of atan on [0, 1] (absolute error about 1e-5 rad).
float FastAtan2(float y, float x) {
  const float ax = std::abs(x), ay = std::abs(y);
  const float mx = std::max(ax, ay);
  if (mx == 0.0f) return 0.0f;
  const float z = std::min(ax, ay) / mx, z2 = z * z;
  float r =
      z * (0.99997726f +
           z2 * (-0.33262347f +
                 z2 * (0.19354346f + z2 * (-0.11643287f + z2 * (0.05265332f - 0.01172120f * z2)))));
  if (ay > ax) r = static_cast<float>(M_PI / 2) - r;
  if (x < 0.0f) r = static_cast<float>(M_PI) - r;
  return y < 0.0f ? -r : r;
}

/// Angle between unit vectors, radians, in [0, pi].
float AngleBetween(const Vec3f& a, const Vec3f& b) { return FastAcos(a.dot(b)); }

template <class T>
void Put(std::ofstream& f, const T& v) {
  f.write(reinterpret_cast<const char*>(&v), sizeof v);
}
template <class T>
void PutVector(std::ofstream& f, const std::vector<T>& v) {
  Put<uint64_t>(f, v.size());
  f.write(reinterpret_cast<const char*>(v.data()),
          static_cast<std::streamsize>(v.size() * sizeof(T)));
}
template <class T>
bool Get(std::ifstream& f, T* v) {
  return static_cast<bool>(f.read(reinterpret_cast<char*>(v), sizeof *v));
}
template <class T>
bool GetVector(std::ifstream& f, uint64_t max_size, std::vector<T>* v) {
  uint64_t n = 0;
  if (!Get(f, &n) || n > max_size) return false;
  v->resize(n);
  return static_cast<bool>(
      f.read(reinterpret_cast<char*>(v->data()), static_cast<std::streamsize>(n * sizeof(T))));
}

void PutPoints(std::ofstream& f, const OrientedPoints& p) {
  PutVector(f, p.points);
  PutVector(f, p.normals);
}
bool GetPoints(std::ifstream& f, OrientedPoints* p) {
  constexpr uint64_t kMaxPoints = 1u << 24;
  if (!GetVector(f, kMaxPoints, &p->points) || !GetVector(f, kMaxPoints, &p->normals)) return false;
  if (p->points.size() != p->normals.size()) return false;
  for (size_t i = 0; i < p->size(); ++i)
    if (!p->points[i].allFinite() || !(std::abs(p->normals[i].norm() - 1.0f) < 1e-3f)) return false;
  return true;
}

}  // namespace

absl::Status PpfModelOptions::Validate() const {
  if (!(sampling_step_fraction > 0.0 && sampling_step_fraction <= 0.5))
    return absl::InvalidArgumentError("ppf: sampling_step_fraction must be in (0, 0.5]");
  if (!(distance_step_fraction > 0.0 && distance_step_fraction <= 0.5))
    return absl::InvalidArgumentError("ppf: distance_step_fraction must be in (0, 0.5]");
  if (angle_bins < 4 || angle_bins > 64 || angle_bins % 2 != 0)
    return absl::InvalidArgumentError("ppf: angle_bins must be even and in [4, 64]");
  if (!(normal_cluster_deg > 0.0 && normal_cluster_deg <= 180.0) ||
      !(flat_cluster_deg > 0.0 && flat_cluster_deg <= 180.0))
    return absl::InvalidArgumentError(
        "ppf: normal_cluster_deg and flat_cluster_deg must be in (0, 180]");
  if (!(flat_step_factor == 0.0 || (flat_step_factor >= 1.0 && flat_step_factor <= 8.0)))
    return absl::InvalidArgumentError("ppf: flat_step_factor must be 0 (off) or in [1, 8]");
  if (!(refine_voxel_m > 0.0)) return absl::InvalidArgumentError("ppf: refine_voxel_m must be > 0");
  return absl::OkStatus();
}

PpfQuantizer::PpfQuantizer(double distance_step_m, double diameter_m, int angle_bins)
    : inv_distance_step_(static_cast<float>(1.0 / distance_step_m)),
      inv_angle_step_(static_cast<float>(angle_bins / (2.0 * M_PI))),
      max_distance_(static_cast<float>(diameter_m)),
      distance_bins_(static_cast<int>(std::floor(diameter_m / distance_step_m)) + 1),
      feature_angle_bins_(angle_bins / 2) {}

bool PpfQuantizer::Quantize(
    const Vec3f& p1, const Vec3f& n1, const Vec3f& p2, const Vec3f& n2, PpfKey* key) const {
  const Vec3f d = p2 - p1;
  const float len = d.norm();
  if (!(len > 1e-9f) || len > max_distance_) return false;
  const Vec3f u = d / len;
  const float v[4] = {len * inv_distance_step_, AngleBetween(n1, u) * inv_angle_step_,
                      AngleBetween(n2, u) * inv_angle_step_,
                      AngleBetween(n1, n2) * inv_angle_step_};
  const int top[4] = {distance_bins_ - 1, feature_angle_bins_ - 1, feature_angle_bins_ - 1,
                      feature_angle_bins_ - 1};
  for (int k = 0; k < 4; ++k) {
    const int b =
        std::min(static_cast<int>(v[k]), top[k]);  // an angle of exactly pi is in the last bin
    key->bin[k] = b;
    key->frac[k] = std::min(1.0f, v[k] - static_cast<float>(b));
  }
  return true;
}

Eigen::Matrix3f RotationToX(const Vec3f& n) {
  // The shortest turn from n to x: about n x e_x by the angle between them.
  const Vec3f x = Vec3f::UnitX();
  const Vec3f axis = n.cross(x);
  const float s = axis.norm(), c = n.dot(x);
  if (s < 1e-6f) {
    // n along +x needs no turn; along -x half a turn about y (any axis orthogonal to x).
    return c > 0 ? Eigen::Matrix3f::Identity()
                 : Eigen::Matrix3f(Eigen::AngleAxisf(float(M_PI), Vec3f::UnitY()));
  }
  return Eigen::AngleAxisf(std::atan2(s, c), axis / s).toRotationMatrix();
}

uint16_t AlphaOf(const Vec3f& q) {
  float a = FastAtan2(-q.z(), q.y());  // [-pi, pi]
  if (a < 0) a += kTwoPi;
  const int steps = static_cast<int>(std::lround(a * (65536.0f / kTwoPi)));
  return static_cast<uint16_t>(steps & 0xffff);
}

absl::StatusOr<OrientedPoints> SampleWithNormalClusters(const OrientedPoints& in,
                                                        double step_m,
                                                        double cluster_deg) {
  // No points (a class region without depth, or a second pass over nothing) is no points,
  // not an error: the region then simply has no candidates.
  if (in.empty()) return OrientedPoints{};
  if (!in.has_normals())
    return absl::InvalidArgumentError("ppf sampling: the points have no normals");
  if (!(step_m > 0.0)) return absl::InvalidArgumentError("ppf sampling: step must be > 0");
  const float inv = static_cast<float>(1.0 / step_m);
  const float min_cos = static_cast<float>(std::cos(cluster_deg * M_PI / 180.0));
  std::vector<std::pair<uint64_t, int>> keyed;
  keyed.reserve(in.size());
  for (size_t i = 0; i < in.size(); ++i) {
    if (!in.points[i].allFinite() || !in.normals[i].allFinite()) continue;
    keyed.emplace_back(CellKey(CellOf(in.points[i], inv)), static_cast<int>(i));
  }
  std::sort(keyed.begin(), keyed.end());
  OrientedPoints out;
  struct Group {
    Vec3f sum_p, sum_n, mean_n;
    int n;
  };
  std::vector<Group> groups;
  for (size_t a = 0; a < keyed.size();) {
    size_t b = a;
    while (b < keyed.size() && keyed[b].first == keyed[a].first) ++b;
    groups.clear();
    for (size_t k = a; k < b; ++k) {
      const Vec3f& p = in.points[keyed[k].second];
      const Vec3f& n = in.normals[keyed[k].second];
      Group* g = nullptr;
      for (auto& c : groups)
        if (c.mean_n.dot(n) >= min_cos) {
          g = &c;
          break;
        }
      if (g == nullptr) {
        groups.push_back({Vec3f::Zero(), Vec3f::Zero(), n, 0});
        g = &groups.back();
      }
      g->sum_p += p;
      g->sum_n += n;
      g->n += 1;
      const float len = g->sum_n.norm();
      if (len > 1e-9f) g->mean_n = g->sum_n / len;
    }
    for (const auto& g : groups) {
      out.points.push_back(g.sum_p / static_cast<float>(g.n));
      out.normals.push_back(g.mean_n);
    }
    a = b;
  }
  return out;
}

absl::StatusOr<OrientedPoints> SamplePpfPoints(const OrientedPoints& in,
                                               double step_m,
                                               const PpfModelOptions& o) {
  SP_ASSIGN_OR_RETURN(OrientedPoints fine,
                      SampleWithNormalClusters(in, step_m, o.normal_cluster_deg));
  if (o.flat_step_factor <= 0.0) return fine;
  return SampleWithNormalClusters(fine, o.flat_step_factor * step_m, o.flat_cluster_deg);
}

absl::StatusOr<PpfModel> PpfModel::Build(int object_id,
                                         const OrientedPoints& surface,
                                         double diameter_m,
                                         const PpfModelOptions& o) {
  SP_RETURN_IF_ERROR(o.Validate());
  if (!(diameter_m > 0.0) || !std::isfinite(diameter_m))
    return absl::InvalidArgumentError(
        absl::StrCat("ppf model of object ", object_id, ": diameter must be > 0"));
  if (!surface.has_normals())
    return absl::InvalidArgumentError(
        absl::StrCat("ppf model of object ", object_id, ": the surface has no normals"));
  PpfModel m;
  m.object_id_ = object_id;
  m.diameter_m_ = diameter_m;
  m.options_ = o;
  SP_ASSIGN_OR_RETURN(m.points_,
                      SamplePpfPoints(surface, o.sampling_step_fraction * diameter_m, o));
  if (m.points_.size() > 65535) {
    return absl::FailedPreconditionError(
        absl::StrCat("ppf model of object ", object_id, ": ", m.points_.size(),
                     " sampled points, at most 65535: raise sampling_step_fraction"));
  }
  if (m.points_.size() < 2)
    return absl::InvalidArgumentError(
        absl::StrCat("ppf model of object ", object_id, ": fewer than 2 sampled points"));
  SP_ASSIGN_OR_RETURN(VoxelGridResult dense, VoxelDownsample(surface, {o.refine_voxel_m}));
  m.refine_points_ = std::move(dense.cloud);
  for (auto& n : m.refine_points_.normals) n.normalize();
  // A fixed shuffle, so that any prefix spreads over the model (as ObjRecRANSAC's test points).
  std::vector<int> order(m.refine_points_.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::shuffle(order.begin(), order.end(), std::mt19937(7));
  OrientedPoints shuffled;
  for (int i : order) {
    shuffled.points.push_back(m.refine_points_.points[i]);
    shuffled.normals.push_back(m.refine_points_.normals[i]);
  }
  m.refine_points_ = std::move(shuffled);
  SP_RETURN_IF_ERROR(m.Finish());

  // Every ordered pair (r, i), i != r, within the diameter: Drost's global model description.
  const int n = static_cast<int>(m.points_.size());
  std::vector<std::pair<int, PpfEntry>> cell_entries;
  cell_entries.reserve(static_cast<size_t>(n) * (n - 1));
  PpfKey key;
  for (int r = 0; r < n; ++r) {
    const Vec3f& pr = m.points_.points[r];
    const Vec3f& nr = m.points_.normals[r];
    for (int i = 0; i < n; ++i) {
      if (i == r || !m.quantizer_.Quantize(pr, nr, m.points_.points[i], m.points_.normals[i], &key))
        continue;
      const int c = m.quantizer_.Cell(key.bin[0], key.bin[1], key.bin[2], key.bin[3]);
      const uint16_t alpha = AlphaOf(m.to_x_[r] * (m.points_.points[i] - pr));
      cell_entries.push_back({c, PpfEntry{static_cast<uint16_t>(r), alpha}});
    }
  }
  // Grouped by cell; within a cell, the pairs of one reference point whose alpha_m fall in
  // one rotation bin vote for the same accumulator entry: one entry, at their mean alpha, so
  // that a scene pair votes once per (model point, angle).
  const int n_alpha = o.angle_bins;
  auto bin_of = [n_alpha](uint16_t a) {
    return static_cast<int>((static_cast<uint32_t>(a) * n_alpha) >> 16);
  };
  std::sort(cell_entries.begin(), cell_entries.end(), [&](const auto& a, const auto& b) {
    if (a.first != b.first) return a.first < b.first;
    if (a.second.reference != b.second.reference) return a.second.reference < b.second.reference;
    return a.second.alpha < b.second.alpha;
  });
  m.cell_begin_.assign(m.quantizer_.cells() + 1, 0);
  m.entries_.clear();
  for (size_t a = 0; a < cell_entries.size();) {
    size_t b = a;
    uint64_t sum = 0;
    const auto& head = cell_entries[a];
    while (b < cell_entries.size() && cell_entries[b].first == head.first &&
           cell_entries[b].second.reference == head.second.reference &&
           bin_of(cell_entries[b].second.alpha) == bin_of(head.second.alpha)) {
      sum += cell_entries[b].second.alpha;
      ++b;
    }
    m.entries_.push_back({head.second.reference, static_cast<uint16_t>(sum / (b - a))});
    ++m.cell_begin_[head.first + 1];
    a = b;
  }
  for (size_t c = 1; c < m.cell_begin_.size(); ++c) m.cell_begin_[c] += m.cell_begin_[c - 1];
  return m;
}

absl::Status PpfModel::Finish() {
  quantizer_ =
      PpfQuantizer(options_.distance_step_fraction * diameter_m_, diameter_m_, options_.angle_bins);
  to_x_.clear();
  to_x_.reserve(points_.size());
  for (const auto& nrm : points_.normals) to_x_.push_back(RotationToX(nrm));
  return absl::OkStatus();
}

size_t PpfModel::bytes() const {
  return entries_.size() * sizeof(PpfEntry) + cell_begin_.size() * sizeof(uint32_t) +
         (points_.size() + refine_points_.size()) * 2 * sizeof(Vec3f) +
         to_x_.size() * sizeof(Eigen::Matrix3f);
}

absl::Status PpfModel::Write(const std::string& path) const {
  std::ofstream f(path, std::ios::binary);
  if (!f) return absl::InternalError(absl::StrCat("cannot write ", path));
  f.write(kMagic, sizeof kMagic);
  Put(f, kVersion);
  Put<int32_t>(f, object_id_);
  Put(f, diameter_m_);
  Put(f, options_.sampling_step_fraction);
  Put(f, options_.distance_step_fraction);
  Put<int32_t>(f, options_.angle_bins);
  Put(f, options_.normal_cluster_deg);
  Put(f, options_.flat_step_factor);
  Put(f, options_.flat_cluster_deg);
  Put(f, options_.refine_voxel_m);
  PutPoints(f, points_);
  PutPoints(f, refine_points_);
  PutVector(f, cell_begin_);
  PutVector(f, entries_);
  if (!f) return absl::InternalError(absl::StrCat("error writing ", path));
  return absl::OkStatus();
}

absl::StatusOr<PpfModel> PpfModel::Read(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return absl::NotFoundError(absl::StrCat("ppf model ", path, " cannot be opened"));
  const auto bad = [&](const std::string& what) {
    return absl::InvalidArgumentError(absl::StrCat("ppf model ", path, ": ", what));
  };
  char magic[8];
  uint32_t version = 0;
  if (!f.read(magic, sizeof magic) || std::memcmp(magic, kMagic, sizeof kMagic) != 0)
    return bad("not a ppf model file");
  if (!Get(f, &version) || version != kVersion)
    return bad(absl::StrCat("version ", version, ", expected ", kVersion));
  PpfModel m;
  int32_t id = 0, bins = 0;
  if (!Get(f, &id) || !Get(f, &m.diameter_m_) || !Get(f, &m.options_.sampling_step_fraction) ||
      !Get(f, &m.options_.distance_step_fraction) || !Get(f, &bins) ||
      !Get(f, &m.options_.normal_cluster_deg) || !Get(f, &m.options_.flat_step_factor) ||
      !Get(f, &m.options_.flat_cluster_deg) || !Get(f, &m.options_.refine_voxel_m))
    return bad("truncated header");
  m.object_id_ = id;
  m.options_.angle_bins = bins;
  if (auto s = m.options_.Validate(); !s.ok()) return bad(std::string(s.message()));
  if (!(m.diameter_m_ > 0.0 && m.diameter_m_ < 100.0)) return bad("diameter out of range");
  if (!GetPoints(f, &m.points_) || !GetPoints(f, &m.refine_points_))
    return bad("truncated or invalid points");
  if (m.points_.size() < 2 || m.points_.size() > 65535)
    return bad("sampled point count out of range");
  SP_RETURN_IF_ERROR(m.Finish());
  const size_t cells = static_cast<size_t>(m.quantizer_.cells());
  if (!GetVector(f, cells + 1, &m.cell_begin_) || m.cell_begin_.size() != cells + 1)
    return bad("truncated table");
  if (!GetVector(f, uint64_t{1} << 32, &m.entries_)) return bad("truncated entries");
  if (m.cell_begin_.front() != 0 || m.cell_begin_.back() != m.entries_.size() ||
      !std::is_sorted(m.cell_begin_.begin(), m.cell_begin_.end()))
    return bad("inconsistent table offsets");
  for (const auto& e : m.entries_)
    if (e.reference >= m.points_.size()) return bad("an entry names a point that does not exist");
  char extra;
  if (f.read(&extra, 1)) return bad("trailing bytes");
  return m;
}

}  // namespace scenepose
