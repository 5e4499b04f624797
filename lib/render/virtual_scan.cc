#include "render/virtual_scan.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "render/rasterizer.h"

namespace scenepose {
namespace {

struct ViewSetup {
  Intrinsics k;
  std::vector<Eigen::Isometry3d> object_to_camera;
};

ViewSetup MakeViews(const std::vector<Vec3f>& pts, const VirtualScanOptions& o) {
  const Box3 box = BoundingBox(pts);
  const Eigen::Vector3d centre = (0.5f * (box.min + box.max)).cast<double>();
  const double radius = std::max(1e-3, 0.5 * static_cast<double>(box.Extent().norm()));
  const double dist = o.distance_factor * 2.0 * radius;
  ViewSetup s;
  const int side = static_cast<int>(std::ceil(2.4 * radius / o.pixel_m)) | 1;
  s.k.width = s.k.height = side;
  s.k.fx = s.k.fy = dist / o.pixel_m;
  s.k.cx = s.k.cy = (side - 1) / 2.0;
  for (const auto& d : SphereDirections(o.views)) {
    const Eigen::Vector3d up =
        std::abs(d.z()) > 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitZ();
    const Eigen::Isometry3d cam_to_obj = LookAt(centre + dist * d, centre, up);
    s.object_to_camera.push_back(cam_to_obj.inverse());
  }
  return s;
}

}  // namespace

absl::Status VirtualScanOptions::Validate() const {
  if (views < 6) return absl::InvalidArgumentError("virtual scan: views must be >= 6");
  if (!(pixel_m > 0.0)) return absl::InvalidArgumentError("virtual scan: pixel_m must be > 0");
  if (!(distance_factor > 1.0))
    return absl::InvalidArgumentError("virtual scan: distance_factor must be > 1");
  if (!(visibility_tolerance > 0.0))
    return absl::InvalidArgumentError("virtual scan: visibility_tolerance must be > 0");
  return absl::OkStatus();
}

std::vector<Eigen::Vector3d> SphereDirections(int n) {
  std::vector<Eigen::Vector3d> out;
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n;
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    out.emplace_back(r * std::cos(golden * i), r * std::sin(golden * i), z);
  }
  return out;
}

Eigen::Isometry3d LookAt(const Eigen::Vector3d& eye,
                         const Eigen::Vector3d& target,
                         const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = (target - eye).normalized();
  Eigen::Vector3d y = -up + up.dot(z) * z;  // "down" in the image
  if (y.norm() < 1e-9) y = z.unitOrthogonal();
  y.normalize();
  const Eigen::Vector3d x = y.cross(z);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() << x, y, z;
  T.translation() = eye;
  return T;
}

absl::StatusOr<OrientedPoints> ScanMesh(const Mesh& mesh, const VirtualScanOptions& o) {
  SP_RETURN_IF_ERROR(o.Validate());
  if (mesh.triangles.empty())
    return absl::InvalidArgumentError("virtual scan: mesh has no triangles");
  const ViewSetup views = MakeViews(mesh.vertices, o);
  OrientedPoints out;
  for (const auto& T : views.object_to_camera) {
    RenderObject obj;
    obj.mesh = &mesh;
    obj.pose = T;
    SP_ASSIGN_OR_RETURN(RenderResult r, Render({obj}, views.k));
    const Eigen::Isometry3f inv = T.inverse().cast<float>();
    for (int v = 0; v < views.k.height; ++v) {
      for (int u = 0; u < views.k.width; ++u) {
        const float z = r.depth.at(u, v);
        if (!(z > 0.0f)) continue;
        const Vec3f p = views.k.BackProject(u, v, z).cast<float>();
        out.points.push_back(inv * p);
        out.normals.push_back(inv.linear() * r.normal.at(u, v));
        out.colors.push_back(r.color.at(u, v));
      }
    }
  }
  out.colors.clear();  // shaded colours depend on the view; callers sample the mesh instead
  return out;
}

absl::StatusOr<int> OrientNormalsByVisibility(OrientedPoints* points, const VirtualScanOptions& o) {
  SP_RETURN_IF_ERROR(o.Validate());
  if (!points->has_normals())
    return absl::InvalidArgumentError("orient normals: points have no normals");
  const double spacing = MedianSpacing(points->points);
  const ViewSetup views = MakeViews(points->points, o);
  std::vector<int> votes(points->size(), 0);
  OrientedPoints unculled = *points;
  RenderOptions ro;
  ro.cull_backfacing_splats = false;  // the signs are what is being decided
  for (const auto& T : views.object_to_camera) {
    RenderObject obj;
    obj.points = &unculled;
    obj.pose = T;
    obj.splat_radius_m = 1.5 * spacing;
    SP_ASSIGN_OR_RETURN(RenderResult r, Render({obj}, views.k, ro));
    const float tol = static_cast<float>(o.visibility_tolerance * spacing);
    for (size_t i = 0; i < points->size(); ++i) {
      const Eigen::Vector3d p = T * points->points[i].cast<double>();
      const Eigen::Vector2d uv = views.k.Project(p);
      const int u = static_cast<int>(std::lround(uv.x())),
                v = static_cast<int>(std::lround(uv.y()));
      if (!r.depth.Contains(u, v)) continue;
      const float z = r.depth.at(u, v);
      if (!(z > 0.0f) || std::abs(z - static_cast<float>(p.z())) > tol) continue;
      const Eigen::Vector3d n = T.linear() * points->normals[i].cast<double>();
      votes[i] += n.dot(-p) > 0.0 ? 1 : -1;  // towards the camera at the origin
    }
  }
  int seen = 0;
  for (size_t i = 0; i < points->size(); ++i) {
    if (votes[i] != 0) ++seen;
    if (votes[i] < 0) points->normals[i] = -points->normals[i];
  }
  return seen;
}

}  // namespace scenepose
