#include "geometry/normals.h"

#include <pcl/features/normal_3d_omp.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>

#include <cmath>

#include "absl/strings/str_cat.h"

namespace scenepose {

absl::Status NormalOptions::Validate() const {
  if (!std::isfinite(radius_m) || radius_m <= 0.0) {
    return absl::InvalidArgumentError(absl::StrCat("normal radius ", radius_m, " m; expected > 0"));
  }
  if (threads < 1) return absl::InvalidArgumentError("normal threads must be >= 1");
  return absl::OkStatus();
}

absl::StatusOr<std::vector<Vec3f>> EstimateNormals(const std::vector<Vec3f>& points,
                                                   const NormalOptions& options,
                                                   const Vec3f& viewpoint) {
  if (auto s = options.Validate(); !s.ok()) return s;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::vector<Vec3f> out(points.size(), Vec3f(nan, nan, nan));
  if (points.size() < 3) return out;
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  cloud->reserve(points.size());
  for (const auto& p : points) cloud->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  auto tree = std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>();
  tree->setInputCloud(cloud);
  pcl::NormalEstimationOMP<pcl::PointXYZ, pcl::Normal> ne(options.threads);
  ne.setInputCloud(cloud);
  ne.setSearchMethod(tree);
  ne.setRadiusSearch(options.radius_m);
  ne.setViewPoint(viewpoint.x(), viewpoint.y(), viewpoint.z());
  pcl::PointCloud<pcl::Normal> normals;
  try {
    ne.compute(normals);
  } catch (const std::exception& e) {
    return absl::InternalError(std::string("normal estimation failed: ") + e.what());
  }
  for (size_t i = 0; i < points.size(); ++i) {
    const auto& n = normals[i];
    const Vec3f v(n.normal_x, n.normal_y, n.normal_z);
    if (v.allFinite() && v.norm() > 0.5f) {
      out[i] = v.normalized();
    }
  }
  return out;
}

std::vector<int> KeepWithNormals(OrientedPoints* c) {
  std::vector<int> kept;
  OrientedPoints out;
  for (size_t i = 0; i < c->size(); ++i) {
    if (!c->normals[i].allFinite()) continue;
    kept.push_back(static_cast<int>(i));
    out.points.push_back(c->points[i]);
    out.normals.push_back(c->normals[i]);
    if (c->has_colors()) out.colors.push_back(c->colors[i]);
  }
  *c = std::move(out);
  return kept;
}

}  // namespace scenepose
