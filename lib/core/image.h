// Plain row-major images used across lib/ (no OpenCV in public headers).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace scenepose {

/// A row-major image of `T` with `width * height` pixels.
template <typename T>
struct Image {
  int width = 0;
  int height = 0;
  std::vector<T> data;

  Image() = default;
  Image(int w, int h, T fill = T{}) : width(w), height(h), data(static_cast<size_t>(w) * h, fill) {}

  bool empty() const { return data.empty(); }
  size_t size() const { return data.size(); }
  bool Contains(int u, int v) const { return u >= 0 && v >= 0 && u < width && v < height; }
  T& at(int u, int v) { return data[static_cast<size_t>(v) * width + u]; }
  const T& at(int u, int v) const { return data[static_cast<size_t>(v) * width + u]; }
};

struct Rgb8 {
  uint8_t r = 0, g = 0, b = 0;
  bool operator==(const Rgb8& o) const { return r == o.r && g == o.g && b == o.b; }
};
static_assert(sizeof(Rgb8) == 3, "Rgb8 images are packed R G B bytes");

/// Depth in metres; 0 marks a pixel without a measurement.
using DepthImage = Image<float>;
using ColorImage = Image<Rgb8>;
/// Per-pixel class label: object id, 0 = background / unlabelled.
using LabelImage = Image<int32_t>;

}  // namespace scenepose
