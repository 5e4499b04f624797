// ISRR'15 semantic segmentation (Li, Bohren, Hager, "Bridging the Robot Perception Gap With
// Mid-Level Vision", Sec. 3.1): CSHOT at every 5 mm voxel of the scene, split into colour and
// shape parts and hard-coded against a codebook each (Eq. 2); the codes are sum-pooled over
// 100 LAB colour regions (Eq. 3) and over image windows through integral images at 1/5 of the
// frame (Eq. 4-5), windows sized to a 0.03 m box at their depth (Eq. 6); a linear SVM labels
// every window, windows vote for their points, each point takes the majority label.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/frame.h"
#include "core/scratch_budget.h"
#include "features/codebook.h"
#include "features/cshot.h"
#include "pooling/integral_pooling.h"
#include "segmentation/linear_svm.h"

namespace scenepose {

struct MidlevelOptions {
  double voxel_m = 0.005;  ///< downsampling leaf (ISRR'15 Sec. 3.1.1, footnote 2), metres, > 0
  double normal_radius_m = 0.03;  ///< normal estimation radius (Sec. 4: 0.03 m), metres, > 0
  double cshot_radius_m = 0.03;   ///< CSHOT support radius (Sec. 4: 0.03 m), metres, > 0
  int codewords = 200;            ///< K per CSHOT part, hierarchical k-means (Sec. 4: 200), >= 1
  int codebook_samples =
      20000;                  ///< descriptors sampled across all training views per codebook, >= K
  int lab_levels = 4;         ///< LAB pooling levels (Sec. 4: 4, so 100 regions), 1..8
  int integral_scale = 5;     ///< integral images at 1/scale of the frame (Sec. 4: 5), >= 1
  double window_m = 0.03;     ///< w_B = h_B of Eq. (6), metres, > 0
  int patches_per_view = 30;  ///< random training patches per view (Sec. 4: 30), >= 1
  /// A window needs at least this many points to be classified and to vote, >= 1.
  int min_window_points = 3;
  LinearSvmOptions svm = LiblinearSvm();  ///< linear SVMs (liblinear; libsvm with svm.solver)
  uint64_t seed = 1;                      ///< codebook sampling, k-means and patch sampling

  absl::Status Validate() const;
};

/// What training learns: the two codebooks and the window classifier. Class 0 is background.
struct MidlevelModel {
  MidlevelOptions options;
  Codebook color, shape;
  LinearClassifier svm;

  int codes_per_region() const { return color.size() + shape.size(); }
  int feature_dim() const { return LabRegionCount(options.lab_levels) * codes_per_region(); }
  bool has_background() const;
  absl::Status Validate() const;  ///< consistent sizes
};

/// The scene as the pooling stage sees it.
struct MidlevelScene {
  int grid_width = 0, grid_height = 0;  ///< integral-image grid (frame / integral_scale)
  double grid_fx = 0, grid_fy = 0;      ///< focal lengths on the grid, pixels
  std::vector<PoolingPoint> points;     ///< voxels with a valid CSHOT
  std::vector<float> grid_depth;        ///< per grid pixel: mean depth of its points, 0 = none
  double cshot_ms = 0, encode_ms = 0;
};

/// Voxel points (with colours and normals) and CSHOT descriptors of the masked pixels.
struct MidlevelDescriptors {
  OrientedPoints cloud;
  CshotDescriptors cshot;
  double ms = 0;
};
/// With a budget, the organised cloud and the descriptors are reserved there before they are
/// allocated (RESOURCE_EXHAUSTED when they do not fit).
absl::StatusOr<MidlevelDescriptors> ComputeMidlevelDescriptors(const Frame& frame,
                                                               const std::vector<uint8_t>& mask,
                                                               const MidlevelOptions& o,
                                                               int threads,
                                                               ScratchBudget* budget = nullptr);

/// The voxel points (with colours and normals) of the masked pixels: the first half of
/// ComputeMidlevelDescriptors, for callers that describe only some of them (ComputeCshotAt).
absl::StatusOr<OrientedPoints> MidlevelVoxels(const Frame& frame,
                                              const std::vector<uint8_t>& mask,
                                              const MidlevelOptions& o,
                                              int threads,
                                              ScratchBudget* budget = nullptr);

/// Encodes descriptors and projects the points onto the integral-image grid.
absl::StatusOr<MidlevelScene> BuildMidlevelScene(const Frame& frame,
                                                 const MidlevelDescriptors& d,
                                                 const MidlevelModel& model);

/// The window of Eq. (6) centred on grid pixel (u, v) at depth z.
PoolWindow WindowAt(const MidlevelScene& scene, int u, int v, float z, double window_m);

/// Per-region L2-normalised pooled feature (Eq. 3 with Sec. 3.1.1's normalisation).
SparseFeature NormalisePooled(const SparseCounts& counts, int codes_per_region);

struct MidlevelSegmentation {
  LabelImage labels;            ///< full frame: object id per pixel, 0 = background / none
  Image<float> confidence;      ///< full frame: winning share of the votes, in [0, 1]
  double cshot_ms = 0;          ///< descriptors incl. voxel grid and normals (Table 2 S-CSHOT)
  double integral_ms = 0;       ///< encoding + integral images (Table 2 S-Int)
  double windows_ms = 0;        ///< window classification and voting (Table 2 S-Det)
  size_t integral_bytes = 0;    ///< memory of the integral images
  size_t descriptor_bytes = 0;  ///< memory of the CSHOT descriptors (the larger scratch)
  int windows = 0, points = 0, occupied_cells = 0;
};

/// Segments the pixels `mask` accepts (depth-sized; empty = every pixel with depth).
absl::StatusOr<MidlevelSegmentation> SegmentMidlevel(const Frame& frame,
                                                     const std::vector<uint8_t>& mask,
                                                     const MidlevelModel& model,
                                                     int threads,
                                                     ScratchBudget* budget = nullptr);

/// One training view: `labels` marks the pixels of class `class_id` (object id, or 0 for an
/// object-free background view, where every pixel with depth is background).
struct MidlevelTrainingView {
  Frame frame;
  LabelImage labels;
  int class_id = 0;
};

struct MidlevelTrainingReport {
  int views = 0, patches = 0, classes = 0;
  int color_codewords = 0, shape_codewords = 0;
  double descriptor_s = 0, codebook_s = 0, patches_s = 0, svm_s = 0;
  double train_accuracy = 0;  ///< of the SVM on its own patches
};

/// Learns codebooks from descriptors sampled across all views, then the SVM from
/// `patches_per_view` random windows per view. `views` is read through `get(i)` so that
/// callers can stream them from disk; `progress` (may be empty) gets one line per step.
absl::StatusOr<MidlevelModel> TrainMidlevel(
    int num_views,
    const std::function<absl::StatusOr<MidlevelTrainingView>(int)>& get,
    const MidlevelOptions& options,
    int threads,
    const std::function<void(const std::string&)>& progress,
    MidlevelTrainingReport* report);

}  // namespace scenepose
