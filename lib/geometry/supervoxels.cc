#include "geometry/supervoxels.h"

#include <pcl/point_types.h>
#include <pcl/segmentation/supervoxel_clustering.h>

#include <map>

namespace scenepose {

absl::Status SupervoxelOptions::Validate() const {
  if (!(voxel_resolution_m > 0))
    return absl::InvalidArgumentError("supervoxels: voxel_resolution_m must be > 0");
  if (!(seed_resolution_m > voxel_resolution_m)) {
    return absl::InvalidArgumentError(
        "supervoxels: seed_resolution_m must exceed voxel_resolution_m");
  }
  if (!(color_importance >= 0) || !(spatial_importance >= 0) || !(normal_importance >= 0)) {
    return absl::InvalidArgumentError("supervoxels: importances must be >= 0");
  }
  return absl::OkStatus();
}

absl::StatusOr<Supervoxels> ComputeSupervoxels(const OrientedPoints& cloud,
                                               const SupervoxelOptions& o) {
  if (auto s = o.Validate(); !s.ok()) return s;
  Supervoxels out;
  out.label.assign(cloud.size(), -1);
  if (cloud.size() == 0) return out;
  const bool colours = cloud.colors.size() == cloud.size(),
             normals = cloud.normals.size() == cloud.size();
  auto in = pcl::make_shared<pcl::PointCloud<pcl::PointXYZRGBA>>();
  in->resize(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i) {
    auto& p = (*in)[i];
    p.x = cloud.points[i].x();
    p.y = cloud.points[i].y();
    p.z = cloud.points[i].z();
    if (colours) {
      p.r = cloud.colors[i].r;
      p.g = cloud.colors[i].g;
      p.b = cloud.colors[i].b;
    }
    p.a = 255;
  }
  pcl::SupervoxelClustering<pcl::PointXYZRGBA> sv(static_cast<float>(o.voxel_resolution_m),
                                                  static_cast<float>(o.seed_resolution_m));
  sv.setUseSingleCameraTransform(false);  // our clouds are already voxelised in metres
  sv.setColorImportance(static_cast<float>(colours ? o.color_importance : 0.0));
  sv.setSpatialImportance(static_cast<float>(o.spatial_importance));
  sv.setNormalImportance(static_cast<float>(o.normal_importance));
  sv.setInputCloud(in);
  if (normals) {
    auto nc = pcl::make_shared<pcl::PointCloud<pcl::Normal>>();
    nc->resize(cloud.size());
    for (size_t i = 0; i < cloud.size(); ++i) {
      (*nc)[i].normal_x = cloud.normals[i].x();
      (*nc)[i].normal_y = cloud.normals[i].y();
      (*nc)[i].normal_z = cloud.normals[i].z();
    }
    sv.setNormalCloud(nc);
  }
  std::map<std::uint32_t, pcl::Supervoxel<pcl::PointXYZRGBA>::Ptr> clusters;
  sv.extract(clusters);
  // PCL's labels are sparse uint32s: renumber them 0..count-1 in label order.
  std::map<std::uint32_t, int> id;
  for (const auto& [label, unused] : clusters) id.emplace(label, static_cast<int>(id.size()));
  out.count = static_cast<int>(id.size());
  const auto labelled = sv.getLabeledCloud();
  if (labelled && labelled->size() == cloud.size()) {
    for (size_t i = 0; i < cloud.size(); ++i) {
      auto it = id.find((*labelled)[i].label);
      if (it != id.end()) out.label[i] = it->second;
    }
  }
  std::multimap<std::uint32_t, std::uint32_t> adjacency;
  sv.getSupervoxelAdjacency(adjacency);
  for (const auto& [a, b] : adjacency) {
    auto ia = id.find(a), ib = id.find(b);
    if (ia == id.end() || ib == id.end() || ia->second >= ib->second) continue;
    out.edges.emplace_back(ia->second, ib->second);
  }
  return out;
}

}  // namespace scenepose
