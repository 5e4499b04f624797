#include "pooling/lab_pooling.h"

#include <algorithm>
#include <cmath>

namespace scenepose {

int LabRegionCount(int levels) {
  int n = 0;
  for (int k = 1; k <= levels; ++k) n += k * k * k;
  return n;
}

namespace {
double Linearise(double c) { return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4); }
double F(double t) {
  constexpr double d = 6.0 / 29.0;
  return t > d * d * d ? std::cbrt(t) : t / (3 * d * d) + 4.0 / 29.0;
}
int Bin(double v, double lo, double hi, int k) {
  const int b = static_cast<int>(std::floor((v - lo) / (hi - lo) * k));
  return std::clamp(b, 0, k - 1);
}
}  // namespace

Vec3f RgbToLab(const Rgb8& c) {
  const double r = Linearise(c.r / 255.0), g = Linearise(c.g / 255.0), b = Linearise(c.b / 255.0);
  const double x = (0.4124564 * r + 0.3575761 * g + 0.1804375 * b) / 0.95047;
  const double y = 0.2126729 * r + 0.7151522 * g + 0.0721750 * b;
  const double z = (0.0193339 * r + 0.1191920 * g + 0.9503041 * b) / 1.08883;
  const double fx = F(x), fy = F(y), fz = F(z);
  return Vec3f(static_cast<float>(116.0 * fy - 16.0), static_cast<float>(500.0 * (fx - fy)),
               static_cast<float>(200.0 * (fy - fz)));
}

void LabRegions(const Vec3f& lab, int levels, int* out) {
  int offset = 0;
  for (int k = 1; k <= levels; ++k) {
    const int l = Bin(lab.x(), 0.0, 100.0, k), a = Bin(lab.y(), -128.0, 128.0, k),
              b = Bin(lab.z(), -128.0, 128.0, k);
    out[k - 1] = offset + (l * k + a) * k + b;
    offset += k * k * k;
  }
}

}  // namespace scenepose
