#include "registration/model_library.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "geometry/voxel_grid.h"

namespace scenepose {

absl::Status ModelLibraryOptions::Validate() const {
  if (!(pair_width_fraction > 0.0 && pair_width_fraction <= 1.0))
    return absl::InvalidArgumentError("pair_width_fraction must be in (0, 1]");
  if (!(max_pair_width_m >= 0.0))
    return absl::InvalidArgumentError("max_pair_width_m must be >= 0");
  if (!(pair_width_tolerance_m > 0.0))
    return absl::InvalidArgumentError("pair_width_tolerance_m must be > 0");
  if (!(library_voxel_m > 0.0)) return absl::InvalidArgumentError("library_voxel_m must be > 0");
  if (!(test_voxel_m > 0.0)) return absl::InvalidArgumentError("test_voxel_m must be > 0");
  if (!(angle_bin_rad > 0.0 && angle_bin_rad <= M_PI / 2))
    return absl::InvalidArgumentError("angle_bin_rad must be in (0, pi/2]");
  return absl::OkStatus();
}

int ModelLibrary::CellIndex(const PairDescriptor& d) const {
  const float inv = static_cast<float>(1.0 / options_.angle_bin_rad);
  int idx = 0;
  for (int k = 0; k < 3; ++k) {
    const int b = std::clamp(static_cast<int>(d.a[k] * inv), 0, bins_ - 1);
    idx = idx * bins_ + b;
  }
  return idx;
}

absl::StatusOr<std::shared_ptr<const ModelLibrary>> ModelLibrary::Build(
    const std::vector<ModelInput>& models, const ModelLibraryOptions& options) {
  SP_RETURN_IF_ERROR(options.Validate());
  auto lib = std::shared_ptr<ModelLibrary>(new ModelLibrary());
  lib->options_ = options;
  lib->bins_ = static_cast<int>(std::ceil(M_PI / options.angle_bin_rad));
  const int cells = lib->bins_ * lib->bins_ * lib->bins_;
  for (const ModelInput& in : models) {
    if (!in.surface.has_normals() || in.surface.size() < 10) {
      return absl::InvalidArgumentError(
          absl::StrCat("model ", in.id, " (", in.name, "): needs >= 10 points with normals"));
    }
    if (lib->Find(in.id) != nullptr) {
      return absl::InvalidArgumentError(absl::StrCat("model id ", in.id, " appears twice"));
    }
    Object o;
    o.id = in.id;
    o.name = in.name;
    o.symmetric = in.symmetric;
    o.diameter_m = in.diameter_m > 0.0 ? in.diameter_m : Diameter(in.surface.points);
    o.pair_width_m = options.PairWidth(o.diameter_m);
    SP_ASSIGN_OR_RETURN(auto lib_pts, VoxelDownsample(in.surface, {options.library_voxel_m}));
    SP_ASSIGN_OR_RETURN(auto test_pts, VoxelDownsample(in.surface, {options.test_voxel_m}));
    o.library_points = std::move(lib_pts.cloud);
    o.test_points.colors.clear();
    {
      std::vector<size_t> order(test_pts.cloud.size());
      std::iota(order.begin(), order.end(), 0);
      std::mt19937_64 rng(0x5eed0000ull + static_cast<uint64_t>(in.id));
      std::shuffle(order.begin(), order.end(), rng);
      for (size_t i : order) {
        o.test_points.points.push_back(test_pts.cloud.points[i]);
        o.test_points.normals.push_back(test_pts.cloud.normals[i]);
      }
    }
    for (const Vec3f& p : o.test_points.points) o.centroid += p;
    o.centroid /= static_cast<float>(o.test_points.size());
    // Every ordered pair at the pair width (both orders, as the scene pair may come either way).
    const auto& P = o.library_points.points;
    const auto& N = o.library_points.normals;
    const float lo = static_cast<float>(o.pair_width_m - options.pair_width_tolerance_m);
    const float hi = static_cast<float>(o.pair_width_m + options.pair_width_tolerance_m);
    const float lo2 = lo * lo, hi2 = hi * hi;
    std::vector<std::pair<int, ModelPair>> keyed;
    for (size_t i = 0; i < P.size(); ++i) {
      for (size_t j = i + 1; j < P.size(); ++j) {
        const float d2 = (P[i] - P[j]).squaredNorm();
        if (d2 < lo2 || d2 > hi2) continue;
        ModelPair mp;
        if (DescribePair(P[i], N[i], P[j], N[j], options.limits, &mp.desc, &mp.frame))
          keyed.emplace_back(lib->CellIndex(mp.desc), mp);
        if (DescribePair(P[j], N[j], P[i], N[i], options.limits, &mp.desc, &mp.frame))
          keyed.emplace_back(lib->CellIndex(mp.desc), mp);
      }
    }
    if (keyed.empty()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "model ", in.id, " (", in.name, "): no oriented pairs at width ", o.pair_width_m, " m"));
    }
    std::stable_sort(keyed.begin(), keyed.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    o.cell_begin.assign(cells + 1, 0);
    for (const auto& [cell, mp] : keyed) ++o.cell_begin[cell + 1];
    std::partial_sum(o.cell_begin.begin(), o.cell_begin.end(), o.cell_begin.begin());
    o.pairs.reserve(keyed.size());
    for (auto& [cell, mp] : keyed) o.pairs.push_back(mp);
    lib->objects_.push_back(std::move(o));
  }
  return std::shared_ptr<const ModelLibrary>(lib);
}

const ModelLibrary::Object* ModelLibrary::Find(int id) const {
  for (const auto& o : objects_)
    if (o.id == id) return &o;
  return nullptr;
}

void ModelLibrary::Candidates(const Object& object,
                              const PairDescriptor& desc,
                              float tol,
                              std::vector<const ModelPair*>* out) const {
  const float inv = static_cast<float>(1.0 / options_.angle_bin_rad);
  int lo[3], hi[3];
  for (int k = 0; k < 3; ++k) {
    lo[k] = std::clamp(static_cast<int>((desc.a[k] - tol) * inv), 0, bins_ - 1);
    hi[k] = std::clamp(static_cast<int>((desc.a[k] + tol) * inv), 0, bins_ - 1);
  }
  for (int b0 = lo[0]; b0 <= hi[0]; ++b0) {
    for (int b1 = lo[1]; b1 <= hi[1]; ++b1) {
      for (int b2 = lo[2]; b2 <= hi[2]; ++b2) {
        const int cell = (b0 * bins_ + b1) * bins_ + b2;
        for (uint32_t i = object.cell_begin[cell]; i < object.cell_begin[cell + 1]; ++i) {
          const ModelPair& mp = object.pairs[i];
          if (std::abs(mp.desc.a[0] - desc.a[0]) <= tol &&
              std::abs(mp.desc.a[1] - desc.a[1]) <= tol &&
              std::abs(mp.desc.a[2] - desc.a[2]) <= tol) {
            out->push_back(&mp);
          }
        }
      }
    }
  }
}

}  // namespace scenepose
