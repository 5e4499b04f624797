#include "io/bop_dataset.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "core/status_macros.h"
#include "io/image_io.h"

namespace scenepose {
namespace fs = std::filesystem;
using nlohmann::json;

struct BopDataset::SceneData {
  std::string dir;
  std::map<int, Intrinsics> intrinsics;
  std::map<int, double> depth_scale;  // BOP: stored value * depth_scale = millimetres
  std::map<int, Eigen::Isometry3d> camera_to_world,
      true_camera_to_world;  // from cam_R_w2c, cam_t_w2c
  std::map<int, std::vector<GtInstance>> gt;
};

namespace {

absl::StatusOr<json> ReadJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError("cannot open " + path);
  json j = json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return absl::InvalidArgumentError(path + ": not valid JSON");
  return j;
}

bool IsSceneDir(const fs::path& p) {
  return fs::is_directory(p) && fs::exists(p / "scene_camera.json");
}

absl::StatusOr<Eigen::Isometry3d> PoseFromJson(const json& e,
                                               const std::string& what,
                                               const std::string& r_key = "cam_R_m2c",
                                               const std::string& t_key = "cam_t_m2c") {
  const json& R = e.at(r_key);
  const json& t = e.at(t_key);
  if (!R.is_array() || R.size() != 9 || !t.is_array() || t.size() != 3) {
    return absl::InvalidArgumentError(what + ": " + r_key + " needs 9 and " + t_key + " 3 numbers");
  }
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 9; ++i) T.linear()(i / 3, i % 3) = R[i].get<double>();
  for (int i = 0; i < 3; ++i) T.translation()[i] = t[i].get<double>() * 1e-3;
  if (!T.matrix().allFinite()) return absl::InvalidArgumentError(what + ": non-finite pose");
  return T;
}

absl::Status ParseScene(const fs::path& dir,
                        BopDataset::SceneData* s,
                        bool* has_gt,
                        int default_w,
                        int default_h,
                        bool with_gt = true) {
  s->dir = dir.string();
  SP_ASSIGN_OR_RETURN(json cam, ReadJson((dir / "scene_camera.json").string()));
  try {
    for (const auto& [key, e] : cam.items()) {
      const int im = std::stoi(key);
      const json& K = e.at("cam_K");
      Intrinsics k;
      k.fx = K[0].get<double>();
      k.cx = K[2].get<double>();
      k.fy = K[4].get<double>();
      k.cy = K[5].get<double>();
      k.width = e.value("width", default_w);
      k.height = e.value("height", default_h);
      s->intrinsics[im] = k;
      s->depth_scale[im] = e.value("depth_scale", 1.0);
      // The reported camera pose (BOP's world-to-camera, inverted), and the true one beside it
      // when a simulated kinematic error was written (else the reported one is the truth).
      const std::string what = absl::StrCat((dir / "scene_camera.json").string(), " image ", im);
      for (const std::string suffix : {"", "_true"}) {
        const std::string r = "cam_R_w2c" + suffix, t = "cam_t_w2c" + suffix;
        if (!e.contains(r) && !e.contains(t)) continue;
        SP_ASSIGN_OR_RETURN(Eigen::Isometry3d w2c, PoseFromJson(e, what, r, t));
        SP_RETURN_IF_ERROR(ValidateRigid(w2c, what + " " + r + " / " + t));
        if (suffix.empty()) s->camera_to_world[im] = w2c.inverse();
        s->true_camera_to_world[im] = w2c.inverse();
      }
    }
    const fs::path gt_path = dir / "scene_gt.json";
    if (with_gt && fs::exists(gt_path)) {
      *has_gt = true;
      SP_ASSIGN_OR_RETURN(json gt, ReadJson(gt_path.string()));
      json info;
      if (fs::exists(dir / "scene_gt_info.json")) {
        SP_ASSIGN_OR_RETURN(info, ReadJson((dir / "scene_gt_info.json").string()));
      }
      for (const auto& [key, list] : gt.items()) {
        const int im = std::stoi(key);
        auto& out = s->gt[im];
        for (size_t i = 0; i < list.size(); ++i) {
          GtInstance g;
          g.object_id = list[i].at("obj_id").get<int>();
          SP_ASSIGN_OR_RETURN(g.pose, PoseFromJson(list[i], gt_path.string()));
          if (info.contains(key) && i < info[key].size()) {
            g.visib_fract = info[key][i].value("visib_fract", -1.0);
          }
          out.push_back(g);
        }
      }
    }
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(
        absl::StrCat(dir.string(), ": malformed BOP json: ", e.what()));
  }
  return absl::OkStatus();
}

std::string FindImage(const fs::path& dir, const std::string& stem) {
  for (const char* ext : {".png", ".jpg", ".tif"}) {
    const fs::path p = dir / (stem + ext);
    if (fs::exists(p)) return p.string();
  }
  return {};
}

}  // namespace

std::string BopId(int id, int width) {
  std::ostringstream os;
  os.width(width);
  os.fill('0');
  os << id;
  return os.str();
}

absl::StatusOr<BopDataset> BopDataset::Open(const std::string& dir, const std::string& split) {
  std::error_code ec;
  fs::path root(dir);
  if (!fs::is_directory(root, ec)) return absl::NotFoundError("dataset folder not found: " + dir);
  fs::path split_dir;
  auto has_scenes = [](const fs::path& p) {
    std::error_code e;
    for (const auto& d : fs::directory_iterator(p, e))
      if (IsSceneDir(d.path())) return true;
    return false;
  };
  if (!split.empty()) {
    split_dir = root / split;
    if (!has_scenes(split_dir)) {
      return absl::NotFoundError(
          absl::StrCat("split '", split, "' with scene folders not found in ", dir));
    }
  } else if (has_scenes(root)) {
    split_dir = root;
  } else {
    std::vector<fs::path> splits;
    for (const auto& d : fs::directory_iterator(root, ec))
      if (d.is_directory() && has_scenes(d.path())) splits.push_back(d.path());
    for (const auto& p : splits)
      if (p.filename() == "test") split_dir = p;
    if (split_dir.empty() && splits.size() == 1) split_dir = splits[0];
    if (split_dir.empty()) {
      return absl::InvalidArgumentError(absl::StrCat(
          dir, splits.empty() ? ": no BOP scene folders (with scene_camera.json) found"
                              : ": several splits and none named 'test'; pick one with --split"));
    }
  }
  BopDataset ds;
  ds.split_dir_ = split_dir.string();
  for (const fs::path& m : {split_dir / ".." / "models", split_dir / "models"}) {
    if (fs::is_directory(m, ec)) ds.models_dir_ = fs::weakly_canonical(m).string();
  }
  int w = 640, h = 480;
  const fs::path camera_json = split_dir / ".." / "camera.json";
  if (fs::exists(camera_json, ec)) {
    auto cam = ReadJson(camera_json.string());
    if (cam.ok()) {
      w = cam->value("width", w);
      h = cam->value("height", h);
    }
  }
  std::vector<fs::path> scene_dirs;
  for (const auto& d : fs::directory_iterator(split_dir, ec))
    if (IsSceneDir(d.path())) scene_dirs.push_back(d.path());
  std::sort(scene_dirs.begin(), scene_dirs.end());
  for (const auto& sd : scene_dirs) {
    int scene_id = 0;
    try {
      scene_id = std::stoi(sd.filename().string());
    } catch (const std::exception&) {
      continue;  // not a BOP scene name
    }
    auto data = std::make_shared<SceneData>();
    SP_RETURN_IF_ERROR(ParseScene(sd, data.get(), &ds.has_gt_, w, h));
    for (const auto& [im, k] : data->intrinsics) ds.frames_.push_back({scene_id, im});
    ds.scenes_[scene_id] = std::move(data);
  }
  if (ds.frames_.empty()) return absl::InvalidArgumentError(dir + ": dataset has no frames");
  return ds;
}

absl::StatusOr<BopFrame> BopDataset::Read(const BopFrameRef& ref) const {
  auto it = scenes_.find(ref.scene_id);
  if (it == scenes_.end()) {
    return absl::NotFoundError(absl::StrCat("scene ", ref.scene_id, " not in ", split_dir_));
  }
  const SceneData& s = *it->second;
  auto k = s.intrinsics.find(ref.im_id);
  if (k == s.intrinsics.end()) {
    return absl::NotFoundError(absl::StrCat("frame ", ref.im_id, " not in scene ", ref.scene_id));
  }
  BopFrame out;
  out.ref = ref;
  out.frame.frame_id = absl::StrCat(BopId(ref.scene_id), "/", BopId(ref.im_id));
  out.frame.intrinsics = k->second;
  const fs::path dir(s.dir);
  const std::string stem = BopId(ref.im_id);
  const std::string depth_path = FindImage(dir / "depth", stem);
  if (depth_path.empty()) {
    return absl::NotFoundError(absl::StrCat("no depth image for ", stem, " in ", s.dir, "/depth"));
  }
  SP_ASSIGN_OR_RETURN(out.frame.depth,
                      ReadDepthImage(depth_path, s.depth_scale.at(ref.im_id) * 1e-3));
  const std::string rgb_path = FindImage(dir / "rgb", stem);
  if (!rgb_path.empty()) {
    SP_ASSIGN_OR_RETURN(out.frame.color, ReadColorImage(rgb_path));
  }
  const std::string label_path = FindImage(dir / "labels", stem);
  if (!label_path.empty()) {
    SP_ASSIGN_OR_RETURN(out.labels, ReadLabelPng(label_path));
  }
  // The image files are authoritative for the size when scene_camera.json does not say it.
  out.frame.intrinsics.width = out.frame.depth.width;
  out.frame.intrinsics.height = out.frame.depth.height;
  if (auto g = s.gt.find(ref.im_id); g != s.gt.end()) out.gt = g->second;
  if (auto c = s.camera_to_world.find(ref.im_id); c != s.camera_to_world.end())
    out.frame.camera_to_world = c->second;
  if (auto c = s.true_camera_to_world.find(ref.im_id); c != s.true_camera_to_world.end()) {
    out.true_camera_to_world = c->second;
  }
  SP_RETURN_IF_ERROR(out.frame.Validate());
  return out;
}

absl::StatusOr<std::map<int, Eigen::Isometry3d>> ReadSceneCameraPoses(const std::string& path) {
  BopDataset::SceneData s;
  bool has_gt = false;
  SP_RETURN_IF_ERROR(
      ParseScene(fs::path(path).parent_path(), &s, &has_gt, 0, 0, /*with_gt=*/false));
  return s.camera_to_world;
}

absl::StatusOr<std::map<int, BopModelInfo>> ReadModelsInfo(const std::string& path) {
  SP_ASSIGN_OR_RETURN(json j, ReadJson(path));
  std::map<int, BopModelInfo> out;
  try {
    for (const auto& [key, e] : j.items()) {
      BopModelInfo m;
      m.diameter_m = e.at("diameter").get<double>() * 1e-3;
      m.min_m =
          Eigen::Vector3d(e.value("min_x", 0.0), e.value("min_y", 0.0), e.value("min_z", 0.0)) *
          1e-3;
      m.size_m =
          Eigen::Vector3d(e.value("size_x", 0.0), e.value("size_y", 0.0), e.value("size_z", 0.0)) *
          1e-3;
      m.has_symmetries = e.contains("symmetries_discrete") || e.contains("symmetries_continuous");
      if (e.contains("symmetries_discrete")) {
        for (const auto& flat : e["symmetries_discrete"]) {
          if (flat.size() != 16) continue;
          Eigen::Isometry3d S = Eigen::Isometry3d::Identity();
          for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 4; ++c)
              S.matrix()(r, c) = flat[r * 4 + c].get<double>() * (c == 3 ? 1e-3 : 1.0);
          m.symmetries.push_back(S);
        }
      }
      if (e.contains("symmetries_continuous") && !e["symmetries_continuous"].empty()) {
        const auto& a = e["symmetries_continuous"][0].at("axis");
        m.symmetry_axis =
            Eigen::Vector3d(a[0].get<double>(), a[1].get<double>(), a[2].get<double>());
      }
      out[std::stoi(key)] = m;
    }
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(path + ": malformed models_info.json: " + e.what());
  }
  return out;
}

absl::StatusOr<std::vector<BopTarget>> ReadBopTargets(const std::string& path) {
  SP_ASSIGN_OR_RETURN(const json j, ReadJson(path));
  if (!j.is_array()) return absl::InvalidArgumentError(path + ": expected a list of targets");
  std::vector<BopTarget> out;
  for (size_t i = 0; i < j.size(); ++i) {
    try {
      BopTarget t;
      t.scene_id = j[i].at("scene_id").get<int>();
      t.im_id = j[i].at("im_id").get<int>();
      t.obj_id = j[i].at("obj_id").get<int>();
      t.inst_count = j[i].at("inst_count").get<int>();
      if (t.inst_count < 1)
        return absl::InvalidArgumentError(absl::StrCat(path, "[", i, "]: inst_count must be >= 1"));
      out.push_back(t);
    } catch (const std::exception& e) {
      return absl::InvalidArgumentError(absl::StrCat(path, "[", i, "]: ", e.what()));
    }
  }
  return out;
}

absl::Status WriteBopTargets(const std::string& path, const std::vector<BopTarget>& targets) {
  json j = json::array();
  for (const auto& t : targets)
    j.push_back({{"im_id", t.im_id},
                 {"inst_count", t.inst_count},
                 {"obj_id", t.obj_id},
                 {"scene_id", t.scene_id}});
  std::ofstream out(path);
  if (!out) return absl::InternalError("cannot write " + path);
  out << j.dump() << "\n";
  return out ? absl::OkStatus() : absl::InternalError("cannot write " + path);
}

std::string BopPoseFields(const Eigen::Isometry3d& pose) {
  std::ostringstream out;
  out.precision(9);
  for (int i = 0; i < 9; ++i) out << (i ? " " : "") << pose.linear()(i / 3, i % 3);
  out << ',';
  for (int i = 0; i < 3; ++i) out << (i ? " " : "") << pose.translation()[i] * 1e3;
  return out.str();
}

absl::Status WriteBopResultsCsv(const std::string& path, const std::vector<BopResult>& rows) {
  std::ofstream out(path);
  if (!out) return absl::InternalError("cannot write " + path);
  out << "scene_id,im_id,obj_id,score,R,t,time\n";
  out.precision(9);
  for (const auto& r : rows) {
    out << r.scene_id << ',' << r.im_id << ',' << r.obj_id << ',' << r.score << ','
        << BopPoseFields(r.pose) << ',' << r.time_s << '\n';
  }
  return out ? absl::OkStatus() : absl::InternalError("write failed: " + path);
}

absl::StatusOr<std::vector<BopResult>> ReadBopResultsCsv(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError("cannot open " + path);
  std::vector<BopResult> rows;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line.rfind("scene_id", 0) == 0) continue;
    std::vector<std::string> f = absl::StrSplit(line, ',');
    std::vector<double> R, t;
    auto nums = [](const std::string& s) {
      std::vector<double> v;
      std::istringstream is(s);
      double x;
      while (is >> x) v.push_back(x);
      return v;
    };
    if (f.size() == 7) {
      R = nums(f[4]);
      t = nums(f[5]);
    }
    if (f.size() != 7 || R.size() != 9 || t.size() != 3) {
      return absl::InvalidArgumentError(absl::StrCat(path, ":", line_no, ": malformed row"));
    }
    BopResult r;
    try {
      r.scene_id = std::stoi(f[0]);
      r.im_id = std::stoi(f[1]);
      r.obj_id = std::stoi(f[2]);
      r.score = std::stod(f[3]);
      r.time_s = std::stod(f[6]);
    } catch (const std::exception&) {
      return absl::InvalidArgumentError(absl::StrCat(path, ":", line_no, ": malformed number"));
    }
    for (int i = 0; i < 9; ++i) r.pose.linear()(i / 3, i % 3) = R[i];
    for (int i = 0; i < 3; ++i) r.pose.translation()[i] = t[i] * 1e-3;
    rows.push_back(r);
  }
  return rows;
}

std::string BopDataset::SceneInfo(int scene_id, const std::string& key) const {
  std::ifstream in(std::filesystem::path(split_dir_) / BopId(scene_id) / "scene_info.json");
  if (!in) return "";
  const nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  return j.is_object() && j.contains(key) && j[key].is_string() ? j[key].get<std::string>() : "";
}

}  // namespace scenepose
