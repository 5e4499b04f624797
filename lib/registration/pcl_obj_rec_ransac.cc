#include "registration/pcl_obj_rec_ransac.h"

#include <chrono>
#include <list>

// GCC 12 reports a false -Warray-bounds inside Eigen's SSE loads instantiated by PCL's
// recognition headers; it is not in our code.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Warray-bounds"
#include <pcl/recognition/ransac_based/obj_rec_ransac.h>
#pragma GCC diagnostic pop

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "core/timing.h"
#include "geometry/voxel_grid.h"

namespace scenepose {
namespace {

// PCL's examples work in millimetres; its internal discretisations scale with voxel_size,
// but feeding millimetres keeps us on the path its authors tested.
constexpr float kMm = 1000.0f;

/// Exposes the thresholds PCL 1.13 fixes in its constructor (protected members).
class ConfigurableOrr : public pcl::recognition::ObjRecRANSAC {
 public:
  ConfigurableOrr(float pair_width, float voxel, const PclObjRecRansacOptions& o)
      : ObjRecRANSAC(pair_width, voxel) {
    visibility_ = static_cast<float>(o.visibility);
    relative_obj_size_ = static_cast<float>(o.relative_object_size);
    relative_num_of_illegal_pts_ = static_cast<float>(o.relative_num_of_illegal_pts);
    intersection_fraction_ = static_cast<float>(o.intersection_fraction);
    setMaxCoplanarityAngleDegrees(static_cast<float>(o.max_coplanarity_angle_deg));
  }
};

void ToPcl(const OrientedPoints& in,
           const Eigen::Isometry3f& T,
           pcl::PointCloud<pcl::PointXYZ>* p,
           pcl::PointCloud<pcl::Normal>* n) {
  for (size_t i = 0; i < in.size(); ++i) {
    const Vec3f q = (T * in.points[i]) * kMm;
    const Vec3f m = T.linear() * in.normals[i];
    p->push_back(pcl::PointXYZ(q.x(), q.y(), q.z()));
    n->push_back(pcl::Normal(m.x(), m.y(), m.z()));
  }
}

}  // namespace

struct PclObjRecRansac::Impl {
  struct Entry {
    int id;
    std::string name;
    OrientedPoints test_points;
    std::unique_ptr<ConfigurableOrr> orr;
    std::unique_ptr<std::mutex> mutex = std::make_unique<std::mutex>();
  };
  PclObjRecRansacOptions options;
  std::vector<Entry> entries;
};

absl::Status PclObjRecRansacOptions::Validate() const {
  SP_RETURN_IF_ERROR(scoring.Validate());
  if (!(pair_width_fraction > 0 && pair_width_fraction <= 1))
    return absl::InvalidArgumentError("pcl pair_width_fraction must be in (0, 1]");
  if (!(voxel_m > 0)) return absl::InvalidArgumentError("pcl voxel_m must be > 0");
  if (!(success_probability > 0 && success_probability < 1))
    return absl::InvalidArgumentError("pcl success_probability must be in (0, 1)");
  return absl::OkStatus();
}

PclObjRecRansac::PclObjRecRansac(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
PclObjRecRansac::~PclObjRecRansac() = default;

absl::StatusOr<std::unique_ptr<PclObjRecRansac>> PclObjRecRansac::Create(
    const std::vector<ModelInput>& models, const PclObjRecRansacOptions& o) {
  SP_RETURN_IF_ERROR(o.Validate());
  auto impl = std::make_unique<Impl>();
  impl->options = o;
  for (const auto& m : models) {
    const double diameter = m.diameter_m > 0 ? m.diameter_m : Diameter(m.surface.points);
    Impl::Entry e;
    e.id = m.id;
    e.name = m.name;
    SP_ASSIGN_OR_RETURN(auto vox, VoxelDownsample(m.surface, {o.voxel_m}));
    e.test_points = vox.cloud;
    e.orr = std::make_unique<ConfigurableOrr>(
        static_cast<float>(o.pair_width_fraction * diameter) * kMm,
        static_cast<float>(o.voxel_m) * kMm, o);
    pcl::PointCloud<pcl::PointXYZ> pts;
    pcl::PointCloud<pcl::Normal> nrm;
    ToPcl(vox.cloud, Eigen::Isometry3f::Identity(), &pts, &nrm);
    try {
      if (!e.orr->addModel(pts, nrm, std::to_string(m.id))) {
        return absl::InvalidArgumentError(absl::StrCat("pcl: could not add model ", m.id));
      }
    } catch (const std::exception& ex) {
      return absl::InternalError(absl::StrCat("pcl: addModel ", m.id, ": ", ex.what()));
    }
    impl->entries.push_back(std::move(e));
  }
  return std::unique_ptr<PclObjRecRansac>(new PclObjRecRansac(std::move(impl)));
}

absl::StatusOr<RecognitionResult> PclObjRecRansac::Recognize(const RecognitionScene& scene,
                                                             const RecognitionRequest& req) const {
  const SteadyTime t0 = Now();
  SP_RETURN_IF_ERROR(scene.Validate());
  for (int id : req.object_ids) {
    bool known = false;
    for (const auto& e : impl_->entries) known |= e.id == id;
    if (!known) return absl::InvalidArgumentError(absl::StrCat("unknown object id ", id));
  }
  RecognitionResult result;
  if (scene.points->size() < 10) return result;
  pcl::PointCloud<pcl::PointXYZ> pts;
  pcl::PointCloud<pcl::Normal> nrm;
  ToPcl(*scene.points, Eigen::Isometry3f::Identity(), &pts, &nrm);
  const SceneView view(*scene.intrinsics, *scene.depth, *scene.explainable, req.already_explained,
                       impl_->options.scoring.match_tolerance_m);
  for (const auto& e : impl_->entries) {
    if (!req.object_ids.empty() &&
        std::find(req.object_ids.begin(), req.object_ids.end(), e.id) == req.object_ids.end()) {
      continue;
    }
    std::list<pcl::recognition::ObjRecRANSAC::Output> out;
    {
      std::lock_guard<std::mutex> lock(*e.mutex);
      try {
        e.orr->recognize(pts, nrm, out, impl_->options.success_probability);
      } catch (const std::exception& ex) {
        return absl::InternalError(absl::StrCat("pcl: recognize: ", ex.what()));
      }
      result.stats.accepted += static_cast<int64_t>(e.orr->getAcceptedHypotheses().size());
    }
    for (const auto& o : out) {
      Eigen::Isometry3f T = Eigen::Isometry3f::Identity();
      for (int i = 0; i < 9; ++i) T.linear()(i / 3, i % 3) = o.rigid_transform_[i];
      for (int i = 0; i < 3; ++i) T.translation()[i] = o.rigid_transform_[9 + i] / kMm;
      if (!T.matrix().allFinite()) continue;
      result.detections.push_back(view.Describe(e.id, e.name, e.test_points, T));
    }
  }
  std::stable_sort(result.detections.begin(), result.detections.end(),
                   [](const Detection& a, const Detection& b) { return a.score > b.score; });
  result.stats.ms = MsSince(t0);
  return result;
}

}  // namespace scenepose
