#include "features/fpfh.h"

#include <pcl/features/fpfh_omp.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>

#include <cmath>
#include <string>

namespace scenepose {

absl::Status FpfhOptions::Validate() const {
  if (!(radius_m > 0)) return absl::InvalidArgumentError("fpfh: radius_m must be > 0");
  if (threads < 1) return absl::InvalidArgumentError("fpfh: threads must be >= 1");
  return absl::OkStatus();
}

namespace {
// Describes `indices` of `cloud` (every point when `all`).
absl::StatusOr<FpfhDescriptors> Describe(const OrientedPoints& cloud,
                                         const std::vector<int>& indices,
                                         bool all,
                                         const FpfhOptions& o) {
  if (auto s = o.Validate(); !s.ok()) return s;
  if (!cloud.has_normals() && !cloud.empty())
    return absl::InvalidArgumentError("fpfh: the cloud needs normals");
  for (int i : indices) {
    if (i < 0 || static_cast<size_t>(i) >= cloud.size()) {
      return absl::InvalidArgumentError("fpfh: point index " + std::to_string(i) +
                                        " outside a cloud of " + std::to_string(cloud.size()));
    }
  }
  FpfhDescriptors out;
  out.count = static_cast<int>(all ? cloud.size() : indices.size());
  const size_t n = static_cast<size_t>(out.count);
  out.rows.assign(n * FpfhDescriptors::kDim, 0.0f);
  out.valid.assign(n, 0);
  if (n == 0) return out;
  auto pts = pcl::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  auto nrm = pcl::make_shared<pcl::PointCloud<pcl::Normal>>();
  pts->resize(cloud.size());
  nrm->resize(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i) {
    (*pts)[i].getVector3fMap() = cloud.points[i];
    (*nrm)[i].normal_x = cloud.normals[i].x();
    (*nrm)[i].normal_y = cloud.normals[i].y();
    (*nrm)[i].normal_z = cloud.normals[i].z();
  }
  pcl::FPFHEstimationOMP<pcl::PointXYZ, pcl::Normal, pcl::FPFHSignature33> est(
      static_cast<unsigned>(o.threads));
  est.setInputCloud(pts);
  est.setInputNormals(nrm);
  if (!all) est.setIndices(pcl::make_shared<pcl::Indices>(indices.begin(), indices.end()));
  est.setSearchMethod(pcl::make_shared<pcl::search::KdTree<pcl::PointXYZ>>());
  est.setRadiusSearch(o.radius_m);
  pcl::PointCloud<pcl::FPFHSignature33> desc;
  est.compute(desc);
  if (desc.size() != n)
    return absl::InternalError("fpfh: PCL returned a different number of descriptors");
  for (size_t i = 0; i < n; ++i) {
    double n2 = 0;
    bool finite = true;
    for (int j = 0; j < FpfhDescriptors::kDim; ++j) {
      const float v = desc[i].histogram[j];
      finite &= std::isfinite(v);
      n2 += double(v) * v;
    }
    if (!finite || !(n2 > 0)) continue;
    const float inv = static_cast<float>(1.0 / std::sqrt(n2));
    for (int j = 0; j < FpfhDescriptors::kDim; ++j)
      out.rows[i * FpfhDescriptors::kDim + j] = desc[i].histogram[j] * inv;
    out.valid[i] = 1;
  }
  return out;
}
}  // namespace

absl::StatusOr<FpfhDescriptors> ComputeFpfh(const OrientedPoints& cloud, const FpfhOptions& o) {
  return Describe(cloud, {}, true, o);
}

absl::StatusOr<FpfhDescriptors> ComputeFpfhAt(const OrientedPoints& cloud,
                                              const std::vector<int>& indices,
                                              const FpfhOptions& o) {
  return Describe(cloud, indices, false, o);
}

}  // namespace scenepose
