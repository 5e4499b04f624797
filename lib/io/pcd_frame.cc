#include "io/pcd_frame.h"

#include <cmath>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "io/point_files.h"

namespace scenepose {

absl::StatusOr<OrganizedPcd> LoadOrganizedPcd(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return absl::NotFoundError("PCD file not found: " + path);
  }
  SP_ASSIGN_OR_RETURN(const PointTable t, ReadPcd(path));
  if (t.height <= 1)
    return absl::InvalidArgumentError(path + ": cloud is not organised (height 1)");
  const PointField* x = t.Find("x");
  const PointField* y = t.Find("y");
  const PointField* z = t.Find("z");
  if (x == nullptr || y == nullptr || z == nullptr)
    return absl::InvalidArgumentError(path + ": cloud has no x y z fields");
  const PointField* rgb = t.PackedColour();
  OrganizedPcd out;
  out.cloud.width = static_cast<int>(t.width);
  out.cloud.height = static_cast<int>(t.height);
  out.cloud.points.reserve(t.size());
  if (rgb != nullptr) out.color = ColorImage(out.cloud.width, out.cloud.height);
  for (size_t i = 0; i < t.size(); ++i) {
    out.cloud.points.emplace_back(static_cast<float>(t.Get(*x, i)),
                                  static_cast<float>(t.Get(*y, i)),
                                  static_cast<float>(t.Get(*z, i)));
    if (rgb != nullptr) out.color.data[i] = t.Colour(*rgb, i);
  }
  return out;
}

absl::StatusOr<Frame> LoadPcdFrame(const std::string& path,
                                   const Intrinsics& intrinsics,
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
        absl::StrCat(path, ": points do not fit the intrinsics (mean reprojection error ", mean_err,
                     " px > ", options.max_reprojection_px, " px)"));
  }
  return frame;
}

}  // namespace scenepose
