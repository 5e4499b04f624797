#include "synth/bop_writer.h"

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "io/bop_dataset.h"
#include "io/image_io.h"
#include "io/model_io.h"

namespace scenepose {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

absl::Status WriteJson(const fs::path& p, const json& j) {
  std::ofstream out(p);
  if (!out) return absl::InternalError("cannot write " + p.string());
  out << j.dump(1) << "\n";
  return out ? absl::OkStatus() : absl::InternalError("write failed: " + p.string());
}

absl::Status WritePointPly(const std::string& path, const OrientedPoints& pts, double scale) {
  std::ofstream out(path, std::ios::binary);
  if (!out) return absl::InternalError("cannot write " + path);
  out << "ply\nformat binary_little_endian 1.0\nelement vertex " << pts.size()
      << "\nproperty float x\nproperty float y\nproperty float z\n"
      << "property float nx\nproperty float ny\nproperty float nz\nend_header\n";
  for (size_t i = 0; i < pts.size(); ++i) {
    const Vec3f p = pts.points[i] / static_cast<float>(scale);
    const Vec3f n = pts.has_normals() ? pts.normals[i] : Vec3f(0, 0, 1);
    const float v[6] = {p.x(), p.y(), p.z(), n.x(), n.y(), n.z()};
    out.write(reinterpret_cast<const char*>(v), sizeof v);
  }
  return out ? absl::OkStatus() : absl::InternalError("write failed: " + path);
}

}  // namespace

BopModelEntry BopModelOf(const ProceduralObject& p) {
  return {p.id, p.name, p.mesh, {}, p.symmetries, p.symmetry_axis};
}

absl::Status WriteBopModels(const std::string& dir, const std::vector<BopModelEntry>& models) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return absl::InternalError("cannot create " + dir + ": " + ec.message());
  json info = json::object(), names = json::object();
  for (const auto& m : models) {
    const std::string path = (fs::path(dir) / ("obj_" + BopId(m.id) + ".ply")).string();
    const std::vector<Vec3f>& pts = m.mesh.triangles.empty() ? m.points.points : m.mesh.vertices;
    if (pts.empty()) return absl::InvalidArgumentError(absl::StrCat("model ", m.id, " is empty"));
    if (!m.mesh.triangles.empty()) {
      SP_RETURN_IF_ERROR(SaveMeshPly(path, m.mesh, 1e-3));
    } else {
      SP_RETURN_IF_ERROR(WritePointPly(path, m.points, 1e-3));
    }
    const Box3 b = BoundingBox(pts);
    json e = {{"diameter", Diameter(pts) * 1e3}, {"min_x", b.min.x() * 1e3},
              {"min_y", b.min.y() * 1e3},        {"min_z", b.min.z() * 1e3},
              {"size_x", b.Extent().x() * 1e3},  {"size_y", b.Extent().y() * 1e3},
              {"size_z", b.Extent().z() * 1e3}};
    if (!m.symmetries.empty()) {
      json syms = json::array();
      for (const auto& S : m.symmetries) {
        json flat = json::array();
        for (int r = 0; r < 4; ++r)
          for (int c = 0; c < 4; ++c)
            flat.push_back(S.matrix()(r, c) * (c == 3 && r < 3 ? 1e3 : 1.0));
        syms.push_back(flat);
      }
      e["symmetries_discrete"] = syms;
    }
    if (m.symmetry_axis) {
      const Eigen::Vector3d a = m.symmetry_axis->normalized();
      e["symmetries_continuous"] =
          json::array({{{"axis", {a.x(), a.y(), a.z()}}, {"offset", {0.0, 0.0, 0.0}}}});
    }
    info[std::to_string(m.id)] = e;
    names[std::to_string(m.id)] = m.name;
  }
  SP_RETURN_IF_ERROR(WriteJson(fs::path(dir) / "models_info.json", info));
  return WriteJson(fs::path(dir) / "objects.json", names);
}

BopSceneWriter::BopSceneWriter(std::string root_dir, std::string split_dir, int scene_id)
    : root_(std::move(root_dir)), dir_((fs::path(split_dir) / BopId(scene_id)).string()) {}

absl::Status BopSceneWriter::Add(int im_id, const RenderedFrame& f) {
  std::error_code ec;
  for (const char* sub : {"rgb", "depth", "labels"})
    fs::create_directories(fs::path(dir_) / sub, ec);
  if (ec) return absl::InternalError("cannot create " + dir_ + ": " + ec.message());
  const std::string stem = BopId(im_id);
  const fs::path d(dir_);
  SP_RETURN_IF_ERROR(WriteColorPng((d / "rgb" / (stem + ".png")).string(), f.frame.color));
  SP_RETURN_IF_ERROR(WriteDepthPng((d / "depth" / (stem + ".png")).string(), f.frame.depth, 1e-3));
  SP_RETURN_IF_ERROR(WriteLabelPng((d / "labels" / (stem + ".png")).string(), f.labels));
  const Intrinsics& k = f.frame.intrinsics;
  json cam = {{"cam_K", {k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0}},
              {"depth_scale", 1.0},
              {"width", k.width},
              {"height", k.height}};
  // BOP's world-to-camera fields: the pose the frame reports; when that carries a simulated
  // kinematic error, the true one beside it (our addition) for scoring in the world frame.
  auto w2c = [&cam](const Eigen::Isometry3d& camera_to_world, const std::string& suffix) {
    const Eigen::Isometry3d w = camera_to_world.inverse();
    json R = json::array(), t = json::array();
    for (int i = 0; i < 9; ++i) R.push_back(w.linear()(i / 3, i % 3));
    for (int i = 0; i < 3; ++i) t.push_back(w.translation()[i] * 1e3);
    cam["cam_R_w2c" + suffix] = R;
    cam["cam_t_w2c" + suffix] = t;
  };
  if (f.frame.camera_to_world.has_value()) {
    w2c(*f.frame.camera_to_world, "");
    if (!f.frame.camera_to_world->isApprox(f.true_camera_to_world, 1e-12))
      w2c(f.true_camera_to_world, "_true");
  }
  camera_[im_id] = cam.dump();
  json gt = json::array(), info = json::array();
  auto box = [](const PixelBox& b) {
    return b.empty()
               ? json::array({-1, -1, 0, 0})
               : json::array({b.x_min, b.y_min, b.x_max - b.x_min + 1, b.y_max - b.y_min + 1});
  };
  for (size_t i = 0; i < f.gt.size(); ++i) {
    const GtInstance& g = f.gt[i];
    json R = json::array(), t = json::array();
    for (int k = 0; k < 9; ++k) R.push_back(g.pose.linear()(k / 3, k % 3));
    for (int k = 0; k < 3; ++k) t.push_back(g.pose.translation()[k] * 1e3);
    gt.push_back({{"cam_R_m2c", R}, {"cam_t_m2c", t}, {"obj_id", g.object_id}});
    json e = {{"visib_fract", g.visib_fract}};
    if (i < f.gt_info.size()) {
      const GtInfo& gi = f.gt_info[i];
      e["px_count_all"] = gi.px_count_all;
      e["px_count_valid"] = gi.px_count_valid;
      e["px_count_visib"] = gi.px_count_visib;
      e["bbox_obj"] = box(gi.bbox_obj);
      e["bbox_visib"] = box(gi.bbox_visib);
    }
    info.push_back(e);
    if (i < f.mask_visib.size()) {
      fs::create_directories(d / "mask_visib", ec);
      const std::string mask =
          (d / "mask_visib" / (stem + "_" + BopId(static_cast<int>(i)) + ".png")).string();
      SP_RETURN_IF_ERROR(WriteMaskPng(mask, f.mask_visib[i]));
    }
  }
  gt_[im_id] = gt.dump();
  gt_info_[im_id] = info.dump();
  if (!camera_written_ && !fs::exists(fs::path(root_) / "camera.json")) {
    SP_RETURN_IF_ERROR(WriteJson(fs::path(root_) / "camera.json", {{"fx", k.fx},
                                                                   {"fy", k.fy},
                                                                   {"cx", k.cx},
                                                                   {"cy", k.cy},
                                                                   {"width", k.width},
                                                                   {"height", k.height},
                                                                   {"depth_scale", 1.0}}));
  }
  camera_written_ = true;
  return absl::OkStatus();
}

void BopSceneWriter::SetInfo(const std::string& key, const std::string& value) {
  info_[key] = value;
}

absl::Status BopSceneWriter::Finish() {
  json cam = json::object(), gt = json::object(), info = json::object();
  for (const auto& [im, s] : camera_) cam[std::to_string(im)] = json::parse(s);
  for (const auto& [im, s] : gt_) gt[std::to_string(im)] = json::parse(s);
  for (const auto& [im, s] : gt_info_) info[std::to_string(im)] = json::parse(s);
  const fs::path d(dir_);
  SP_RETURN_IF_ERROR(WriteJson(d / "scene_camera.json", cam));
  SP_RETURN_IF_ERROR(WriteJson(d / "scene_gt.json", gt));
  if (!info_.empty()) SP_RETURN_IF_ERROR(WriteJson(d / "scene_info.json", info_));
  return WriteJson(d / "scene_gt_info.json", info);
}

}  // namespace scenepose
