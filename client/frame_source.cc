#include "frame_source.h"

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
  if (parts.size() != 4) return absl::InvalidArgumentError("--intrinsics wants fx,fy,cx,cy; got '" + text + "'");
  for (int i = 0; i < 4; ++i) {
    if (!absl::SimpleAtod(parts[i], &v[i])) {
      return absl::InvalidArgumentError("--intrinsics: '" + parts[i] + "' is not a number");
    }
  }
  Intrinsics k{v[0], v[1], v[2], v[3], width, height};
  SP_RETURN_IF_ERROR(k.Validate());
  return k;
}

absl::StatusOr<FrameSource> FrameSource::FromDataset(const std::string& dir, const std::string& split,
                                                     int scene, int frame) {
  SP_ASSIGN_OR_RETURN(BopDataset ds, BopDataset::Open(dir, split));
  FrameSource s;
  for (const auto& r : ds.frames()) {
    if ((scene < 0 || r.scene_id == scene) && (frame < 0 || r.im_id == frame)) s.refs_.push_back(r);
  }
  if (s.refs_.empty()) {
    return absl::NotFoundError(absl::StrCat("no frame matches --scene ", scene, " --frame ", frame, " in ", dir));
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

absl::StatusOr<FrameSource> FrameSource::FromImages(const std::string& depth_png, const std::string& color,
                                                    const Intrinsics& k, double metres_per_unit) {
  SourceFrame f;
  SP_ASSIGN_OR_RETURN(f.frame.depth, ReadDepthImage(depth_png, metres_per_unit));
  if (!color.empty()) {
    SP_ASSIGN_OR_RETURN(f.frame.color, ReadColorImage(color));
  }
  f.frame.intrinsics = k;
  f.frame.intrinsics.width = f.frame.depth.width;
  f.frame.intrinsics.height = f.frame.depth.height;
  f.frame.frame_id = depth_png;
  SP_RETURN_IF_ERROR(f.frame.Validate());
  FrameSource s;
  s.single_ = std::make_shared<const SourceFrame>(std::move(f));
  return s;
}

absl::StatusOr<SourceFrame> FrameSource::Get(size_t i) const {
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
