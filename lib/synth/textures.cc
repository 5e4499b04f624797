#include "synth/textures.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>

#include "synth/mesh_builder.h"

namespace scenepose {
namespace {

cv::Scalar RandomColour(std::mt19937_64& rng) {
  std::uniform_int_distribution<int> c(0, 255);
  return cv::Scalar(c(rng), c(rng), c(rng));
}

Rgb8 Sample(const cv::Mat& img, float s, float t) {
  const int x = std::clamp(static_cast<int>(s * (img.cols - 1) + 0.5f), 0, img.cols - 1);
  const int y = std::clamp(static_cast<int>(t * (img.rows - 1) + 0.5f), 0, img.rows - 1);
  const cv::Vec3b& p = img.at<cv::Vec3b>(y, x);
  return Rgb8{p[0], p[1], p[2]};
}

cv::Mat ToMat(const ColorImage& c) {
  cv::Mat m(c.height, c.width, CV_8UC3);
  for (int v = 0; v < c.height; ++v)
    for (int u = 0; u < c.width; ++u)
      m.at<cv::Vec3b>(v, u) = cv::Vec3b(c.at(u, v).r, c.at(u, v).g, c.at(u, v).b);
  return m;
}

/// A grid of (nu + 1) x (nv + 1) vertices over origin + s * du + t * dv, coloured from `tex`.
void AddGrid(const Eigen::Vector3f& origin,
             const Eigen::Vector3f& du,
             const Eigen::Vector3f& dv,
             int nu,
             int nv,
             const cv::Mat& tex,
             const Eigen::Isometry3f& pose,
             Mesh* m) {
  const Eigen::Vector3f n = du.cross(dv).normalized();
  const int base = static_cast<int>(m->vertices.size());
  for (int j = 0; j <= nv; ++j) {
    for (int i = 0; i <= nu; ++i) {
      const float s = static_cast<float>(i) / nu, t = static_cast<float>(j) / nv;
      m->vertices.push_back(pose * (origin + s * du + t * dv));
      m->normals.push_back(pose.linear() * n);
      m->colors.push_back(Sample(tex, s, 1.0f - t));
    }
  }
  for (int j = 0; j < nv; ++j) {
    for (int i = 0; i < nu; ++i) {
      const int a = base + j * (nu + 1) + i, b = a + 1, c = a + nu + 1, d = c + 1;
      m->triangles.push_back({a, b, d});
      m->triangles.push_back({a, d, c});
    }
  }
}

int Cells(float length, float spacing) {
  return std::max(1, static_cast<int>(std::ceil(length / spacing)));
}

}  // namespace

ColorImage MakeLabelTexture(int width, int height, uint64_t seed) {
  std::mt19937_64 rng(seed * 0x9e3779b97f4a7c15ull + 1);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  cv::Mat img(height, width, CV_8UC3, RandomColour(rng));
  const int blocks = 4 + static_cast<int>(rng() % 5);
  for (int i = 0; i < blocks; ++i) {  // large coloured panels
    const cv::Point a(static_cast<int>(uni(rng) * width), static_cast<int>(uni(rng) * height));
    const cv::Point b(a.x + static_cast<int>((0.1 + 0.4 * uni(rng)) * width),
                      a.y + static_cast<int>((0.1 + 0.3 * uni(rng)) * height));
    cv::rectangle(img, a, b, RandomColour(rng), cv::FILLED);
  }
  const int discs = 3 + static_cast<int>(rng() % 6);
  for (int i = 0; i < discs; ++i) {
    const cv::Point c(static_cast<int>(uni(rng) * width), static_cast<int>(uni(rng) * height));
    const int r = static_cast<int>((0.03 + 0.12 * uni(rng)) * std::min(width, height));
    cv::circle(img, c, r, RandomColour(rng), cv::FILLED, cv::LINE_AA);
    cv::circle(img, c, r / 2, RandomColour(rng), 2, cv::LINE_AA);
  }
  if (rng() % 2) {  // diagonal stripes across one band
    const cv::Scalar col = RandomColour(rng);
    const int y0 = static_cast<int>(uni(rng) * height * 0.7), band = height / 6;
    for (int x = -height; x < width; x += 14)
      cv::line(img, {x, y0}, {x + band, y0 + band}, col, 4, cv::LINE_AA);
  }
  // Rows of glyph-like marks ("text"): short bars and dots of varying size.
  const int rows = 3 + static_cast<int>(rng() % 5);
  for (int r = 0; r < rows; ++r) {
    const cv::Scalar ink = RandomColour(rng);
    const int y = static_cast<int>(uni(rng) * height), gh = 6 + static_cast<int>(rng() % 10);
    for (int x = static_cast<int>(uni(rng) * width * 0.3); x < width - 10;) {
      const int gw = 3 + static_cast<int>(rng() % 9);
      if (rng() % 4 == 0) {
        cv::circle(img, {x + gw / 2, y + gh / 2}, gw / 2 + 1, ink, cv::FILLED);
      } else {
        cv::rectangle(img, {x, y + static_cast<int>(rng() % (gh / 2 + 1))}, {x + gw, y + gh}, ink,
                      cv::FILLED);
      }
      x += gw + 2 + static_cast<int>(rng() % 6) + (rng() % 7 == 0 ? 12 : 0);
    }
  }
  ColorImage out(width, height);
  for (int v = 0; v < height; ++v)
    for (int u = 0; u < width; ++u) {
      const cv::Vec3b p = img.at<cv::Vec3b>(v, u);
      out.at(u, v) = Rgb8{p[0], p[1], p[2]};
    }
  return out;
}

Mesh MakeTexturedBox(const Eigen::Vector3f& size,
                     const Eigen::Isometry3f& pose,
                     uint64_t seed,
                     float spacing) {
  Mesh m;
  const Eigen::Vector3f h = size / 2.0f;
  for (int a = 0; a < 3; ++a) {
    for (int s = -1; s <= 1; s += 2) {
      const int b = (a + 1) % 3, c = (a + 2) % 3;
      // Face spanned by axes b and c (right-handed with a for s > 0, swapped for s < 0).
      const int ub = s > 0 ? b : c, vb = s > 0 ? c : b;
      Eigen::Vector3f origin = Eigen::Vector3f::Zero(), du = Eigen::Vector3f::Zero(),
                      dv = Eigen::Vector3f::Zero();
      origin[a] = s * h[a];
      origin[ub] = -h[ub];
      origin[vb] = -h[vb];
      du[ub] = size[ub];
      dv[vb] = size[vb];
      const int px = std::max(32, static_cast<int>(size[ub] / 0.001f)),
                py = std::max(32, static_cast<int>(size[vb] / 0.001f));
      const cv::Mat tex = ToMat(MakeLabelTexture(px, py, seed * 16 + a * 2 + (s > 0)));
      AddGrid(origin, du, dv, Cells(size[ub], spacing), Cells(size[vb], spacing), tex, pose, &m);
    }
  }
  return m;
}

Mesh MakeTexturedCylinder(
    float radius, float length, const Eigen::Isometry3f& pose, uint64_t seed, float spacing) {
  Mesh m;
  const float circumference = 2.0f * static_cast<float>(M_PI) * radius;
  const int nu = Cells(circumference, spacing), nv = Cells(length, spacing);
  const cv::Mat tex =
      ToMat(MakeLabelTexture(std::max(64, static_cast<int>(circumference / 0.001f)),
                             std::max(32, static_cast<int>(length / 0.001f)), seed));
  const int base = 0;
  for (int j = 0; j <= nv; ++j) {
    for (int i = 0; i <= nu; ++i) {
      const float phi = 2.0f * static_cast<float>(M_PI) * i / nu;
      const Eigen::Vector3f d(std::cos(phi), std::sin(phi), 0.0f);
      const float z = -length / 2 + length * j / nv;
      m.vertices.push_back(pose * (radius * d + Eigen::Vector3f(0, 0, z)));
      m.normals.push_back(pose.linear() * d);
      m.colors.push_back(
          Sample(tex, static_cast<float>(i) / nu, 1.0f - static_cast<float>(j) / nv));
    }
  }
  for (int j = 0; j < nv; ++j)
    for (int i = 0; i < nu; ++i) {
      const int a = base + j * (nu + 1) + i, b = a + 1, c = a + nu + 1, d = c + 1;
      m.triangles.push_back({a, b, d});
      m.triangles.push_back({a, d, c});
    }
  std::mt19937_64 rng(seed + 99);
  const Rgb8 cap{static_cast<uint8_t>(rng() % 256), static_cast<uint8_t>(rng() % 256),
                 static_cast<uint8_t>(rng() % 256)};
  Mesh caps = MakeCylinder(radius * 0.999f, length, pose, cap, std::max(24, nu / 4));
  // Keep only the two caps of the plain cylinder (its side is replaced by the label).
  Mesh only_caps;
  for (const auto& t : caps.triangles) {
    const Eigen::Vector3f n = pose.linear().transpose() * caps.normals[t[0]];
    if (std::abs(n.z()) > 0.5f) only_caps.triangles.push_back(t);
  }
  only_caps.vertices = caps.vertices;
  only_caps.normals = caps.normals;
  only_caps.colors = caps.colors;
  m.Append(only_caps);
  return m;
}

}  // namespace scenepose
