#include "synth/sensor_model.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"

namespace scenepose {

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

absl::Status SensorOptions::Validate() const {
  if (depth_noise_at_1m < 0 || quantum_at_1m < 0 || color_noise < 0 || offset_jitter < 0)
    return absl::InvalidArgumentError("sensor: noise, quantum and offset must be >= 0");
  if (!(edge_jump_m > 0)) return absl::InvalidArgumentError("sensor: edge_jump_m must be > 0");
  if (!(edge_dropout >= 0 && edge_dropout <= 1)) return absl::InvalidArgumentError("sensor: edge_dropout in [0, 1]");
  if (!(max_incidence_deg > 0 && max_incidence_deg <= 90))
    return absl::InvalidArgumentError("sensor: max_incidence_deg in (0, 90]");
  if (!(max_range_m > min_range_m && min_range_m >= 0))
    return absl::InvalidArgumentError("sensor: need 0 <= min_range_m < max_range_m");
  if (!(gain_jitter >= 0 && gain_jitter < 1 && temperature_jitter >= 0 && temperature_jitter < 1))
    return absl::InvalidArgumentError("sensor: gain and temperature jitter in [0, 1)");
  return absl::OkStatus();
}

absl::StatusOr<Frame> SimulateSensor(const RenderResult& r, const Intrinsics& k,
                                     const SensorOptions& o, uint64_t seed) {
  SP_RETURN_IF_ERROR(o.Validate());
  SP_RETURN_IF_ERROR(k.Validate());
  if (r.depth.width != k.width || r.depth.height != k.height) {
    return absl::InvalidArgumentError("sensor: rendering and intrinsics differ in size");
  }
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> gauss(0.0f, 1.0f);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  Frame f;
  f.intrinsics = k;
  f.depth = r.depth;
  const int w = k.width, h = k.height;
  // Lost returns first, judged on the clean rendering.
  const float cos_max = static_cast<float>(std::cos(o.max_incidence_deg * M_PI / 180.0));
  const float jump = static_cast<float>(o.edge_jump_m);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const float z = r.depth.at(u, v);
      if (!(z > 0.0f)) continue;
      bool lost = z < o.min_range_m || z > o.max_range_m;
      if (!lost && o.max_incidence_deg < 90.0) {
        const Vec3f ray = Vec3f((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0f).normalized();
        lost = std::abs(r.normal.at(u, v).dot(ray)) < cos_max;
      }
      if (!lost && o.edge_dropout > 0) {
        bool edge = false;
        for (int d = -1; d <= 1 && !edge; d += 2) {
          // A far neighbour means this pixel is on the near side of a jump; the shadow falls
          // on the far side, but both sides of Kinect edges are ragged: drop either.
          if (r.depth.Contains(u + d, v)) {
            const float zn = r.depth.at(u + d, v);
            edge = !(zn > 0.0f) || std::abs(zn - z) > jump;
          }
        }
        lost = edge && uni(rng) < o.edge_dropout;
      }
      if (lost) f.depth.at(u, v) = 0.0f;
    }
  }
  for (float& z : f.depth.data) {
    if (!(z > 0.0f)) continue;
    const float z2 = z * z;
    if (o.depth_noise_at_1m > 0) z += static_cast<float>(o.depth_noise_at_1m) * z2 * gauss(rng);
    if (o.quantum_at_1m > 0) {
      const float q = static_cast<float>(o.quantum_at_1m) * z2;
      z = std::round(z / q) * q;
    }
    if (!(z > 0.0f)) z = 0.0f;
  }
  // Colour: one illumination change per frame, then per-pixel noise.
  const double gain = 1.0 + o.gain_jitter * (2 * uni(rng) - 1);
  const double offset = o.offset_jitter * (2 * uni(rng) - 1);
  const double temp = o.temperature_jitter * (2 * uni(rng) - 1);
  f.color = r.color;
  const float cn = static_cast<float>(o.color_noise);
  auto apply = [&](uint8_t c, double balance) {
    double x = c * gain * balance + offset;
    if (cn > 0) x += cn * gauss(rng);
    return static_cast<uint8_t>(std::clamp(std::lround(x), 0l, 255l));
  };
  if (gain != 1.0 || offset != 0.0 || temp != 0.0 || cn > 0) {
    for (Rgb8& c : f.color.data) c = Rgb8{apply(c.r, 1 + temp), apply(c.g, 1.0), apply(c.b, 1 - temp)};
  }
  return f;
}

}  // namespace scenepose
