#include "features/cshot.h"

#include <pcl/features/shot_omp.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>

#include <cmath>

#include "absl/strings/str_cat.h"

namespace scenepose {

absl::Status CshotOptions::Validate() const {
  if (!std::isfinite(radius_m) || radius_m <= 0.0) {
    return absl::InvalidArgumentError(absl::StrCat("CSHOT radius ", radius_m, " m; expected > 0"));
  }
  if (threads < 1) return absl::InvalidArgumentError("CSHOT threads must be >= 1");
  return absl::OkStatus();
}

namespace {
// L2-normalises `n` floats in place; returns false when they are all zero or not finite.
bool NormaliseRow(float* v, int n) {
  double s = 0.0;
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(v[i])) return false;
    s += double(v[i]) * v[i];
  }
  if (!(s > 0.0)) return false;
  const float inv = static_cast<float>(1.0 / std::sqrt(s));
  for (int i = 0; i < n; ++i) v[i] *= inv;
  return true;
}

// Describes `indices` of `cloud` (every point when `all`).
absl::StatusOr<CshotDescriptors> Describe(const OrientedPoints& cloud,
                                          const std::vector<int>& indices,
                                          bool all,
                                          const CshotOptions& o) {
  if (auto s = o.Validate(); !s.ok()) return s;
  if (!cloud.has_normals() || !cloud.has_colors()) {
    return absl::InvalidArgumentError("CSHOT needs a cloud with normals and colours");
  }
  for (int i : indices) {
    if (i < 0 || static_cast<size_t>(i) >= cloud.size()) {
      return absl::InvalidArgumentError(
          absl::StrCat("CSHOT point index ", i, " outside a cloud of ", cloud.size()));
    }
  }
  CshotDescriptors d;
  d.count = static_cast<int>(all ? cloud.size() : indices.size());
  d.shape.assign(size_t(d.count) * CshotDescriptors::kShapeDim, 0.0f);
  d.color.assign(size_t(d.count) * CshotDescriptors::kColorDim, 0.0f);
  d.valid.assign(d.count, 0);
  if (d.count == 0) return d;

  auto pts = std::make_shared<pcl::PointCloud<pcl::PointXYZRGBA>>();
  auto nrm = std::make_shared<pcl::PointCloud<pcl::Normal>>();
  pts->resize(cloud.size());
  nrm->resize(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i) {
    auto& p = (*pts)[i];
    p.x = cloud.points[i].x();
    p.y = cloud.points[i].y();
    p.z = cloud.points[i].z();
    p.r = cloud.colors[i].r;
    p.g = cloud.colors[i].g;
    p.b = cloud.colors[i].b;
    p.a = 255;
    auto& n = (*nrm)[i];
    n.normal_x = cloud.normals[i].x();
    n.normal_y = cloud.normals[i].y();
    n.normal_z = cloud.normals[i].z();
  }
  auto tree = std::make_shared<pcl::search::KdTree<pcl::PointXYZRGBA>>();
  tree->setInputCloud(pts);
  pcl::SHOTColorEstimationOMP<pcl::PointXYZRGBA, pcl::Normal, pcl::SHOT1344> est(true, true,
                                                                                 o.threads);
  est.setInputCloud(pts);
  est.setInputNormals(nrm);
  if (!all) est.setIndices(std::make_shared<pcl::Indices>(indices.begin(), indices.end()));
  est.setSearchMethod(tree);
  est.setRadiusSearch(o.radius_m);
  pcl::PointCloud<pcl::SHOT1344> out;
  try {
    est.compute(out);
  } catch (const std::exception& e) {
    return absl::InternalError(std::string("CSHOT failed: ") + e.what());
  }
  if (out.size() != static_cast<size_t>(d.count)) {
    return absl::InternalError(
        absl::StrCat("CSHOT returned ", out.size(), " descriptors for ", d.count, " points"));
  }
  constexpr int S = CshotDescriptors::kShapeDim, C = CshotDescriptors::kColorDim;
  static_assert(S + C == 1344, "PCL's SHOT1344 layout");
  for (int i = 0; i < d.count; ++i) {
    float* sh = &d.shape[size_t(i) * S];
    float* co = &d.color[size_t(i) * C];
    std::copy(out[i].descriptor, out[i].descriptor + S, sh);
    std::copy(out[i].descriptor + S, out[i].descriptor + S + C, co);
    const bool ok = NormaliseRow(sh, S) && NormaliseRow(co, C);
    if (!ok) {
      std::fill(sh, sh + S, 0.0f);
      std::fill(co, co + C, 0.0f);
    }
    d.valid[i] = ok;
  }
  return d;
}
}  // namespace

absl::StatusOr<CshotDescriptors> ComputeCshot(const OrientedPoints& cloud, const CshotOptions& o) {
  return Describe(cloud, {}, true, o);
}

absl::StatusOr<CshotDescriptors> ComputeCshotAt(const OrientedPoints& cloud,
                                                const std::vector<int>& indices,
                                                const CshotOptions& o) {
  return Describe(cloud, indices, false, o);
}

}  // namespace scenepose
