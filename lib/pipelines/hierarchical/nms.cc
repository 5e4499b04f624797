#include "pipelines/hierarchical/nms.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "render/rasterizer.h"

namespace scenepose {

absl::Status NmsOptions::Validate() const {
  if (!(delta_d_m > 0)) return absl::InvalidArgumentError("nms: delta_d_m must be > 0");
  if (!(max_iou > 0 && max_iou <= 1))
    return absl::InvalidArgumentError("nms: max_iou must be in (0, 1]");
  if (max_vertices < 1) return absl::InvalidArgumentError("nms: max_vertices must be >= 1");
  if (!(min_class_share >= 0 && min_class_share <= 1))
    return absl::InvalidArgumentError("nms: min_class_share must be in [0, 1]");
  return absl::OkStatus();
}

int64_t SceneGrid::Key(int x, int y, int z) const {
  return (int64_t(x + (1 << 20)) << 42) | (int64_t(y + (1 << 20)) << 21) | int64_t(z + (1 << 20));
}

SceneGrid::SceneGrid(const std::vector<Vec3f>& scene, double delta_d_m) : cell_(delta_d_m) {
  std::vector<std::pair<int64_t, Vec3f>> keyed;
  keyed.reserve(scene.size());
  for (const Vec3f& p : scene) {
    if (!p.allFinite()) continue;
    keyed.emplace_back(Key(int(std::floor(p.x() / cell_)), int(std::floor(p.y() / cell_)),
                           int(std::floor(p.z() / cell_))),
                       p);
  }
  std::sort(keyed.begin(), keyed.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  for (const auto& [key, p] : keyed) {
    if (keys_.empty() || keys_.back() != key) {
      keys_.push_back(key);
      cells_.emplace_back();
    }
    cells_.back().push_back(p);
  }
}

bool SceneGrid::Near(const Vec3f& p) const {
  const int x = int(std::floor(p.x() / cell_)), y = int(std::floor(p.y() / cell_)),
            z = int(std::floor(p.z() / cell_));
  const double r2 = cell_ * cell_;
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const auto it = std::lower_bound(keys_.begin(), keys_.end(), Key(x + dx, y + dy, z + dz));
        if (it == keys_.end() || *it != Key(x + dx, y + dy, z + dz)) continue;
        for (const Vec3f& q : cells_[it - keys_.begin()])
          if ((q - p).squaredNorm() < r2) return true;
      }
  return false;
}

int SceneGrid::Q(const std::vector<Vec3f>& model,
                 const Eigen::Isometry3d& pose,
                 int max_vertices) const {
  const size_t step = std::max<size_t>(1, model.size() / size_t(max_vertices));
  const Eigen::Isometry3f T = pose.cast<float>();
  int q = 0;
  for (size_t i = 0; i < model.size(); i += step) q += Near(T * model[i]);
  return q;
}

double ClassShare(const DepthImage& rendered,
                  const DepthImage& depth,
                  const LabelImage& labels,
                  int object_id,
                  double delta_d_m) {
  size_t visible = 0, inside = 0;
  const size_t n = std::min({rendered.size(), depth.size(), labels.size()});
  for (size_t p = 0; p < n; ++p) {
    const float r = rendered.data[p], d = depth.data[p];
    if (!(r > 0) || !(d > 0) || std::abs(r - d) >= delta_d_m) continue;
    ++visible;
    inside += labels.data[p] == object_id;
  }
  return visible == 0 ? 0.0 : double(inside) / double(visible);
}

absl::StatusOr<NmsResult> SuppressNonMaxima(const ModelBundle& bundle,
                                            std::vector<Detection> dets,
                                            const std::vector<Vec3f>& scene,
                                            const Intrinsics& k,
                                            const NmsOptions& o,
                                            const DepthImage* depth,
                                            const LabelImage* labels) {
  SP_RETURN_IF_ERROR(o.Validate());
  const bool consistency = o.min_class_share > 0;
  if (consistency) {
    const auto fits = [&k](const auto* img) {
      return img != nullptr && img->width == k.width && img->height == k.height;
    };
    if (!fits(depth) || !fits(labels)) {
      return absl::InvalidArgumentError(
          "nms: min_class_share needs the frame's depth and the class labels, both of the "
          "intrinsics' size");
    }
  }
  const SceneGrid grid(scene, o.delta_d_m);
  NmsResult out;
  std::vector<int> q;
  std::vector<std::vector<int32_t>> mask;  // projected pixels, sorted
  std::vector<Detection> candidates;
  for (Detection& d : dets) {
    const BundleObject* obj = bundle.Find(d.object_id);
    if (obj == nullptr)
      return absl::NotFoundError(absl::StrCat("nms: unknown object id ", d.object_id));
    SP_ASSIGN_OR_RETURN(RenderResult img, Render({RenderObjectOf(*obj, d.pose)}, k));
    if (consistency &&
        ClassShare(img.depth, *depth, *labels, d.object_id, o.delta_d_m) < o.min_class_share) {
      ++out.inconsistent;
      continue;
    }
    q.push_back(grid.Q(obj->surface.points, d.pose, o.max_vertices));
    mask.emplace_back();
    for (size_t p = 0; p < img.depth.size(); ++p)
      if (img.depth.data[p] > 0) mask.back().push_back(static_cast<int32_t>(p));
    candidates.push_back(std::move(d));
  }
  dets = std::move(candidates);
  const size_t n = dets.size();
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return q[a] > q[b]; });
  std::vector<size_t> kept;
  for (size_t i : order) {
    bool drop = mask[i].empty();
    for (size_t j : kept) {
      if (drop) break;
      std::vector<int32_t> inter;
      std::set_intersection(mask[i].begin(), mask[i].end(), mask[j].begin(), mask[j].end(),
                            std::back_inserter(inter));
      const double uni = double(mask[i].size() + mask[j].size() - inter.size());
      drop = uni > 0 && inter.size() / uni > o.max_iou;
    }
    if (drop) {
      ++out.suppressed;
      continue;
    }
    kept.push_back(i);
    out.kept.push_back(std::move(dets[i]));
    out.q.push_back(q[i]);
  }
  return out;
}

}  // namespace scenepose
