#include "frame_source.h"

#include <algorithm>
#include <filesystem>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "core/status_macros.h"
#include "io/image_io.h"
#include "io/pcd_frame.h"

namespace scenepose {

absl::StatusOr<Intrinsics> ParseIntrinsics(const std::string& text, int width, int height) {
  std::vector<std::string> parts = absl::StrSplit(text, ',');
  double v[4];
  if (parts.size() != 4)
    return absl::InvalidArgumentError("--intrinsics wants fx,fy,cx,cy; got '" + text + "'");
  for (int i = 0; i < 4; ++i) {
    if (!absl::SimpleAtod(parts[i], &v[i])) {
      return absl::InvalidArgumentError("--intrinsics: '" + parts[i] + "' is not a number");
    }
  }
  Intrinsics k{v[0], v[1], v[2], v[3], width, height};
  SP_RETURN_IF_ERROR(k.Validate());
  return k;
}

absl::StatusOr<FrameSource> FrameSource::FromDataset(const std::string& dir,
                                                     const std::string& split,
                                                     int scene,
                                                     int frame) {
  SP_ASSIGN_OR_RETURN(BopDataset ds, BopDataset::Open(dir, split));
  FrameSource s;
  for (const auto& r : ds.frames()) {
    if ((scene < 0 || r.scene_id == scene) && (frame < 0 || r.im_id == frame)) s.refs_.push_back(r);
  }
  if (s.refs_.empty()) {
    return absl::NotFoundError(
        absl::StrCat("no frame matches --scene ", scene, " --frame ", frame, " in ", dir));
  }
  s.dataset_ = std::make_shared<const BopDataset>(std::move(ds));
  return s;
}

absl::StatusOr<FrameSource> FrameSource::FromPcd(const std::string& path, const Intrinsics& k) {
  SourceFrame f;
  SP_ASSIGN_OR_RETURN(f.frame, LoadPcdFrame(path, k));
  FrameSource s;
  s.single_ = std::make_shared<const SourceFrame>(std::move(f));
  return s;
}

absl::StatusOr<FrameSource> FrameSource::FromFolder(const std::string& dir,
                                                    const Intrinsics& k,
                                                    double metres_per_unit) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    return absl::NotFoundError("--frames: " + dir + " is not a folder");
  auto files = [&](const fs::path& d, const std::string& ext) {
    std::vector<std::string> out;
    std::error_code e;
    if (!fs::is_directory(d, e)) return out;
    for (const auto& entry : fs::directory_iterator(d, e))
      if (entry.is_regular_file(e) && entry.path().extension() == ext)
        out.push_back(entry.path().string());
    std::sort(out.begin(), out.end());
    return out;
  };
  FrameSource s;
  s.folder_k_ = k;
  s.metres_per_unit_ = metres_per_unit;
  s.files_ = files(dir, ".pcd");
  if (s.files_.empty()) {
    s.files_ = files(fs::path(dir) / "depth", ".png");
    for (const std::string& depth : s.files_) {
      const std::string stem = fs::path(depth).stem().string();
      std::string color;
      for (const char* sub : {"rgb", "color"})
        for (const char* ext : {".png", ".jpg"})
          if (const fs::path c = fs::path(dir) / sub / (stem + ext);
              color.empty() && fs::exists(c, ec))
            color = c.string();
      s.colors_.push_back(color);
    }
  }
  if (s.files_.empty()) {
    return absl::NotFoundError("--frames: " + dir + " has no *.pcd and no depth/*.png");
  }
  // A BOP scene folder: its frames' camera poses, by image id (the file's stem).
  if (const fs::path cam = fs::path(dir) / "scene_camera.json"; fs::exists(cam, ec)) {
    SP_ASSIGN_OR_RETURN(s.camera_to_world_, ReadSceneCameraPoses(cam.string()));
  }
  return s;
}

namespace {

/// A depth PNG (and its registered colour image, if named) as a frame with `k`'s camera.
absl::StatusOr<Frame> ReadImageFrame(const std::string& depth_png,
                                     const std::string& color,
                                     const Intrinsics& k,
                                     double metres_per_unit) {
  Frame f;
  SP_ASSIGN_OR_RETURN(f.depth, ReadDepthImage(depth_png, metres_per_unit));
  if (!color.empty()) {
    SP_ASSIGN_OR_RETURN(f.color, ReadColorImage(color));
  }
  f.intrinsics = k;
  f.intrinsics.width = f.depth.width;
  f.intrinsics.height = f.depth.height;
  f.frame_id = depth_png;
  SP_RETURN_IF_ERROR(f.Validate());
  return f;
}

}  // namespace

absl::StatusOr<FrameSource> FrameSource::FromImages(const std::string& depth_png,
                                                    const std::string& color,
                                                    const Intrinsics& k,
                                                    double metres_per_unit) {
  SourceFrame f;
  SP_ASSIGN_OR_RETURN(f.frame, ReadImageFrame(depth_png, color, k, metres_per_unit));
  FrameSource s;
  s.single_ = std::make_shared<const SourceFrame>(std::move(f));
  return s;
}

absl::StatusOr<SourceFrame> FrameSource::Get(size_t i) const {
  if (!files_.empty()) {
    if (i >= files_.size())
      return absl::OutOfRangeError(absl::StrCat("frame ", i, " of ", files_.size()));
    SourceFrame f;
    if (colors_.empty()) {
      SP_ASSIGN_OR_RETURN(f.frame, LoadPcdFrame(files_[i], folder_k_));
    } else {
      SP_ASSIGN_OR_RETURN(f.frame,
                          ReadImageFrame(files_[i], colors_[i], folder_k_, metres_per_unit_));
    }
    f.frame.frame_id = std::filesystem::path(files_[i]).filename().string();
    int im_id = 0;
    if (absl::SimpleAtoi(std::filesystem::path(files_[i]).stem().string(), &im_id)) {
      if (auto c = camera_to_world_.find(im_id); c != camera_to_world_.end())
        f.frame.camera_to_world = c->second;
    }
    return f;
  }
  if (!dataset_) return *single_;
  SP_ASSIGN_OR_RETURN(BopFrame bf, dataset_->Read(refs_.at(i)));
  SourceFrame f;
  f.frame = std::move(bf.frame);
  f.scene_id = bf.ref.scene_id;
  f.im_id = bf.ref.im_id;
  f.has_gt = dataset_->has_ground_truth();
  f.gt = std::move(bf.gt);
  return f;
}

}  // namespace scenepose
