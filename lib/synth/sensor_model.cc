#include "synth/sensor_model.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"

namespace scenepose {
namespace {

/// A smooth random field with values spread uniformly over [0, 1): value noise on a grid of
/// `cell` pixels, bilinearly interpolated, then replaced by its rank (so "field < p" keeps
/// about a share p of the pixels, in blobs about `cell` pixels across).
std::vector<float> BlobField(int w, int h, double cell, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> uni(0.0f, 1.0f);
  const int gw = static_cast<int>(std::ceil(w / cell)) + 2,
            gh = static_cast<int>(std::ceil(h / cell)) + 2;
  std::vector<float> grid(static_cast<size_t>(gw) * gh);
  for (float& g : grid) g = uni(rng);
  std::vector<float> f(static_cast<size_t>(w) * h);
  for (int v = 0; v < h; ++v) {
    const double gy = v / cell;
    const int y0 = static_cast<int>(gy);
    const float ty = static_cast<float>(gy - y0);
    for (int u = 0; u < w; ++u) {
      const double gx = u / cell;
      const int x0 = static_cast<int>(gx);
      const float tx = static_cast<float>(gx - x0);
      auto g = [&](int x, int y) { return grid[static_cast<size_t>(y) * gw + x]; };
      f[static_cast<size_t>(v) * w + u] = (1 - ty) * ((1 - tx) * g(x0, y0) + tx * g(x0 + 1, y0)) +
                                          ty * ((1 - tx) * g(x0, y0 + 1) + tx * g(x0 + 1, y0 + 1));
    }
  }
  // Rank transform through a fine histogram.
  constexpr int kBins = 4096;
  std::vector<double> cdf(kBins + 1, 0.0);
  for (float x : f) cdf[std::min(kBins - 1, static_cast<int>(x * kBins)) + 1] += 1.0;
  for (int i = 1; i <= kBins; ++i) cdf[i] += cdf[i - 1];
  for (double& c : cdf) c /= static_cast<double>(f.size());
  for (float& x : f) {
    const int b = std::min(kBins - 1, static_cast<int>(x * kBins));
    x = static_cast<float>(0.5 * (cdf[b] + cdf[b + 1]));
  }
  return f;
}

/// Along rows, the near side of each depth edge (a jump over `jump`, or a hole between two
/// surfaces) takes over up to `px` pixels of the far side or of the hole, as a correlation
/// window straddling the edge matches the near surface's pattern.
void FattenEdges(DepthImage* depth, int px, float jump) {
  const DepthImage in = *depth;
  const int w = in.width;
  auto grow = [&](int v, int from, int dir, float z) {
    for (int k = 1; k <= px; ++k) {
      const int x = from + dir * k;
      if (x < 0 || x >= w) break;
      const float zn = in.at(x, v);
      if (zn > 0.0f && zn - z <= jump) break;  // the same surface again, or a nearer one
      float& out = depth->at(x, v);
      if (!(out > 0.0f) || out > z) out = z;
    }
  };
  for (int v = 0; v < in.height; ++v) {
    int last = -1;  // last valid column
    for (int u = 0; u < w; ++u) {
      const float z = in.at(u, v);
      if (!(z > 0.0f)) continue;
      if (last >= 0) {
        const float zl = in.at(last, v);
        if (u - last > 1 || std::abs(zl - z) > jump) {  // a hole or a jump between last and u
          if (zl < z && zl + jump < z) grow(v, last, +1, zl);
          if (z < zl && z + jump < zl) grow(v, u, -1, z);
        }
      }
      last = u;
    }
  }
}

}  // namespace

SensorOptions SensorOptions::Clean() {
  SensorOptions o;
  o.depth_noise_at_1m = 0.0;
  o.quantum_at_1m = 0.0;
  o.edge_dropout = 0.0;
  o.max_incidence_deg = 90.0;
  o.color_noise = 0.0;
  o.gain_jitter = 0.0;
  o.offset_jitter = 0.0;
  o.temperature_jitter = 0.0;
  return o;
}

SensorOptions SensorOptions::KinectV1() {
  SensorOptions o;
  o.disparity_domain = true;
  o.depth_noise_at_1m =
      0.0012;                // with the steps, 1.4-1.5 mm on planar patches (real: 1.19 and 1.79)
  o.quantum_at_1m = 0.0029;  // measured on both real frames: 2.93 mm at 1 m
  o.baseline_m = 0.075;
  o.projector_side = 1;
  o.registration_offset_m = 0.025;
  o.edge_fattening_px = 4;  // half the 9 x 9 correlation window
  o.edge_jump_m = 0.03;
  o.edge_dropout = 0.25;
  o.max_incidence_deg = 78.0;
  o.min_range_m = 0.5;
  o.dark_luminance = 0.05;  // near-black only: the dark carpet of kinect_frame keeps its depth
  o.dark_dropout = 0.9;
  o.specular_dropout = 0.6;
  o.blob_px = 6.0;
  return o;
}

absl::Status SensorOptions::Validate() const {
  if (depth_noise_at_1m < 0 || quantum_at_1m < 0 || color_noise < 0 || offset_jitter < 0)
    return absl::InvalidArgumentError("sensor: noise, quantum and offset must be >= 0");
  if (!(edge_jump_m > 0)) return absl::InvalidArgumentError("sensor: edge_jump_m must be > 0");
  if (!(edge_dropout >= 0 && edge_dropout <= 1))
    return absl::InvalidArgumentError("sensor: edge_dropout in [0, 1]");
  if (!(max_incidence_deg > 0 && max_incidence_deg <= 90))
    return absl::InvalidArgumentError("sensor: max_incidence_deg in (0, 90]");
  if (!(max_range_m > min_range_m && min_range_m >= 0))
    return absl::InvalidArgumentError("sensor: need 0 <= min_range_m < max_range_m");
  if (!(gain_jitter >= 0 && gain_jitter < 1 && temperature_jitter >= 0 && temperature_jitter < 1))
    return absl::InvalidArgumentError("sensor: gain and temperature jitter in [0, 1)");
  if (!(baseline_m >= 0 && baseline_m < 1))
    return absl::InvalidArgumentError("sensor: baseline_m in [0, 1) metres");
  if (projector_side != 1 && projector_side != -1)
    return absl::InvalidArgumentError("sensor: projector_side is +1 or -1");
  if (!(registration_offset_m >= 0) || (baseline_m > 0 && !(registration_offset_m < baseline_m)))
    return absl::InvalidArgumentError("sensor: registration_offset_m in [0, baseline_m)");
  if (!(dark_luminance >= 0 && dark_luminance < 1 && dark_dropout >= 0 && dark_dropout <= 1 &&
        specular_dropout >= 0 && specular_dropout <= 1))
    return absl::InvalidArgumentError(
        "sensor: dark_luminance in [0, 1), dark and specular dropout in [0, 1]");
  if (edge_fattening_px < 0 || edge_fattening_px > 16)
    return absl::InvalidArgumentError("sensor: edge_fattening_px in [0, 16]");
  if (!(blob_px >= 1)) return absl::InvalidArgumentError("sensor: blob_px must be >= 1");
  return absl::OkStatus();
}

Image<uint8_t> HiddenFrom(const DepthImage& depth, const Intrinsics& k, double offset_m) {
  // A viewpoint at (b, 0, 0) sees the point of pixel u at column u_p = u - f b / z of its
  // own (rectified) image. Along a row, a point is seen only if no point between it and the
  // viewpoint maps past it in u_p (the row's surface would cross its ray there): sweep from
  // the viewpoint's side keeping the extreme u_p seen so far.
  Image<uint8_t> shadow(depth.width, depth.height, 0);
  const int side = offset_m > 0 ? 1 : -1;
  const double fb = k.fx * std::abs(offset_m);
  constexpr double kMarginPx = 0.5;  // slanted surfaces must not shadow themselves on noise
  for (int v = 0; v < depth.height; ++v) {
    double extreme =
        side > 0 ? std::numeric_limits<double>::max() : std::numeric_limits<double>::lowest();
    for (int i = 0; i < depth.width; ++i) {
      const int u = side > 0 ? depth.width - 1 - i : i;
      const float z = depth.at(u, v);
      if (!(z > 0.0f)) continue;
      const double up = u - side * fb / z;
      if (side > 0) {
        if (up > extreme + kMarginPx) shadow.at(u, v) = 1;
        extreme = std::min(extreme, up);
      } else {
        if (up < extreme - kMarginPx) shadow.at(u, v) = 1;
        extreme = std::max(extreme, up);
      }
    }
  }
  return shadow;
}

namespace {

// The sensor's random stream: one generator and the distributions drawing from it.
struct SensorRandom {
  explicit SensorRandom(uint64_t seed) : rng(seed) {}
  std::mt19937_64 rng;
  std::normal_distribution<float> gauss{0.0f, 1.0f};
  std::uniform_real_distribution<double> uni{0.0, 1.0};
};

// The pixels the projector (beside the colour camera) or the IR camera cannot see.
Image<uint8_t> ProjectorShadow(const RenderResult& r, const Intrinsics& k, const SensorOptions& o) {
  Image<uint8_t> shadow;
  if (o.baseline_m > 0) {
    shadow = HiddenFrom(r.depth, k, o.projector_side * (o.baseline_m - o.registration_offset_m));
    if (o.registration_offset_m > 0) {
      const Image<uint8_t> unseen =
          HiddenFrom(r.depth, k, -o.projector_side * o.registration_offset_m);
      for (size_t i = 0; i < shadow.size(); ++i) shadow.data[i] |= unseen.data[i];
    }
  }
  return shadow;
}

// Zeroes in `depth` the returns the sensor loses, judged on the clean rendering.
void DropLostReturns(const RenderResult& r,
                     const Intrinsics& k,
                     const SensorOptions& o,
                     const Image<uint8_t>& shadow,
                     const std::vector<float>& blobs,
                     bool dark,
                     bool shiny,
                     const Image<uint8_t>* specular,
                     SensorRandom* draws,
                     DepthImage* depth) {
  const int w = k.width, h = k.height;
  const float cos_max = static_cast<float>(std::cos(o.max_incidence_deg * M_PI / 180.0));
  const float jump = static_cast<float>(o.edge_jump_m);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const float z = r.depth.at(u, v);
      if (!(z > 0.0f)) continue;
      const size_t p = static_cast<size_t>(v) * w + u;
      bool lost = z < o.min_range_m || z > o.max_range_m;
      if (!lost && o.max_incidence_deg < 90.0) {
        const Vec3f ray = Vec3f((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0f).normalized();
        lost = std::abs(r.normal.at(u, v).dot(ray)) < cos_max;
      }
      if (!lost && !shadow.empty()) lost = shadow.data[p] != 0;
      if (!lost && dark) {
        const Rgb8 c = r.color.data[p];
        const double y = (0.299 * c.r + 0.587 * c.g + 0.114 * c.b) / 255.0;
        if (y < o.dark_luminance) lost = blobs[p] < o.dark_dropout * (1.0 - y / o.dark_luminance);
      }
      if (!lost && shiny && specular->data[p] != 0) lost = blobs[p] < o.specular_dropout;
      if (!lost && o.edge_dropout > 0) {
        bool edge = false;
        for (int d = -1; d <= 1 && !edge; d += 2) {
          // A far neighbour means this pixel is on the near side of a jump; both sides of
          // Kinect edges are ragged: drop either.
          if (r.depth.Contains(u + d, v)) {
            const float zn = r.depth.at(u + d, v);
            edge = !(zn > 0.0f) || std::abs(zn - z) > jump;
          }
        }
        lost = edge && draws->uni(draws->rng) < o.edge_dropout;
      }
      if (lost) depth->at(u, v) = 0.0f;
    }
  }
}

// Adds the depth noise and quantisation, in depth or in inverse depth, to the valid pixels.
void PerturbDepth(const SensorOptions& o, SensorRandom* draws, DepthImage* depth) {
  for (float& z : depth->data) {
    if (!(z > 0.0f)) continue;
    if (o.disparity_domain) {
      // Inverse depth (disparity / (f b)): noise and steps are constant there.
      float id = 1.0f / z;
      if (o.depth_noise_at_1m > 0)
        id += static_cast<float>(o.depth_noise_at_1m) * draws->gauss(draws->rng);
      if (o.quantum_at_1m > 0) {
        const float q = static_cast<float>(o.quantum_at_1m);
        id = std::round(id / q) * q;
      }
      z = id > 0.0f ? 1.0f / id : 0.0f;
    } else {
      const float z2 = z * z;
      if (o.depth_noise_at_1m > 0)
        z += static_cast<float>(o.depth_noise_at_1m) * z2 * draws->gauss(draws->rng);
      if (o.quantum_at_1m > 0) {
        const float q = static_cast<float>(o.quantum_at_1m) * z2;
        z = std::round(z / q) * q;
      }
    }
    if (!(z > 0.0f)) z = 0.0f;
  }
}

// The frame's colour: one illumination change per frame, then per-pixel noise.
ColorImage SimulateColor(const ColorImage& color, const SensorOptions& o, SensorRandom* draws) {
  const double gain = 1.0 + o.gain_jitter * (2 * draws->uni(draws->rng) - 1);
  const double offset = o.offset_jitter * (2 * draws->uni(draws->rng) - 1);
  const double temp = o.temperature_jitter * (2 * draws->uni(draws->rng) - 1);
  ColorImage out = color;
  const float cn = static_cast<float>(o.color_noise);
  auto apply = [&](uint8_t c, double balance) {
    double x = c * gain * balance + offset;
    if (cn > 0) x += cn * draws->gauss(draws->rng);
    return static_cast<uint8_t>(std::clamp(std::lround(x), 0l, 255l));
  };
  if (gain != 1.0 || offset != 0.0 || temp != 0.0 || cn > 0) {
    for (Rgb8& c : out.data) c = Rgb8{apply(c.r, 1 + temp), apply(c.g, 1.0), apply(c.b, 1 - temp)};
  }
  return out;
}

}  // namespace

absl::StatusOr<Frame> SimulateSensor(const RenderResult& r,
                                     const Intrinsics& k,
                                     const SensorOptions& o,
                                     uint64_t seed,
                                     const Image<uint8_t>* specular) {
  SP_RETURN_IF_ERROR(o.Validate());
  SP_RETURN_IF_ERROR(k.Validate());
  if (r.depth.width != k.width || r.depth.height != k.height) {
    return absl::InvalidArgumentError("sensor: rendering and intrinsics differ in size");
  }
  if (specular != nullptr && (specular->width != k.width || specular->height != k.height)) {
    return absl::InvalidArgumentError("sensor: specular mask and intrinsics differ in size");
  }
  SensorRandom draws(seed);
  Frame f;
  f.intrinsics = k;
  f.depth = r.depth;
  const int w = k.width, h = k.height;
  // Surface-dependent losses (shadow, dark, shiny) draw on a field of their own, so the
  // earlier presets' random stream is unchanged when they are off.
  const bool dark = o.dark_luminance > 0 && o.dark_dropout > 0 && r.color.size() == r.depth.size();
  const bool shiny = specular != nullptr && o.specular_dropout > 0;
  const std::vector<float> blobs =
      dark || shiny ? BlobField(w, h, o.blob_px, seed ^ 0xb10b5eedull) : std::vector<float>();
  // The image is the colour camera's; the projector and the IR camera sit beside it.
  const Image<uint8_t> shadow = ProjectorShadow(r, k, o);
  // Lost returns first, judged on the clean rendering.
  DropLostReturns(r, k, o, shadow, blobs, dark, shiny, specular, &draws, &f.depth);
  const float jump = static_cast<float>(o.edge_jump_m);
  if (o.edge_fattening_px > 0) FattenEdges(&f.depth, o.edge_fattening_px, jump);
  PerturbDepth(o, &draws, &f.depth);
  f.color = SimulateColor(r.color, o, &draws);
  return f;
}

}  // namespace scenepose
