#include "registration/acceptance.h"

#include <Eigen/Cholesky>
#include <cmath>

namespace scenepose {

absl::Status AcceptanceOptions::Validate() const {
  if (!(match_tolerance_m > 0.0))
    return absl::InvalidArgumentError("match_tolerance_m must be > 0");
  for (double f : {min_score, min_visible_fraction, max_penalty_fraction}) {
    if (!(f >= 0.0 && f <= 1.0))
      return absl::InvalidArgumentError("acceptance fractions must be in [0, 1]");
  }
  return absl::OkStatus();
}

double PoseEvaluation::rms_m() const { return matched > 0 ? std::sqrt(sum_sq_m2 / matched) : 0.0; }

SceneView::SceneView(const Intrinsics& k,
                     const DepthImage& depth,
                     const std::vector<uint8_t>& explainable,
                     const std::vector<uint8_t>* explained,
                     double match_tolerance_m)
    : k_(k),
      fx_(static_cast<float>(k.fx)),
      fy_(static_cast<float>(k.fy)),
      cx_(static_cast<float>(k.cx)),
      cy_(static_cast<float>(k.cy)),
      depth_(depth),
      explainable_(explainable),
      explained_(explained),
      tol_(static_cast<float>(match_tolerance_m)) {}

PoseEvaluation SceneView::Evaluate(const OrientedPoints& model,
                                   size_t count,
                                   const Eigen::Isometry3f& T,
                                   std::vector<int>* matched_pixels,
                                   const EarlyRejection* reject) const {
  PoseEvaluation e;
  Run<true>(model, count, T, &e, matched_pixels, reject);
  return e;
}

void SceneView::Screen(const OrientedPoints& model,
                       size_t count,
                       const Eigen::Isometry3f& T,
                       PoseEvaluation* e,
                       std::vector<int>* matched_pixels,
                       const EarlyRejection* reject) const {
  Run<false>(model, count, T, e, matched_pixels, reject);
}

// The inner loop of every hypothesis test (half of recognition in callgrind), so per pose the
// camera matrix is folded into the rotation once: H = K R p + K t gives the pixel as
// (H.x / H.z, H.y / H.z) and H.z is the depth; the normal faces the camera when
// (R n) . (R p + t) = n . (p + R^T t) < 0, three products instead of a rotation and a dot.
template <bool kResiduals>
void SceneView::Run(const OrientedPoints& model,
                    size_t count,
                    const Eigen::Isometry3f& T,
                    PoseEvaluation* e,
                    std::vector<int>* matched_pixels,
                    const EarlyRejection* reject) const {
  count = std::min(count, model.size());
  const Eigen::Matrix3f R = T.linear();
  const Eigen::Vector3f t = T.translation();
  Eigen::Matrix3f K;
  K << fx_, 0.0f, cx_, 0.0f, fy_, cy_, 0.0f, 0.0f, 1.0f;
  const Eigen::Matrix3f M = K * R;
  const Eigen::Vector3f m = K * t;
  const Eigen::Vector3f a = R.transpose() * t;
  const int w = depth_.width, h = depth_.height;
  const float wf = static_cast<float>(w), hf = static_cast<float>(h);
  const float* depth = depth_.data.data();
  for (size_t i = static_cast<size_t>(e->tested); i < count; ++i) {
    if (reject != nullptr && (i & 7) == 0 && i > 0) {
      // Even if every remaining point matched, could the bounds still be met?
      const double rest = static_cast<double>(count - i);
      if (e->matched + rest < reject->min_score * (e->expected + rest) ||
          e->penalty > reject->max_penalty_fraction * (e->expected + rest) ||
          e->matched + rest < reject->min_visible_fraction * count) {
        e->rejected_early = true;
        return;
      }
    }
    ++e->tested;
    const Eigen::Vector3f& p = model.points[i];
    const Eigen::Vector3f& n = model.normals[i];
    if (n.x() * (p.x() + a.x()) + n.y() * (p.y() + a.y()) + n.z() * (p.z() + a.z()) >= 0.0f)
      continue;
    const float z = M(2, 0) * p.x() + M(2, 1) * p.y() + M(2, 2) * p.z() + m.z();
    if (z <= 0.0f) continue;
    const float iz = 1.0f / z;
    const float uf = (M(0, 0) * p.x() + M(0, 1) * p.y() + M(0, 2) * p.z() + m.x()) * iz + 0.5f;
    const float vf = (M(1, 0) * p.x() + M(1, 1) * p.y() + M(1, 2) * p.z() + m.y()) * iz + 0.5f;
    if (!(uf >= 0.0f && uf < wf && vf >= 0.0f && vf < hf)) continue;
    const int idx = static_cast<int>(vf) * w + static_cast<int>(uf);
    const float zs = depth[idx];
    if (!(zs > 0.0f)) continue;  // no measurement: no evidence either way
    const float dz = z - zs;
    if (dz > tol_) {
      ++e->occluded;  // behind the measured surface (another object, or its own front): neutral
      continue;
    }
    ++e->expected;
    if (dz < -tol_) {
      ++e->penalty;  // the camera would have seen this point in front of the measured surface
    } else if (Matchable(idx)) {
      ++e->matched;
      if constexpr (kResiduals) {
        const int u = idx % w, v = idx / w;
        // Distance to the measured surface along the model normal: the in-plane offset of
        // the pixel centre is sampling, not misfit.
        const Eigen::Vector3f q = R * p + t;
        const Eigen::Vector3f s((u - cx_) * zs / fx_, (v - cy_) * zs / fy_, zs);
        const float r = (R * n).dot(q - s);
        e->sum_sq_m2 += r * r;
      }
      if (matched_pixels != nullptr) matched_pixels->push_back(idx);
    }
  }
}

Detection SceneView::Describe(int object_id,
                              const std::string& name,
                              const OrientedPoints& model,
                              const Eigen::Isometry3f& T) const {
  Detection d;
  d.object_id = object_id;
  d.object_name = name;
  d.pose = T.cast<double>();
  const PoseEvaluation e = Evaluate(model, model.size(), T, &d.pixels);
  d.score = e.score();
  d.raw_score = d.score;
  d.fit_error_m = e.rms_m();
  d.visible_fraction = e.visible_fraction();
  const int w = depth_.width;
  for (int idx : d.pixels) {
    const int u = idx % w, v = idx / w;
    d.box = d.box.empty() ? PixelBox{u, v, u, v}
                          : PixelBox{std::min(d.box.x_min, u), std::min(d.box.y_min, v),
                                     std::max(d.box.x_max, u), std::max(d.box.y_max, v)};
  }
  return d;
}

Eigen::Isometry3f SceneView::Refine(const OrientedPoints& model,
                                    const Eigen::Isometry3f& T0,
                                    int iterations) const {
  Eigen::Isometry3f T = T0;
  const int w = depth_.width;
  const float* depth = depth_.data.data();
  const int coarse = iterations / 2;
  for (int it = 0; it < iterations; ++it) {
    // Correspondences within 2 x the match tolerance in the first half (the basin a RANSAC
    // hypothesis needs), within half of it in the second: with the wide gate, pixels of
    // other surfaces within 2 cm (a part's inner faces, what lies behind an edge) pull the
    // fit away; started at the true pose on clean depth, it settled 2 mm and 3.5 degrees off
    // on the node (ObjRecRansacTest.RefineStaysAtTheTruePose).
    const float gate = (it < coarse ? 2.0f : 0.5f) * tol_;
    // Normal equations of the point-to-plane residuals, upper triangle only (J J^T is
    // symmetric): 21 products per point instead of 36.
    double A[21] = {}, b[6] = {};
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    int n = 0;
    const Eigen::Matrix3f R = T.linear();
    const Eigen::Vector3f t = T.translation();
    for (size_t i = 0; i < model.size(); ++i) {
      const Eigen::Vector3f q = R * model.points[i] + t;
      if (q.z() <= 0.0f) continue;
      const Eigen::Vector3f nq = R * model.normals[i];
      if (nq.dot(q) >= 0.0f) continue;
      int u, v;
      if (!PixelOf(q, &u, &v)) continue;
      const int idx = v * w + u;
      const float zs = depth[idx];
      if (!(zs > 0.0f) || std::abs(q.z() - zs) > gate || !Matchable(idx)) continue;
      const Eigen::Vector3f s((u - cx_) * zs / fx_, (v - cy_) * zs / fy_, zs);
      // Residual along the model normal; small-angle update [omega, dt] of T.
      const double r = nq.cast<double>().dot((q - s).cast<double>());
      const Eigen::Vector3d qc = q.cast<double>().cross(nq.cast<double>());
      const double J[6] = {qc.x(), qc.y(), qc.z(), nq.x(), nq.y(), nq.z()};
      for (int r0 = 0, k = 0; r0 < 6; ++r0) {
        for (int c = r0; c < 6; ++c) A[k++] += J[r0] * J[c];
        b[r0] -= J[r0] * r;
      }
      centroid += q.cast<double>();
      ++n;
    }
    if (n < 12) break;
    centroid /= n;
    Eigen::Matrix<double, 6, 6> Am;
    for (int r0 = 0, k = 0; r0 < 6; ++r0)
      for (int c = r0; c < 6; ++c) Am(r0, c) = Am(c, r0) = A[k++];
    // Marquardt damping: a direction the correspondences do not constrain (a flat patch
    // sliding in its plane) gets no step instead of an arbitrary one.
    const double scale = Am.diagonal().maxCoeff();
    Am.diagonal().array() += 1e-6 * scale + 1e-12;
    const Eigen::Matrix<double, 6, 1> x =
        Am.ldlt().solve(Eigen::Map<const Eigen::Matrix<double, 6, 1>>(b));
    // A step moving the matched points' centroid 5 cm or turning 30 degrees is not a
    // Gauss-Newton step from a nearby pose (the rotation is about the camera centre, so the
    // translation part alone says little): keep the last pose.
    if (!x.allFinite() || (x.head<3>().cross(centroid) + x.tail<3>()).norm() > 0.05 ||
        x.head<3>().norm() > 0.5)
      break;
    Eigen::Isometry3f dT = Eigen::Isometry3f::Identity();
    const Eigen::Vector3d w3 = x.head<3>();
    if (w3.norm() > 1e-12) {
      dT.linear() = Eigen::AngleAxisd(w3.norm(), w3.normalized()).toRotationMatrix().cast<float>();
    }
    dT.translation() = x.tail<3>().cast<float>();
    T = dT * T;
    // Converged (a step below 0.01 mm and 0.006 degrees moves no point of a hand-sized
    // object by more than a few hundredths of a millimetre): with the wide gate, go on with
    // the narrow one.
    if (x.tail<3>().norm() < 1e-5 && w3.norm() < 1e-4) {
      if (it >= coarse) break;
      it = coarse - 1;
    }
  }
  return T;
}

}  // namespace scenepose
