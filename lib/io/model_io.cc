// PCL's PLY/PCD readers do the parsing; this file keeps their headers out of the rest of lib.
#include "io/model_io.h"

#include <cmath>
#include <cstring>
#include <filesystem>

#include <pcl/PolygonMesh.h>
#include <pcl/conversions.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/point_types.h>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "io/pcd_check.h"

namespace scenepose {
namespace {

const pcl::PCLPointField* FindField(const pcl::PCLPointCloud2& c, const std::string& name) {
  for (const auto& f : c.fields)
    if (f.name == name) return &f;
  return nullptr;
}

/// Reads a float32/float64 field of point `i` (fields are read directly from the blob so
/// that PCL's conversions do not warn about fields a point type has and the file lacks).
float ReadFloat(const pcl::PCLPointCloud2& c, const pcl::PCLPointField& f, size_t i) {
  const uint8_t* p = c.data.data() + i * c.point_step + f.offset;
  if (f.datatype == pcl::PCLPointField::FLOAT64) {
    double d;
    std::memcpy(&d, p, sizeof d);
    return static_cast<float>(d);
  }
  float v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

absl::StatusOr<OrientedPoints> FromCloud2(const pcl::PCLPointCloud2& c, double scale,
                                          const std::string& path) {
  const pcl::PCLPointField* fx = FindField(c, "x");
  const pcl::PCLPointField* fy = FindField(c, "y");
  const pcl::PCLPointField* fz = FindField(c, "z");
  if (fx == nullptr || fy == nullptr || fz == nullptr) {
    return absl::InvalidArgumentError(path + ": model has no x, y, z fields");
  }
  for (const auto* f : {fx, fy, fz}) {
    if (f->datatype != pcl::PCLPointField::FLOAT32 && f->datatype != pcl::PCLPointField::FLOAT64) {
      return absl::InvalidArgumentError(path + ": coordinates must be float or double");
    }
  }
  const size_t n = static_cast<size_t>(c.width) * c.height;
  if (c.data.size() < n * c.point_step) {
    return absl::InvalidArgumentError(path + ": point data is truncated");
  }
  const pcl::PCLPointField* nx = FindField(c, "normal_x");
  const pcl::PCLPointField* ny = FindField(c, "normal_y");
  const pcl::PCLPointField* nz = FindField(c, "normal_z");
  const bool normals = nx && ny && nz;
  const pcl::PCLPointField* rgb = FindField(c, "rgb");
  if (rgb == nullptr) rgb = FindField(c, "rgba");
  OrientedPoints out;
  out.points.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    const Vec3f v(ReadFloat(c, *fx, i), ReadFloat(c, *fy, i), ReadFloat(c, *fz, i));
    if (!v.allFinite()) {
      return absl::InvalidArgumentError(path + ": model holds a non-finite point");
    }
    out.points.push_back(v * static_cast<float>(scale));
    if (normals) {
      const Vec3f m(ReadFloat(c, *nx, i), ReadFloat(c, *ny, i), ReadFloat(c, *nz, i));
      const float len = m.norm();
      out.normals.push_back(std::isfinite(len) && len > 1e-12f ? Vec3f(m / len) : Vec3f(0, 0, 1));
    }
    if (rgb != nullptr) {
      uint32_t packed;
      std::memcpy(&packed, c.data.data() + i * c.point_step + rgb->offset, sizeof packed);
      out.colors.push_back(Rgb8{static_cast<uint8_t>(packed >> 16), static_cast<uint8_t>(packed >> 8),
                                static_cast<uint8_t>(packed)});
    }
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
      if (auto s = CheckPcdFile(path); !s.ok()) return s;
      pcl::PCLPointCloud2 cloud;
      Eigen::Vector4f origin = Eigen::Vector4f::Zero();
      Eigen::Quaternionf orientation = Eigen::Quaternionf::Identity();
      if (pcl::io::loadPCDFile(path, cloud, origin, orientation) < 0) {
        return absl::InvalidArgumentError(path + ": not a readable PCD file");
      }
      g.sensor_origin = origin.head<3>() * static_cast<float>(metres_per_unit);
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

absl::Status SaveOrientedPointsPcd(const std::string& path, const OrientedPoints& pts,
                                   const Vec3f& sensor_origin) {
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
  cloud.sensor_origin_ = Eigen::Vector4f(sensor_origin.x(), sensor_origin.y(), sensor_origin.z(), 0.0f);
  if (pcl::io::savePCDFileBinary(path, cloud) < 0) {
    return absl::InternalError("could not write " + path);
  }
  return absl::OkStatus();
}

}  // namespace scenepose
