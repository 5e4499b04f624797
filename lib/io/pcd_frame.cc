#include "io/pcd_frame.h"

#include <cmath>
#include <filesystem>

#include <pcl/conversions.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"

namespace scenepose {

absl::StatusOr<Frame> LoadPcdFrame(const std::string& path, const Intrinsics& intrinsics,
                                   const PcdFrameOptions& options) {
  SP_RETURN_IF_ERROR(intrinsics.Validate());
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return absl::NotFoundError("PCD file not found: " + path);
  }
  pcl::PCLPointCloud2 blob;
  try {
    if (pcl::io::loadPCDFile(path, blob) < 0) {
      return absl::InvalidArgumentError(path + ": not a readable PCD file");
    }
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(path + ": " + e.what());
  }
  if (static_cast<int>(blob.width) != intrinsics.width ||
      static_cast<int>(blob.height) != intrinsics.height) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": cloud is ", blob.width, " x ",
                                                   blob.height, "; expected an organised ",
                                                   intrinsics.width, " x ", intrinsics.height));
  }
  bool has_color = false;
  for (const auto& f : blob.fields) has_color |= (f.name == "rgb" || f.name == "rgba");
  pcl::PointCloud<pcl::PointXYZRGBA> cloud;
  pcl::fromPCLPointCloud2(blob, cloud);

  Frame frame;
  frame.frame_id = std::filesystem::path(path).stem().string();
  frame.intrinsics = intrinsics;
  frame.depth = DepthImage(intrinsics.width, intrinsics.height);
  if (has_color) frame.color = ColorImage(intrinsics.width, intrinsics.height);
  double err_sum = 0.0;
  size_t n = 0;
  for (int v = 0; v < intrinsics.height; ++v) {
    for (int u = 0; u < intrinsics.width; ++u) {
      const auto& p = cloud.at(u, v);
      if (has_color) frame.color.at(u, v) = Rgb8{p.r, p.g, p.b};
      if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z) || p.z <= 0.0f) {
        continue;
      }
      frame.depth.at(u, v) = p.z;
      const Eigen::Vector2d uv = intrinsics.Project(Eigen::Vector3d(p.x, p.y, p.z));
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
