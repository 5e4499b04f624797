// PCL's PLY/PCD readers do the parsing; this file keeps their headers out of the rest of lib.
#include "io/model_io.h"

#include <cmath>
#include <filesystem>

#include <pcl/PolygonMesh.h>
#include <pcl/conversions.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/point_types.h>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

namespace scenepose {
namespace {

bool HasField(const pcl::PCLPointCloud2& c, const std::string& name) {
  for (const auto& f : c.fields)
    if (f.name == name) return true;
  return false;
}

absl::StatusOr<OrientedPoints> FromCloud2(const pcl::PCLPointCloud2& c, double scale,
                                          const std::string& path) {
  if (!HasField(c, "x") || !HasField(c, "y") || !HasField(c, "z")) {
    return absl::InvalidArgumentError(path + ": model has no x, y, z fields");
  }
  pcl::PointCloud<pcl::PointXYZRGBNormal> cloud;
  pcl::fromPCLPointCloud2(c, cloud);
  const bool normals = HasField(c, "normal_x");
  const bool colors = HasField(c, "rgb") || HasField(c, "rgba");
  OrientedPoints out;
  out.points.reserve(cloud.size());
  for (const auto& p : cloud.points) {
    const Vec3f v(p.x, p.y, p.z);
    if (!v.allFinite()) {
      return absl::InvalidArgumentError(path + ": model holds a non-finite point");
    }
    out.points.push_back(v * static_cast<float>(scale));
    if (normals) {
      Vec3f n(p.normal_x, p.normal_y, p.normal_z);
      const float len = n.norm();
      out.normals.push_back(std::isfinite(len) && len > 1e-12f ? Vec3f(n / len) : Vec3f(0, 0, 1));
    }
    if (colors) out.colors.push_back(Rgb8{p.r, p.g, p.b});
  }
  if (out.points.empty()) return absl::InvalidArgumentError(path + ": model has no points");
  return out;
}

}  // namespace

absl::StatusOr<ModelGeometry> LoadModel(const std::string& path, double metres_per_unit) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return absl::NotFoundError("model file not found: " + path);
  }
  if (!std::isfinite(metres_per_unit) || metres_per_unit <= 0.0) {
    return absl::InvalidArgumentError(absl::StrCat("model units: ", metres_per_unit,
                                                   " metres per unit; expected > 0"));
  }
  ModelGeometry g;
  try {
    if (absl::EndsWithIgnoreCase(path, ".pcd")) {
      pcl::PCLPointCloud2 cloud;
      if (pcl::io::loadPCDFile(path, cloud) < 0) {
        return absl::InvalidArgumentError(path + ": not a readable PCD file");
      }
      auto pts = FromCloud2(cloud, metres_per_unit, path);
      if (!pts.ok()) return pts.status();
      g.points = *std::move(pts);
      return g;
    }
    if (!absl::EndsWithIgnoreCase(path, ".ply")) {
      return absl::InvalidArgumentError(path + ": unknown model format; expected .ply or .pcd");
    }
    pcl::PolygonMesh mesh;
    if (pcl::io::loadPLYFile(path, mesh) < 0) {
      return absl::InvalidArgumentError(path + ": not a readable PLY file");
    }
    auto pts = FromCloud2(mesh.cloud, metres_per_unit, path);
    if (!pts.ok()) return pts.status();
    g.points = *std::move(pts);
    const int32_t n = static_cast<int32_t>(g.points.size());
    for (const auto& poly : mesh.polygons) {
      const auto& v = poly.vertices;
      for (size_t k = 0; k < v.size(); ++k) {
        if (static_cast<int32_t>(v[k]) >= n) {
          return absl::InvalidArgumentError(
              absl::StrCat(path, ": face index ", v[k], " beyond ", n, " vertices"));
        }
      }
      for (size_t k = 2; k < v.size(); ++k) {  // fan triangulation of polygons
        g.mesh.triangles.push_back({static_cast<int32_t>(v[0]), static_cast<int32_t>(v[k - 1]),
                                    static_cast<int32_t>(v[k])});
      }
    }
    if (!g.mesh.triangles.empty()) {
      g.mesh.vertices = g.points.points;
      g.mesh.normals = g.points.normals;
      g.mesh.colors = g.points.colors;
    }
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(path + ": " + e.what());
  }
  return g;
}

absl::Status SaveMeshPly(const std::string& path, const Mesh& mesh, double metres_per_unit) {
  const float inv = static_cast<float>(1.0 / metres_per_unit);
  pcl::PointCloud<pcl::PointXYZRGBNormal> cloud;
  const bool normals = mesh.normals.size() == mesh.vertices.size();
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    pcl::PointXYZRGBNormal p;
    p.x = mesh.vertices[i].x() * inv;
    p.y = mesh.vertices[i].y() * inv;
    p.z = mesh.vertices[i].z() * inv;
    if (normals) {
      p.normal_x = mesh.normals[i].x();
      p.normal_y = mesh.normals[i].y();
      p.normal_z = mesh.normals[i].z();
    }
    const Rgb8 c = mesh.has_colors() ? mesh.colors[i] : Rgb8{200, 200, 200};
    p.r = c.r;
    p.g = c.g;
    p.b = c.b;
    p.a = 255;
    cloud.push_back(p);
  }
  pcl::PolygonMesh out;
  pcl::toPCLPointCloud2(cloud, out.cloud);
  // Keep only the fields BOP tools expect: x y z normal_x.. rgb (drop curvature, padding).
  std::vector<pcl::PCLPointField> kept;
  for (const auto& f : out.cloud.fields) {
    if (f.name == "curvature") continue;
    if (!normals && absl::StartsWith(f.name, "normal_")) continue;
    kept.push_back(f);
  }
  out.cloud.fields = kept;
  for (const auto& t : mesh.triangles) {
    pcl::Vertices v;
    v.vertices = {static_cast<pcl::index_t>(t[0]), static_cast<pcl::index_t>(t[1]),
                  static_cast<pcl::index_t>(t[2])};
    out.polygons.push_back(v);
  }
  if (pcl::io::savePLYFileBinary(path, out) < 0) {
    return absl::InternalError("could not write " + path);
  }
  return absl::OkStatus();
}

absl::StatusOr<OrientedPoints> LoadOrientedPointsPcd(const std::string& path) {
  auto g = LoadModel(path, 1.0);
  if (!g.ok()) return g.status();
  if (!g->points.has_normals()) return absl::InvalidArgumentError(path + ": points lack normals");
  return std::move(g->points);
}

absl::Status SaveOrientedPointsPcd(const std::string& path, const OrientedPoints& pts) {
  pcl::PointCloud<pcl::PointNormal> cloud;
  for (size_t i = 0; i < pts.size(); ++i) {
    pcl::PointNormal p;
    p.x = pts.points[i].x();
    p.y = pts.points[i].y();
    p.z = pts.points[i].z();
    const Vec3f n = pts.has_normals() ? pts.normals[i] : Vec3f(0, 0, 1);
    p.normal_x = n.x();
    p.normal_y = n.y();
    p.normal_z = n.z();
    p.curvature = 0.0f;
    cloud.push_back(p);
  }
  if (pcl::io::savePCDFileBinary(path, cloud) < 0) {
    return absl::InternalError("could not write " + path);
  }
  return absl::OkStatus();
}

}  // namespace scenepose
