// ICRA'16 hierarchical semantic parsing (Li, Bohren, Carlson, Hager, "Hierarchical Semantic
// Parsing for Object Pose Estimation in Densely Cluttered Scenes"):
//
//  - local responses (Sec. III-A): CSHOT at every 3 mm voxel (radius 0.02 m), each part
//    soft-assigned to its K = 20 nearest of 200 codewords (Eq. 1, beta < 0): x_i = [mu_c, mu_d];
//  - generalized pooling (Sec. III-B, Eq. 2-4): a point's response goes to the region of its
//    nearest seed in each pooling domain: LAB (N_LAB = 5 gridding levels), SIFT (400 seeds;
//    keypoints of several detectors, pooled when their pixel has a point with a valid CSHOT)
//    and FPFH (400 seeds); sums per region, each region L2-normalised;
//  - the region hierarchy (Sec. IV-A, region_hierarchy.h) over PCL supervoxels, with features
//    propagated by Eq. 5: the pooled sums of the supervoxels of a region add up and are
//    normalised afterwards; nothing is pooled again per region;
//  - two stages (Sec. IV-C): per-environment foreground / background SVMs on O_1..O_3 with
//    LAB features over the whole scene, then multi-class SVMs on O_2..O_5 of the foreground
//    with all three domains; one SVM per order set; a supervoxel takes the label of the
//    best-scoring region that contains it.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/frame.h"
#include "core/scratch_budget.h"
#include "features/codebook.h"
#include "geometry/supervoxels.h"
#include "segmentation/linear_svm.h"
#include "segmentation/region_hierarchy.h"

namespace scenepose {

struct HierarchicalOptions {
  double voxel_m = 0.003;         ///< downsampling leaf (ICRA'16 Sec. VI: 0.003 m), metres, > 0
  double normal_radius_m = 0.02;  ///< normal radius (Sec. VI: 0.02 m), > 0
  double cshot_radius_m = 0.02;   ///< CSHOT radius (Sec. VI: 0.02 m), > 0
  double fpfh_radius_m = 0.02;    ///< FPFH radius (Sec. VI: 0.02 m), > 0
  int codewords = 200;            ///< codewords per CSHOT part (Sec. VI: 200), >= 1
  int codebook_samples = 20000;   ///< CSHOT descriptors sampled per codebook, >= codewords
  int soft_knn = 20;              ///< K nearest codewords of Eq. 1 (Sec. VI: 20), 1..codewords
  double beta = -10.0;            ///< beta of Eq. 1 (the paper: negative), < 0
  int lab_levels = 5;             ///< N_LAB gridding levels of the LAB domain (Sec. VI: 5), 1..8
  int sift_seeds = 400;           ///< |W^SIFT| by hierarchical k-means (Sec. VI: 400), >= 1
  int fpfh_seeds = 400;           ///< |W^FPFH| (Sec. VI: 400), >= 1
  int seed_samples = 20000;       ///< SIFT / FPFH descriptors sampled to learn the seeds
  /// SIFT detectors (Sec. VI: sigma in (0.7, 1.6), no edge or contrast threshold), one per sigma.
  std::vector<double> sift_sigmas{0.7, 1.0, 1.3, 1.6};
  int sift_max_keypoints = 1500;  ///< strongest keypoints kept per detector, >= 1
  int seed_trees = 4;             ///< kd-trees of the nearest-seed search (OpenCV FLANN), >= 1
  int seed_checks = 64;           ///< leaves checked per query, >= 1
  SupervoxelOptions supervoxels;
  int foreground_orders = 3;   ///< H_f = O_1..O_3 (Sec. VI), 1..5
  int object_orders = 5;       ///< H_m = O_2..O_5 (Sec. VI, no SVM for O_1), 2..6
  int regions_per_order = 20;  ///< training regions sampled per order set and view, >= 1
  /// Not in the paper, a bound on the work and memory of one frame: an order set of H_m that
  /// would exceed this many regions is not built (nor the orders above it; the result says
  /// which order it stopped at); in H_f or in training it is RESOURCE_EXHAUSTED. >= 1.
  int max_regions_per_order = 1000000;
  bool use_lab = true, use_sift = true, use_fpfh = true;  ///< pooling domains of the object stage
  LinearSvmOptions svm = LiblinearSvm();  ///< linear SVMs (liblinear; libsvm with svm.solver)
  uint64_t seed = 1;                      ///< sampling, k-means

  absl::Status Validate() const;
};

/// One pooling region's unnormalised pooled codes (Eq. 3 before the division).
struct PooledBlock {
  int32_t region = 0;   ///< global pooling region: LAB, then SIFT seeds, then FPFH seeds
  SparseFeature codes;  ///< (code index in [0, codes), sum of responses), sorted by index
  double norm = 0.0;    ///< L2 norm of `codes`
};
using PooledFeature = std::vector<PooledBlock>;  ///< sorted by region

/// The layout of the pooled representation (Eq. 4).
struct PoolingLayout {
  int codes = 0;  ///< response dims: colour codewords + shape codewords
  int lab_regions = 0, sift_regions = 0, fpfh_regions = 0;
  int regions() const { return lab_regions + sift_regions + fpfh_regions; }
  int dim() const { return regions() * codes; }
  int lab_dim() const { return lab_regions * codes; }  ///< the foreground stage's features
};

/// Which pooling domains a feature uses (the foreground stage: LAB only).
struct PoolingDomains {
  bool lab = true, sift = true, fpfh = true;
  bool Uses(int32_t region, const PoolingLayout& layout) const {
    if (region < layout.lab_regions) return lab;
    if (region < layout.lab_regions + layout.sift_regions) return sift;
    return fpfh;
  }
};

struct HierarchicalEnvironment {
  std::string name;
  std::vector<float> lab_histogram;  ///< of its background points over the LAB regions, sums to 1
  std::vector<LinearClassifier>
      foreground;  ///< O_1..O_F: classes 0 (background) and 1 (foreground)
};

struct HierarchicalModel {
  HierarchicalOptions options;
  Codebook color, shape;            ///< CSHOT codebooks (Eq. 1's d_k)
  Codebook sift_seeds, fpfh_seeds;  ///< W^SIFT, W^FPFH
  std::vector<HierarchicalEnvironment> environments;
  std::vector<LinearClassifier> objects;  ///< O_2..O_M, element k-2: classes = object ids

  PoolingLayout layout() const;
  PoolingDomains object_domains() const {
    return {options.use_lab, options.use_sift, options.use_fpfh};
  }
  absl::Status Validate() const;
  /// Files `dir`/codebook_{color,shape}.bin, seeds_{sift,fpfh}.bin, objects_oK.svm and
  /// env_N_oK.svm, environments.json (names and histograms).
  absl::Status Save(const std::string& dir) const;
  static absl::StatusOr<HierarchicalModel> Load(const std::string& dir,
                                                const HierarchicalOptions& options);
  /// Index of the environment `name`; "" = the one whose background colours are closest to
  /// `frame_histogram` (histogram intersection). NOT_FOUND for an unknown name.
  absl::StatusOr<int> ChooseEnvironment(const std::string& name,
                                        const std::vector<float>& frame_histogram) const;
};

/// Eq. 1: the responses of one descriptor to its `knn` nearest codewords,
/// mu_j = exp(beta d_j) / sum_k exp(beta d_k) over the neighbours, written with `offset` added
/// to the codeword index. Sums to 1 (an empty codebook gives nothing).
void SoftAssign(const Codebook& codebook,
                const float* row,
                int knn,
                double beta,
                int offset,
                SparseFeature* out);

/// A frame (or a training view) as the hierarchy sees it.
struct HierarchicalScene {
  OrientedPoints cloud;        ///< voxel points with CSHOT responses
  std::vector<int32_t> pixel;  ///< per point: its linear pixel index
  Supervoxels supervoxels;
  SupervoxelGraph graph;
  std::vector<PooledFeature> pooled;  ///< per supervoxel, unnormalised (Eq. 5's parts)
  std::vector<float> lab_histogram;   ///< of the points over the LAB regions, sums to 1
  double descriptors_ms = 0, codes_ms = 0, supervoxels_ms = 0, pooling_ms = 0;
  size_t descriptor_bytes = 0;
};

/// Voxels, CSHOT, codes, supervoxels and the pooled features of the pixels `mask` accepts
/// (empty = every pixel with depth). `full` adds the SIFT and FPFH domains (the object stage);
/// without it only LAB is pooled.
absl::StatusOr<HierarchicalScene> DescribeScene(const Frame& frame,
                                                const std::vector<uint8_t>& mask,
                                                const HierarchicalModel& model,
                                                bool full,
                                                int threads,
                                                ScratchBudget* budget = nullptr);

/// Eq. 5 made explicit: the normalised feature of `region` (sum of its supervoxels' pooled
/// codes, each pooling region L2-normalised), over the pooling regions of `domains`.
SparseFeature RegionFeature(const std::vector<PooledFeature>& pooled,
                            const Region& region,
                            const PoolingLayout& layout,
                            const PoolingDomains& domains);

/// Scores regions with one linear SVM without building their features: per pooling block, a
/// region's class dots are the sums of its supervoxels' dots (the division by the block's
/// norm is the only non-linear step, and only that needs the summed codes).
class RegionScorer {
 public:
  RegionScorer(const std::vector<PooledFeature>& pooled,
               const LinearClassifier& svm,
               const PoolingLayout& layout,
               const PoolingDomains& domains);
  /// Decision value per class of svm.classes(); equal (to float rounding) to
  /// svm.Scores(RegionFeature(...)).
  std::vector<float> Scores(const Region& region) const;

 private:
  struct BlockDots {
    int32_t region;
    int block;  ///< index into the supervoxel's PooledFeature
    std::vector<float> dots;
  };
  const std::vector<PooledFeature>& pooled_;
  const LinearClassifier& svm_;
  int codes_;
  std::vector<std::vector<BlockDots>> dots_;  ///< per supervoxel
};

struct HierarchicalSegmentation {
  LabelImage labels;        ///< object id per pixel, 0 = background
  LabelImage foreground;    ///< 1 per pixel the foreground stage (O_1..O_F) keeps, else 0
  Image<float> confidence;  ///< per pixel: 1 / (1 + exp(-best region score)), labelled pixels only
  std::string environment;  ///< the foreground stage's environment
  /// Per voxel point (HierarchicalScene::cloud): foreground after O_1, O_1+O_2, ... (Table II
  /// foreground columns), and its object label after O_2, O_2+O_3, ... (object columns).
  std::vector<std::vector<uint8_t>> foreground_by_order;
  std::vector<std::vector<int>> object_by_order;
  std::vector<int32_t> point_pixel;    ///< per voxel point: its pixel
  std::vector<int> regions_per_order;  ///< |O_k| scored in H_f then H_m (0 = not built)
  /// The highest order of H_m built: below options.object_orders when an order would have
  /// exceeded max_regions_per_order.
  int object_orders_used = 0;
  int supervoxels = 0, foreground_supervoxels = 0;
  double descriptors_ms = 0, supervoxels_ms = 0, pooling_ms = 0, foreground_ms = 0, objects_ms = 0;
  size_t descriptor_bytes = 0;
};

/// Both stages on the pixels `mask` accepts; `environment` "" = chosen from the colours.
absl::StatusOr<HierarchicalSegmentation> SegmentHierarchical(const Frame& frame,
                                                             const std::vector<uint8_t>& mask,
                                                             const HierarchicalModel& model,
                                                             const std::string& environment,
                                                             int threads,
                                                             ScratchBudget* budget = nullptr);

/// A training view: `labels` marks the pixels of object `class_id`.
struct HierarchicalObjectView {
  Frame frame;
  LabelImage labels;
  int class_id = 0;
};
/// One environment's object-free frames (`mask`: the pixels to use, e.g. off the support plane;
/// empty = all with depth).
struct HierarchicalBackgroundFrame {
  Frame frame;
  std::vector<uint8_t> mask;
};
struct HierarchicalTrainingInput {
  int views = 0;
  std::function<absl::StatusOr<HierarchicalObjectView>(int)> view;
  std::vector<std::string> environments;
  std::vector<int> background_frames;  ///< per environment
  std::function<absl::StatusOr<HierarchicalBackgroundFrame>(int env, int i)> background;
};
struct HierarchicalTrainingReport {
  int views = 0, background_frames = 0;
  std::vector<int> foreground_samples, object_samples;  ///< per order set
  double descriptors_s = 0, codebooks_s = 0, features_s = 0, svm_s = 0;
  std::vector<double> svm_s_per_order;  ///< objects O_2.. then each environment's O_1..
};

absl::StatusOr<HierarchicalModel> TrainHierarchical(
    const HierarchicalTrainingInput& input,
    const HierarchicalOptions& options,
    int threads,
    const std::function<void(const std::string&)>& progress,
    HierarchicalTrainingReport* report);

}  // namespace scenepose
