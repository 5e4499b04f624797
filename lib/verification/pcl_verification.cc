#include "verification/pcl_verification.h"

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/recognition/hv/hv_go.h>
#include <pcl/recognition/hv/hv_papazov.h>

#include <cmath>
#include <unordered_map>

#include "core/status_macros.h"
#include "verification/verifier.h"

namespace scenepose {
namespace {

using Cloud = pcl::PointCloud<pcl::PointXYZ>;

/// The candidate's points the camera sees: facing it, the nearest on their pixel (a z-buffer
/// of the points themselves) and not behind the observed surface by more than
/// `occlusion_m`. PCL's own occlusion reasoning (occlusion_reasoning::ZBuffering) is not
/// used: in 1.13 its computeDepthMap fills only cx * cy entries (the principal point's
/// coordinates, about a quarter) of its cx_ * cy_ depth buffer and reads the rest
/// uninitialised, so the visible models, and the verdicts, change from run to run.
Cloud::Ptr VisiblePoints(const Frame& frame, const PclCandidate& c, double occlusion_m) {
  const Intrinsics& k = frame.intrinsics;
  const Eigen::Isometry3f T = c.pose.cast<float>();
  std::vector<Vec3f> pts;
  std::vector<int> pix;
  std::unordered_map<int, float> nearest;
  for (size_t i = 0; i < c.object->points.size(); ++i) {
    const Vec3f p = T * c.object->points.points[i];
    if (p.z() <= 0.05f || (T.linear() * c.object->points.normals[i]).dot(p) >= 0.0f) continue;
    const int u = static_cast<int>(std::lround(k.fx * p.x() / p.z() + k.cx));
    const int v = static_cast<int>(std::lround(k.fy * p.y() / p.z() + k.cy));
    if (u < 0 || v < 0 || u >= k.width || v >= k.height) continue;
    const int idx = v * k.width + u;
    auto [it, fresh] = nearest.emplace(idx, p.z());
    if (!fresh) it->second = std::min(it->second, p.z());
    pts.push_back(p);
    pix.push_back(idx);
  }
  Cloud::Ptr out(new Cloud);
  for (size_t i = 0; i < pts.size(); ++i) {
    if (pts[i].z() > nearest[pix[i]] + 0.005f) continue;  // hidden by the object itself
    const float zo = frame.depth.data[pix[i]];
    if (zo > 0.0f && pts[i].z() > zo + occlusion_m) continue;  // hidden by the scene
    out->push_back(pcl::PointXYZ(pts[i].x(), pts[i].y(), pts[i].z()));
  }
  return out;
}

}  // namespace

absl::StatusOr<std::vector<bool>> PclVerify(const Frame& frame,
                                            const std::vector<uint8_t>& explainable,
                                            const std::vector<PclCandidate>& candidates,
                                            bool papazov,
                                            const PclVerifierOptions& o) {
  SP_RETURN_IF_ERROR(frame.Validate());
  const Intrinsics& k = frame.intrinsics;
  if (candidates.empty()) return std::vector<bool>();
  // The explainable points are the scene to explain.
  Cloud::Ptr scene(new Cloud);
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      const float z = frame.depth.at(u, v);
      if (!(z > 0.0f) ||
          (!explainable.empty() && !explainable[static_cast<size_t>(v) * k.width + u]))
        continue;
      scene->push_back(pcl::PointXYZ(static_cast<float>((u - k.cx) * z / k.fx),
                                     static_cast<float>((v - k.cy) * z / k.fy), z));
    }
  std::vector<Cloud::ConstPtr> complete, visible;
  for (const auto& c : candidates) {
    Cloud::Ptr m(new Cloud);
    const Eigen::Isometry3f T = c.pose.cast<float>();
    for (const auto& q : c.object->points.points) {
      const Vec3f p = T * q;
      m->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
    }
    complete.push_back(m);
    visible.push_back(VisiblePoints(frame, c, o.occlusion_threshold_m));
  }
  std::vector<bool> mask;
  // What both verifiers share: the scene, the visible and complete models, verify.
  auto run = [&](auto& hv) {
    hv.setResolution(static_cast<float>(o.resolution_m));
    hv.setInlierThreshold(static_cast<float>(o.inlier_threshold_m));
    hv.setOcclusionThreshold(static_cast<float>(o.occlusion_threshold_m));
    hv.setSceneCloud(scene);
    hv.addModels(visible, false);
    hv.addCompleteModels(complete);
    hv.verify();
    hv.getMask(mask);
  };
  try {
    if (papazov) {
      pcl::PapazovHV<pcl::PointXYZ, pcl::PointXYZ> hv;
      hv.setSupportThreshold(static_cast<float>(o.papazov_support));
      hv.setPenaltyThreshold(static_cast<float>(o.papazov_penalty));
      hv.setConflictThreshold(static_cast<float>(o.papazov_conflict));
      run(hv);
    } else {
      pcl::GlobalHypothesesVerification<pcl::PointXYZ, pcl::PointXYZ> go;
      go.setRegularizer(static_cast<float>(o.go_regularizer));
      go.setClutterRegularizer(static_cast<float>(o.go_clutter_regularizer));
      go.setRadiusClutter(static_cast<float>(o.go_clutter_radius_m));
      go.setDetectClutter(true);
      run(go);
    }
  } catch (const std::exception& e) {
    return absl::InternalError(std::string("pcl verifier: ") + e.what());
  }
  if (mask.size() != candidates.size()) {
    return absl::InternalError("pcl verifier: the mask does not cover every candidate");
  }
  return mask;
}

}  // namespace scenepose
