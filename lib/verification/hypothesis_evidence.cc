#include "verification/hypothesis_evidence.h"

#include <algorithm>
#include <cmath>
#include <deque>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "geometry/depth_normals.h"
#include "render/rasterizer.h"

namespace scenepose {
namespace {

/// Pixel window [u0, u1] x [v0, v1] of the image the object can cover at `pose`.
bool CropOf(const VerificationObject& obj,
            const Eigen::Isometry3d& pose,
            const Intrinsics& k,
            int pad,
            int* u0,
            int* v0,
            int* u1,
            int* v1) {
  double umin = 1e18, vmin = 1e18, umax = -1e18, vmax = -1e18;
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3d p(c & 1 ? obj.extent.max.x() : obj.extent.min.x(),
                            c & 2 ? obj.extent.max.y() : obj.extent.min.y(),
                            c & 4 ? obj.extent.max.z() : obj.extent.min.z());
    const Eigen::Vector3d q = pose * p;
    if (q.z() < 0.05) {  // behind or at the camera: the whole image
      umin = vmin = 0;
      umax = k.width - 1;
      vmax = k.height - 1;
      break;
    }
    const Eigen::Vector2d uv = k.Project(q);
    umin = std::min(umin, uv.x()), umax = std::max(umax, uv.x());
    vmin = std::min(vmin, uv.y()), vmax = std::max(vmax, uv.y());
  }
  constexpr int kFar = 1 << 24;  // far outside any image (at most 8192 pixels a side)
  *u0 = std::max(0, FloorClamped(umin, -kFar, kFar) - pad);
  *v0 = std::max(0, FloorClamped(vmin, -kFar, kFar) - pad);
  *u1 = std::min(k.width - 1, CeilClamped(umax, -kFar, kFar) + pad);
  *v1 = std::min(k.height - 1, CeilClamped(vmax, -kFar, kFar) + pad);
  return *u0 <= *u1 && *v0 <= *v1;
}

/// Chebyshev erosion of `on` (w x h) by e pixels, separably: a pixel stays when every pixel
/// within e (rows, then columns; inside the image) is on, i.e. when the run of on pixels
/// through it reaches e past it on both sides. Runs are counted forwards and backwards, so the
/// cost does not grow with e.
Image<uint8_t> Erode(const Image<uint8_t>& on, int e) {
  const int w = on.width, h = on.height;
  std::vector<int> run(std::max(w, h));
  auto erode_line = [&](int len, auto&& is_on, auto&& keep) {
    for (int i = 0, c = 0; i < len; ++i) run[i] = c = is_on(i) ? c + 1 : 0;  // run ending at i
    for (int i = len - 1, c = 0; i >= 0; --i) {
      c = is_on(i) ? c + 1 : 0;  // run starting at i
      keep(i, run[i] > e && c > e);
    }
  };
  Image<uint8_t> rows(w, h, 0), out(w, h, 0);
  for (int v = 0; v < h; ++v)
    erode_line(
        w, [&](int u) { return on.at(u, v) != 0; }, [&](int u, bool k) { rows.at(u, v) = k; });
  for (int u = 0; u < w; ++u)
    erode_line(
        h, [&](int v) { return rows.at(u, v) != 0; }, [&](int v, bool k) { out.at(u, v) = k; });
  return out;
}

Image<uint8_t> Rendered(const RenderResult& r) {
  Image<uint8_t> on(r.depth.width, r.depth.height, 0);
  for (size_t i = 0; i < on.data.size(); ++i) on.data[i] = r.depth.data[i] > 0.0f;
  return on;
}

/// Splats overhang the surface they sample by up to radius - spacing / 2: erode the rendered
/// depth by that many pixels (at the rendering's median depth) so its silhouette is the
/// object's, not a rim of splat edges over the background.
void ErodeSplatRim(RenderResult* r, double overhang_m, double fx) {
  std::vector<float> z;
  for (float d : r->depth.data)
    if (d > 0.0f) z.push_back(d);
  if (z.empty()) return;
  std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
  const int e = static_cast<int>(std::lround(fx * overhang_m / z[z.size() / 2]));
  if (e <= 0) return;
  const Image<uint8_t> keep = Erode(Rendered(*r), e);
  for (size_t i = 0; i < keep.data.size(); ++i)
    if (!keep.data[i]) r->depth.data[i] = 0.0f;
}

Eigen::Vector3d Chroma(const Eigen::Vector3d& c) {
  const double s = c.sum();
  return s > 0 ? Eigen::Vector3d(c / s) : Eigen::Vector3d::Zero();
}

double Luma(const Eigen::Vector3d& c) { return 0.299 * c.x() + 0.587 * c.y() + 0.114 * c.z(); }

/// Saturation of a chromaticity (rgb summing to 1): 1 - 3 min.
double Saturation(const Eigen::Vector3d& ch) { return 1.0 - 3.0 * ch.minCoeff(); }

/// Hue angle of a chromaticity in the opponent plane, radians.
double Hue(const Eigen::Vector3d& ch) {
  return std::atan2(std::sqrt(3.0) * (ch.y() - ch.z()), 2.0 * ch.x() - ch.y() - ch.z());
}

}  // namespace

absl::Status EvidenceOptions::Validate() const {
  if (!(depth_tolerance_m > 0) || !(edge_gap_m > 0) || !(clutter_radius_m > 0) ||
      !(smooth_step_m > 0) || !(smooth_step_per_m2 >= 0))
    return absl::InvalidArgumentError(
        "verification: tolerances, edge gap, clutter radius and smooth step must be > 0");
  if (!(normal_agreement_deg > 0 && normal_agreement_deg < 90) ||
      !(smooth_normal_deg > 0 && smooth_normal_deg < 90))
    return absl::InvalidArgumentError("verification: normal angles must be in (0, 90) degrees");
  if (!(color_tolerance > 0) || min_color_sum < 0 || edge_probe_px < 1)
    return absl::InvalidArgumentError(
        "verification: color_tolerance > 0, min_color_sum >= 0, edge_probe_px >= 1");
  if (!(normal_radius_m > 0) || violation_edge_px < 0)
    return absl::InvalidArgumentError(
        "verification: normal_radius_m > 0 and violation_edge_px >= 0");
  if (!(hue_tolerance_deg >= 0 && hue_tolerance_deg < 90) ||
      !(hue_min_saturation > 0 && hue_min_saturation <= 1))
    return absl::InvalidArgumentError(
        "verification: hue_tolerance_deg in [0, 90), hue_min_saturation in (0, 1]");
  return absl::OkStatus();
}

void MarkCandidatePixels(const VerificationObject& object,
                         const Eigen::Isometry3d& pose,
                         const Intrinsics& k,
                         std::vector<uint8_t>* mask) {
  int u0, v0, u1, v1;
  if (mask->size() != static_cast<size_t>(k.width) * k.height ||
      !CropOf(object, pose, k, 3, &u0, &v0, &u1, &v1))
    return;
  for (int v = v0; v <= v1; ++v)
    std::fill(mask->begin() + v * k.width + u0, mask->begin() + v * k.width + u1 + 1, 1);
}

absl::StatusOr<ObservedScene> MakeObservedScene(const Frame& frame,
                                                std::vector<uint8_t> explainable,
                                                double normal_radius_m,
                                                int threads,
                                                const std::vector<uint8_t>& where) {
  SP_RETURN_IF_ERROR(frame.Validate());
  const Intrinsics& k = frame.intrinsics;
  if (!explainable.empty() && explainable.size() != frame.depth.size()) {
    return absl::InvalidArgumentError("verification: explainable mask and depth differ in size");
  }
  ObservedScene s;
  s.frame = &frame;
  s.explainable = std::move(explainable);
  s.normals = Image<Vec3f>(k.width, k.height, Vec3f::Zero());
  // Normal agreement takes a plane fit at a metric scale: 2-pixel central differences follow a
  // Kinect's disparity terraces (normal agreement of true poses 0.87 on rendered frames, 0.73
  // on lmo_frame3; 0.93 and 0.81 with the plane fit).
  // Central differences over 2 pixels across smooth neighbourhoods: sharp at creases (the
  // clutter flood must stop there), but on a Kinect they follow its disparity terraces.
  s.sharp_normals = Image<Vec3f>(k.width, k.height, Vec3f::Zero());
  const DepthImage& d = frame.depth;
  auto point = [&](int u, int v) {
    const float z = d.at(u, v);
    return Vec3f(static_cast<float>((u - k.cx) * z / k.fx),
                 static_cast<float>((v - k.cy) * z / k.fy), z);
  };
  constexpr int r = 2;
  for (int v = r; v + r < k.height; ++v)
    for (int u = r; u + r < k.width; ++u) {
      const float z = d.at(u, v);
      if (!(z > 0.0f)) continue;
      const float zl = d.at(u - r, v), zr = d.at(u + r, v), zu = d.at(u, v - r),
                  zd = d.at(u, v + r);
      const float smooth = 0.02f + 0.02f * z;  // a step across 4 pixels larger than this is an edge
      if (!(zl > 0 && zr > 0 && zu > 0 && zd > 0)) continue;
      if (std::abs(zl - z) > smooth || std::abs(zr - z) > smooth || std::abs(zu - z) > smooth ||
          std::abs(zd - z) > smooth)
        continue;
      Vec3f nrm = (point(u + r, v) - point(u - r, v)).cross(point(u, v + r) - point(u, v - r));
      if (!(nrm.norm() > 0)) continue;
      nrm.normalize();
      if (nrm.dot(point(u, v)) > 0) nrm = -nrm;
      s.sharp_normals.at(u, v) = nrm;
    }
  // Normal agreement takes a plane fit over normal_radius_m where the neighbourhood is a plane
  // (its residual within 3 x the frame's noise at that depth), the sharp normal where it is not
  // (a crease): 2-pixel differences follow a Kinect's disparity terraces (normal agreement of
  // true poses 0.87 on rendered frames, 0.73 on lmo_frame3; 0.93 and 0.81 with the plane fit),
  // and a plane fit alone turns smoothly around a cube's edges.
  DepthNormalOptions no;
  no.radius_m = normal_radius_m;
  no.threads = threads;
  SP_ASSIGN_OR_RETURN(const DepthNormalsResult n, DepthNormals(frame.depth, k, where, no));
  s.noise_at_1m = NoiseAt1m(n);
  s.normals = s.sharp_normals;
  for (size_t i = 0; i < n.pixels.size(); ++i) {
    const float z = n.points.points[i].z();
    if (n.residual_m[i] <= 3.0 * s.noise_at_1m * z * z)
      s.normals.data[n.pixels[i]] = n.points.normals[i];
  }
  return s;
}

namespace {

// Each rendered pixel of the crop: no depth, inlier, violation or occluded.
enum : uint8_t { kOutside = 0, kNoDepth, kInlier, kViolation, kOccluded };

// The image window a hypothesis is rendered into, its intrinsics and its pixels' classes.
struct CropClasses {
  int u0 = 0, v0 = 0, u1 = 0, v1 = 0;
  Intrinsics kc;
  std::vector<uint8_t> cls;

  // The class of full-image pixel (u, v); kOutside off the crop.
  uint8_t At(int u, int v) const {
    const int cu = u - u0, cv = v - v0;
    return cu >= 0 && cv >= 0 && cu < kc.width && cv < kc.height
               ? cls[static_cast<size_t>(cv) * kc.width + cu]
               : static_cast<uint8_t>(kOutside);
  }
};

// Sets the crop's window and intrinsics; false when the object is outside the image.
bool CropFor(const VerificationObject& object,
             const Eigen::Isometry3d& pose,
             const Intrinsics& k,
             CropClasses* crop) {
  if (!CropOf(object, pose, k, 3, &crop->u0, &crop->v0, &crop->u1, &crop->v1)) return false;
  Intrinsics& kc = crop->kc;
  kc = k;
  kc.cx -= crop->u0;
  kc.cy -= crop->v0;
  kc.width = crop->u1 - crop->u0 + 1;
  kc.height = crop->v1 - crop->v0 + 1;
  return true;
}

// Renders the object's albedo at `pose` into the crop, its splat rim eroded.
absl::StatusOr<RenderResult> RenderCrop(const VerificationObject& object,
                                        const Eigen::Isometry3d& pose,
                                        const Intrinsics& kc) {
  RenderObject ro;
  ro.points = &object.points;
  ro.pose = pose;
  ro.splat_radius_m = object.splat_radius_m;
  RenderOptions rop;
  rop.shade = false;  // albedo, compared with the observed colour through a per-hypothesis gain
  SP_ASSIGN_OR_RETURN(RenderResult r, Render({ro}, kc, rop));
  ErodeSplatRim(&r, object.splat_radius_m - 0.5 * object.spacing_m, kc.fx);
  return r;
}

// What the pixel pass counts besides the pixel features themselves.
struct PixelTallies {
  int interior_valid = 0, interior_violations = 0;
  int normals_tested = 0, normals_agree = 0;
  double ss = 0.0, z_sum = 0.0;
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> colors;  // (model, observed)
};

// Classifies each rendered pixel of the crop against the observed depth and tallies them.
void ClassifyPixels(const ObservedScene& scene,
                    const RenderResult& r,
                    const Image<uint8_t>& interior,
                    bool color,
                    const EvidenceOptions& o,
                    CropClasses* crop,
                    HypothesisEvidence* ev,
                    PixelTallies* t) {
  const Frame& f = *scene.frame;
  const int W = f.intrinsics.width;
  const Intrinsics& kc = crop->kc;
  const int u0 = crop->u0, v0 = crop->v0;
  VerificationFeatures& ft = ev->features;
  const float tol = static_cast<float>(o.depth_tolerance_m);
  const float cos_normal = static_cast<float>(std::cos(o.normal_agreement_deg * M_PI / 180.0));
  crop->cls.assign(static_cast<size_t>(kc.width) * kc.height, kOutside);
  for (int cv = 0; cv < kc.height; ++cv)
    for (int cu = 0; cu < kc.width; ++cu) {
      const float zr = r.depth.at(cu, cv);
      if (!(zr > 0.0f)) continue;
      ++ft.rendered_px;
      const int u = cu + u0, v = cv + v0, p = v * W + u;
      uint8_t& c = crop->cls[static_cast<size_t>(cv) * kc.width + cu];
      c = kNoDepth;
      const float zo = f.depth.data[p];
      if (!(zo > 0.0f)) continue;
      ++ft.valid_px;
      const float dz = zo - zr;
      const bool inside = interior.at(cu, cv) != 0;
      t->interior_valid += inside;
      if (dz > tol) {
        ++ft.violation_px;
        t->interior_violations += inside;
        c = kViolation;
        continue;
      }
      if (dz < -tol) {
        ++ft.occluded_px;
        c = kOccluded;
        continue;
      }
      c = kInlier;
      ++ft.inlier_px;
      ev->inliers.push_back(p);
      t->ss += dz * dz;
      t->z_sum += zo;
      // Normals are judged inside the silhouette only: at its rim the rendered splats blend the
      // faces they border and the sensor's normals straddle the depth edge.
      const Vec3f& no = scene.normals.data[p];
      if (inside && no.squaredNorm() > 0.0f) {
        ++t->normals_tested;
        t->normals_agree += r.normal.at(cu, cv).dot(no) > cos_normal;
      }
      if (color) {
        const Rgb8 a = r.color.at(cu, cv), b = f.color.data[p];
        const Eigen::Vector3d ma(a.r, a.g, a.b), ob(b.r, b.g, b.b);
        if (ma.sum() >= o.min_color_sum && ob.sum() >= o.min_color_sum) {
          t->colors.emplace_back(ma, ob);
        }
      }
    }
}

// Counts the silhouette pixels the observed surface beyond them supports or contradicts.
void CountEdgeEvidence(const Frame& f,
                       const CropClasses& crop,
                       const std::vector<int>& inliers,
                       const EvidenceOptions& o,
                       int* edge_support,
                       int* edge_contra) {
  // Where the visible part ends, the data should show why. Past the silhouette: a farther
  // surface (or none); where the model goes on hidden: a nearer, separate occluder. A surface
  // that just continues there (within the tolerance) contradicts the hypothesis: the object
  // would be inside it.
  const Intrinsics& k = f.intrinsics;
  const int W = k.width;
  const float tol = static_cast<float>(o.depth_tolerance_m);
  const int probe = o.edge_probe_px;
  for (int p : inliers) {
    const int u = p % W, v = p / W;
    const float zo = f.depth.data[p];
    const int du[4] = {1, -1, 0, 0}, dv[4] = {0, 0, 1, -1};
    for (int d = 0; d < 4; ++d) {
      if (crop.At(u + du[d], v + dv[d]) == kInlier) continue;
      const int qu = u + probe * du[d], qv = v + probe * dv[d];
      if (qu < 0 || qv < 0 || qu >= W || qv >= k.height) break;
      const uint8_t cq = crop.At(qu, qv);
      const float zq = f.depth.data[qv * W + qu];
      if (cq == kOutside || cq == kNoDepth) {
        if (!(zq > 0.0f) || zq > zo + o.edge_gap_m) {
          ++*edge_support;
        } else if (std::abs(zq - zo) <= tol) {
          ++*edge_contra;
        }
      } else if (cq == kOccluded) {
        if (zq < zo - o.edge_gap_m) {
          ++*edge_support;
        } else if (std::abs(zq - zo) <= tol) {
          ++*edge_contra;
        }
      }
      break;
    }
  }
}

// Turns the pixel counts and tallies into the features' fractions and residuals.
void SetPixelFractions(const PixelTallies& t,
                       int edge_support,
                       int edge_contra,
                       double noise_at_1m,
                       VerificationFeatures* out) {
  VerificationFeatures& ft = *out;
  if (ft.valid_px > 0) {
    ft.inlier_fraction = static_cast<double>(ft.inlier_px) / ft.valid_px;
    ft.violation_fraction = static_cast<double>(ft.violation_px) / ft.valid_px;
    ft.occluded_fraction = static_cast<double>(ft.occluded_px) / ft.valid_px;
  }
  if (ft.rendered_px > 0) ft.visible_fraction = static_cast<double>(ft.inlier_px) / ft.rendered_px;
  if (t.normals_tested > 0)
    ft.normal_agreement = static_cast<double>(t.normals_agree) / t.normals_tested;
  if (ft.inlier_px + ft.violation_px > 0)
    ft.unoccluded_inlier_fraction =
        static_cast<double>(ft.inlier_px) / (ft.inlier_px + ft.violation_px);
  if (t.interior_valid > 0)
    ft.interior_violation_fraction = static_cast<double>(t.interior_violations) / t.interior_valid;
  if (ft.inlier_px > 0) {
    ft.depth_rms_m = std::sqrt(t.ss / ft.inlier_px);
    const double zm = t.z_sum / ft.inlier_px;
    if (noise_at_1m > 0) ft.depth_rms_over_noise = ft.depth_rms_m / (noise_at_1m * zm * zm);
  }
  if (edge_support + edge_contra > 0)
    ft.edge_support = static_cast<double>(edge_support) / (edge_support + edge_contra);
}

// Colour agreement and texture correlation of the inliers' (model, observed) colours.
void SetColorFeatures(const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>& colors,
                      const EvidenceOptions& o,
                      VerificationFeatures* ft) {
  // Chromaticities are blind to shading and exposure; a white balance scales them per
  // channel. Its gains: the median ratio of observed to model chromaticity per channel
  // (shading differs between faces, so ratios of colour sums would mix it in), relative to
  // their mean and no farther apart than [0.75, 1.33]: a wider "balance" would turn any
  // single colour into any other.
  Eigen::Vector3d gain = Eigen::Vector3d::Ones();
  for (int c = 0; c < 3; ++c) {
    std::vector<double> ratio;
    for (const auto& [ma, ob] : colors) {
      const double m = Chroma(ma)[c];
      if (m > 0.05) ratio.push_back(Chroma(ob)[c] / m);
    }
    if (ratio.size() < 10) continue;
    std::nth_element(ratio.begin(), ratio.begin() + ratio.size() / 2, ratio.end());
    gain[c] = ratio[ratio.size() / 2];
  }
  gain /= gain.mean();
  gain = gain.cwiseMax(0.75).cwiseMin(1.0 / 0.75);
  int agree = 0;
  double la = 0, lo = 0, laa = 0, loo = 0, lao = 0;
  const double hue_tol = o.hue_tolerance_deg * M_PI / 180.0;
  for (const auto& [ma, ob] : colors) {
    const Eigen::Vector3d cm = Chroma(ma);
    bool same = (Chroma(ob.cwiseQuotient(gain)) - cm).cwiseAbs().sum() < o.color_tolerance;
    // The hue of the colour as observed, not white-balanced: the balance may move a grey
    // towards any model colour by up to its bound, and a saturated hue needs no balance.
    const Eigen::Vector3d co = Chroma(ob);
    if (!same && hue_tol > 0 && Saturation(co) >= o.hue_min_saturation &&
        Saturation(cm) >= o.hue_min_saturation) {
      same = std::abs(std::remainder(Hue(co) - Hue(cm), 2.0 * M_PI)) < hue_tol;
    }
    agree += same;
    const double a = Luma(ma), b = Luma(ob);
    la += a, lo += b, laa += a * a, loo += b * b, lao += a * b;
  }
  const double n = static_cast<double>(colors.size());
  ft->color_agreement = agree / n;
  const double va = laa / n - (la / n) * (la / n), vo = loo / n - (lo / n) * (lo / n);
  if (va > 9.0 && vo > 0.0)
    ft->texture_correlation = (lao / n - (la / n) * (lo / n)) / std::sqrt(va * vo);
}

// Floods from the inliers over smooth observed surface, collecting the unexplained as clutter.
void GrowClutter(const ObservedScene& scene,
                 const CropClasses& crop,
                 const EvidenceOptions& o,
                 double z_sum,
                 HypothesisEvidence* ev) {
  const Frame& f = *scene.frame;
  const Intrinsics& k = f.intrinsics;
  const int W = k.width;
  VerificationFeatures& ft = ev->features;
  const double z_mean = z_sum / ft.inlier_px;
  const int radius = std::max(1, CeilClamped(k.fx * o.clutter_radius_m / z_mean, 1, 1 << 14));
  const int wu0 = std::max(0, crop.u0 - radius), wv0 = std::max(0, crop.v0 - radius);
  const int wu1 = std::min(W - 1, crop.u1 + radius), wv1 = std::min(k.height - 1, crop.v1 + radius);
  const int ww = wu1 - wu0 + 1, wh = wv1 - wv0 + 1;
  std::vector<int16_t> dist(static_cast<size_t>(ww) * wh, -1);
  std::deque<int> queue;
  for (int p : ev->inliers) {
    const int li = (p / W - wv0) * ww + (p % W - wu0);
    dist[li] = 0;
    queue.push_back(p);
  }
  const float cos_smooth = static_cast<float>(std::cos(o.smooth_normal_deg * M_PI / 180.0));
  auto Back = [&k](int u, int v, float z) {
    return Vec3f(static_cast<float>((u - k.cx) * z / k.fx),
                 static_cast<float>((v - k.cy) * z / k.fy), z);
  };
  while (!queue.empty()) {
    const int p = queue.front();
    queue.pop_front();
    const int pu = p % W, pv = p / W;
    const int pd = dist[(pv - wv0) * ww + (pu - wu0)];
    if (pd >= radius) continue;
    const Vec3f& np = scene.sharp_normals.data[p];
    if (np.squaredNorm() == 0.0f) continue;
    const int du[4] = {1, -1, 0, 0}, dv[4] = {0, 0, 1, -1};
    for (int d = 0; d < 4; ++d) {
      const int qu = pu + du[d], qv = pv + dv[d];
      if (qu < wu0 || qv < wv0 || qu > wu1 || qv > wv1) continue;
      int16_t& qd = dist[(qv - wv0) * ww + (qu - wu0)];
      if (qd >= 0) continue;
      const int q = qv * W + qu;
      const float zq = f.depth.data[q];
      if (!(zq > 0.0f)) continue;
      // Off the tangent plane of p by less than the noise: the same smooth surface.
      const Vec3f pq = Back(qu, qv, zq) - Back(pu, pv, f.depth.data[p]);
      if (std::abs(np.dot(pq)) > o.smooth_step_m + o.smooth_step_per_m2 * zq * zq) continue;
      if (!scene.explainable.empty() && !scene.explainable[q]) continue;
      if (scene.sharp_normals.data[q].dot(np) < cos_smooth) continue;
      qd = static_cast<int16_t>(pd + 1);
      queue.push_back(q);
      // Unexplained smooth surface: beside the model, or hiding it (then it is the surface
      // the hypothesis would be inside); violations are counted as outliers already.
      const uint8_t cq = crop.At(qu, qv);
      if (cq != kInlier && cq != kViolation) ev->clutter.push_back(q);
    }
  }
  std::sort(ev->clutter.begin(), ev->clutter.end());
  ft.clutter_fraction = static_cast<double>(ev->clutter.size()) / ft.inlier_px;
}

}  // namespace

absl::StatusOr<HypothesisEvidence> EvaluateHypothesis(const ObservedScene& scene,
                                                      const VerificationObject& object,
                                                      const Eigen::Isometry3d& pose,
                                                      const EvidenceOptions& o) {
  SP_RETURN_IF_ERROR(o.Validate());
  if (scene.frame == nullptr) return absl::InvalidArgumentError("verification: no frame");
  if (object.points.empty())
    return absl::InvalidArgumentError(
        absl::StrCat("verification: object ", object.id, " has no points"));
  const Frame& f = *scene.frame;
  const Intrinsics& k = f.intrinsics;
  HypothesisEvidence ev;
  VerificationFeatures& ft = ev.features;
  CropClasses crop;
  if (!CropFor(object, pose, k, &crop)) return ev;  // outside the image
  SP_ASSIGN_OR_RETURN(RenderResult r, RenderCrop(object, pose, crop.kc));
  const Image<uint8_t> interior = Erode(Rendered(r), o.violation_edge_px);
  const bool color = object.has_color() && !f.color.empty();
  PixelTallies t;
  ClassifyPixels(scene, r, interior, color, o, &crop, &ev, &t);
  int edge_support = 0, edge_contra = 0;
  CountEdgeEvidence(f, crop, ev.inliers, o, &edge_support, &edge_contra);
  SetPixelFractions(t, edge_support, edge_contra, scene.noise_at_1m, &ft);
  if (t.colors.size() >= 10) {
    SetColorFeatures(t.colors, o, &ft);
  } else if (color) {
    ft.color_agreement = 0.0;  // a coloured model whose inliers show no usable colour
  }
  // Clutter: grow from the inliers over smooth observed surface the model does not cover.
  if (!ev.inliers.empty()) GrowClutter(scene, crop, o, t.z_sum, &ev);
  std::sort(ev.inliers.begin(), ev.inliers.end());
  return ev;
}

}  // namespace scenepose
