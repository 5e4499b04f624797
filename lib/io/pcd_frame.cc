#include "io/pcd_frame.h"

#include <cmath>
#include <filesystem>

#include <pcl/conversions.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>

#include "absl/strings/str_cat.h"
#include "io/pcd_check.h"
#include "core/status_macros.h"

namespace scenepose {

absl::StatusOr<OrganizedPcd> LoadOrganizedPcd(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return absl::NotFoundError("PCD file not found: " + path);
  }
  if (auto s = CheckPcdFile(path); !s.ok()) return s;
  pcl::PCLPointCloud2 blob;
  try {
    if (pcl::io::loadPCDFile(path, blob) < 0) {
      return absl::InvalidArgumentError(path + ": not a readable PCD file");
    }
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(path + ": " + e.what());
  }
  if (blob.height <= 1) return absl::InvalidArgumentError(path + ": cloud is not organised (height 1)");
  bool has_xyz = false, has_color = false;
  for (const auto& f : blob.fields) {
    has_xyz |= f.name == "z";
    has_color |= (f.name == "rgb" || f.name == "rgba");
  }
  if (!has_xyz) return absl::InvalidArgumentError(path + ": cloud has no x y z fields");
  OrganizedPcd out;
  out.cloud.width = static_cast<int>(blob.width);
  out.cloud.height = static_cast<int>(blob.height);
  if (has_color) {
    pcl::PointCloud<pcl::PointXYZRGBA> cloud;
    pcl::fromPCLPointCloud2(blob, cloud);
    out.color = ColorImage(out.cloud.width, out.cloud.height);
    for (size_t i = 0; i < cloud.size(); ++i) {
      const auto& p = cloud[i];
      out.cloud.points.emplace_back(p.x, p.y, p.z);
      out.color.data[i] = Rgb8{p.r, p.g, p.b};
    }
  } else {
    pcl::PointCloud<pcl::PointXYZ> cloud;
    pcl::fromPCLPointCloud2(blob, cloud);
    for (const auto& p : cloud) out.cloud.points.emplace_back(p.x, p.y, p.z);
  }
  return out;
}

absl::StatusOr<Frame> LoadPcdFrame(const std::string& path, const Intrinsics& intrinsics,
                                   const PcdFrameOptions& options) {
  SP_RETURN_IF_ERROR(intrinsics.Validate());
  SP_ASSIGN_OR_RETURN(OrganizedPcd pcd, LoadOrganizedPcd(path));
  if (pcd.cloud.width != intrinsics.width || pcd.cloud.height != intrinsics.height) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": cloud is ", pcd.cloud.width, " x ",
                                                   pcd.cloud.height, "; expected an organised ",
                                                   intrinsics.width, " x ", intrinsics.height));
  }
  Frame frame;
  frame.frame_id = std::filesystem::path(path).stem().string();
  frame.intrinsics = intrinsics;
  frame.depth = DepthImage(intrinsics.width, intrinsics.height);
  frame.color = std::move(pcd.color);
  double err_sum = 0.0;
  size_t n = 0;
  for (int v = 0; v < intrinsics.height; ++v) {
    for (int u = 0; u < intrinsics.width; ++u) {
      const Vec3f& p = pcd.cloud.at(u, v);
      if (!p.allFinite() || p.z() <= 0.0f) continue;
      frame.depth.at(u, v) = p.z();
      const Eigen::Vector2d uv = intrinsics.Project(p.cast<double>());
      err_sum += std::hypot(uv.x() - u, uv.y() - v);
      ++n;
    }
  }
  if (n == 0) return absl::InvalidArgumentError(path + ": no valid points");
  const double mean_err = err_sum / n;
  if (mean_err > options.max_reprojection_px) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": points do not fit the intrinsics (mean reprojection error ",
                     mean_err, " px > ", options.max_reprojection_px, " px)"));
  }
  return frame;
}

}  // namespace scenepose
