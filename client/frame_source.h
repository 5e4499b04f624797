// Where the client's frames come from: a BOP dataset (root or split folder), an organised
// PCD, or a depth PNG with an optional colour image.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "io/bop_dataset.h"

namespace scenepose {

struct SourceFrame {
  Frame frame;
  int scene_id = -1;  ///< -1 outside BOP datasets
  int im_id = -1;
  bool has_gt = false;
  std::vector<GtInstance> gt;
};

class FrameSource {
 public:
  /// `scene` / `frame` < 0 select all.
  static absl::StatusOr<FrameSource> FromDataset(const std::string& dir,
                                                 const std::string& split,
                                                 int scene,
                                                 int frame);
  static absl::StatusOr<FrameSource> FromPcd(const std::string& path, const Intrinsics& k);
  /// A folder of frames in name order: every organised *.pcd in `dir`, or (when it has none)
  /// every dir/depth/*.png with the colour image of the same stem in dir/rgb or dir/color
  /// (.png or .jpg), if any. NOT_FOUND for a folder with neither.
  static absl::StatusOr<FrameSource> FromFolder(const std::string& dir,
                                                const Intrinsics& k,
                                                double metres_per_unit);
  static absl::StatusOr<FrameSource> FromImages(const std::string& depth_png,
                                                const std::string& color,
                                                const Intrinsics& k,
                                                double metres_per_unit);

  size_t size() const { return dataset_ ? refs_.size() : !files_.empty() ? files_.size() : 1; }
  absl::StatusOr<SourceFrame> Get(size_t i) const;
  /// The dataset's models/ folder, empty when there is none.
  std::string models_dir() const { return dataset_ ? dataset_->models_dir() : std::string(); }

 private:
  std::shared_ptr<const BopDataset> dataset_;
  std::vector<BopFrameRef> refs_;
  std::shared_ptr<const SourceFrame> single_;
  // FromFolder: the frames' files (PCDs, or depth PNGs with their colour images, "" = none).
  std::vector<std::string> files_, colors_;
  /// --frames folder with a scene_camera.json: each image id's camera pose (cam_R_w2c / cam_t_w2c).
  std::map<int, Eigen::Isometry3d> camera_to_world_;
  Intrinsics folder_k_;
  double metres_per_unit_ = 0.001;
};

/// "fx,fy,cx,cy" (width and height from the image) -> intrinsics.
absl::StatusOr<Intrinsics> ParseIntrinsics(const std::string& text, int width, int height);

}  // namespace scenepose
