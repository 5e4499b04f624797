#include "io/image_io.h"

#include <cmath>
#include <cstring>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "absl/strings/str_cat.h"

namespace scenepose {
namespace {

absl::Status CheckScale(double metres_per_unit) {
  if (!std::isfinite(metres_per_unit) || metres_per_unit <= 0.0) {
    return absl::InvalidArgumentError(
        absl::StrCat("depth scale ", metres_per_unit, " metres per unit; expected a value > 0"));
  }
  return absl::OkStatus();
}

absl::StatusOr<DepthImage> DepthFromMat(const cv::Mat& m,
                                        double metres_per_unit,
                                        const std::string& what) {
  if (m.empty()) return absl::InvalidArgumentError(what + ": not a decodable image");
  if (m.channels() != 1 || m.depth() != CV_16U) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": depth must be 16-bit single-channel; got ", m.channels(),
                     " channel(s) of OpenCV depth ", m.depth()));
  }
  DepthImage d(m.cols, m.rows);
  for (int v = 0; v < m.rows; ++v) {
    const uint16_t* row = m.ptr<uint16_t>(v);
    for (int u = 0; u < m.cols; ++u) d.at(u, v) = static_cast<float>(row[u] * metres_per_unit);
  }
  return d;
}

absl::StatusOr<ColorImage> ColorFromMat(const cv::Mat& m, const std::string& what) {
  if (m.empty()) return absl::InvalidArgumentError(what + ": not a decodable image");
  cv::Mat bgr;
  if (m.depth() != CV_8U) {
    return absl::InvalidArgumentError(what + ": colour must have 8 bits per channel");
  }
  if (m.channels() == 1) {
    cv::Mat tmp[] = {m, m, m};
    cv::merge(tmp, 3, bgr);
  } else if (m.channels() == 3) {
    bgr = m;
  } else if (m.channels() == 4) {
    std::vector<cv::Mat> ch;
    cv::split(m, ch);
    ch.pop_back();
    cv::merge(ch, bgr);
  } else {
    return absl::InvalidArgumentError(what + ": unsupported channel count");
  }
  ColorImage c(bgr.cols, bgr.rows);
  for (int v = 0; v < bgr.rows; ++v) {
    const cv::Vec3b* row = bgr.ptr<cv::Vec3b>(v);
    for (int u = 0; u < bgr.cols; ++u) c.at(u, v) = Rgb8{row[u][2], row[u][1], row[u][0]};
  }
  return c;
}

cv::Mat DepthToMat(const DepthImage& depth, double metres_per_unit) {
  cv::Mat m(depth.height, depth.width, CV_16UC1);
  for (int v = 0; v < depth.height; ++v) {
    uint16_t* row = m.ptr<uint16_t>(v);
    for (int u = 0; u < depth.width; ++u) {
      const double units = std::round(depth.at(u, v) / metres_per_unit);
      row[u] = (units > 0.0 && units <= 65535.0) ? static_cast<uint16_t>(units) : 0;
    }
  }
  return m;
}

cv::Mat ColorToMat(const ColorImage& color) {
  cv::Mat m(color.height, color.width, CV_8UC3);
  for (int v = 0; v < color.height; ++v) {
    cv::Vec3b* row = m.ptr<cv::Vec3b>(v);
    for (int u = 0; u < color.width; ++u) {
      const Rgb8& c = color.at(u, v);
      row[u] = cv::Vec3b(c.b, c.g, c.r);
    }
  }
  return m;
}

absl::Status CheckReadable(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return absl::NotFoundError("image file not found: " + path);
  }
  return absl::OkStatus();
}

absl::Status Write(const std::string& path, const cv::Mat& m) {
  try {
    if (!cv::imwrite(path, m)) return absl::InternalError("could not write image " + path);
  } catch (const cv::Exception& e) {
    return absl::InternalError("could not write image " + path + ": " + e.what());
  }
  return absl::OkStatus();
}

cv::Mat Decode(const std::string& bytes, int flags) {
  if (bytes.empty()) return {};
  try {
    const cv::Mat buf(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
    return cv::imdecode(buf, flags);
  } catch (const cv::Exception&) {
    return {};
  }
}

}  // namespace

absl::StatusOr<DepthImage> ReadDepthImage(const std::string& path, double metres_per_unit) {
  if (auto s = CheckScale(metres_per_unit); !s.ok()) return s;
  if (auto s = CheckReadable(path); !s.ok()) return s;
  cv::Mat m;
  try {
    m = cv::imread(path, cv::IMREAD_ANYDEPTH | cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(path + ": " + e.what());
  }
  return DepthFromMat(m, metres_per_unit, path);
}

absl::StatusOr<ColorImage> ReadColorImage(const std::string& path) {
  if (auto s = CheckReadable(path); !s.ok()) return s;
  cv::Mat m;
  try {
    m = cv::imread(path, cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(path + ": " + e.what());
  }
  return ColorFromMat(m, path);
}

absl::Status WriteDepthPng(const std::string& path,
                           const DepthImage& depth,
                           double metres_per_unit) {
  if (auto s = CheckScale(metres_per_unit); !s.ok()) return s;
  return Write(path, DepthToMat(depth, metres_per_unit));
}

absl::Status WriteColorPng(const std::string& path, const ColorImage& color) {
  return Write(path, ColorToMat(color));
}

absl::Status WriteLabelPng(const std::string& path, const LabelImage& labels) {
  cv::Mat m(labels.height, labels.width, CV_16UC1);
  for (int v = 0; v < labels.height; ++v) {
    for (int u = 0; u < labels.width; ++u) {
      const int32_t l = labels.at(u, v);
      if (l < 0 || l > 65535) {
        return absl::InvalidArgumentError(absl::StrCat("label ", l, " outside [0, 65535]"));
      }
      m.at<uint16_t>(v, u) = static_cast<uint16_t>(l);
    }
  }
  return Write(path, m);
}

absl::Status WriteMaskPng(const std::string& path, const Image<uint8_t>& mask) {
  cv::Mat m(mask.height, mask.width, CV_8UC1);
  std::memcpy(m.data, mask.data.data(), mask.data.size());
  return Write(path, m);
}

absl::StatusOr<LabelImage> ReadLabelPng(const std::string& path) {
  if (auto s = CheckReadable(path); !s.ok()) return s;
  cv::Mat m;
  try {
    m = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(path + ": " + e.what());
  }
  if (m.empty() || m.channels() != 1 || (m.depth() != CV_8U && m.depth() != CV_16U)) {
    return absl::InvalidArgumentError(path +
                                      ": labels must be an 8- or 16-bit single-channel image");
  }
  cv::Mat wide;
  m.convertTo(wide, CV_32S);
  LabelImage l(wide.cols, wide.rows);
  for (int v = 0; v < wide.rows; ++v)
    for (int u = 0; u < wide.cols; ++u) l.at(u, v) = wide.at<int32_t>(v, u);
  return l;
}

absl::StatusOr<std::pair<int, int>> EncodedImageSize(const std::string& bytes) {
  const auto* b = reinterpret_cast<const uint8_t*>(bytes.data());
  const size_t n = bytes.size();
  auto be16 = [&](size_t i) { return (b[i] << 8) | b[i + 1]; };
  auto be32 = [&](size_t i) {
    return (static_cast<uint32_t>(be16(i)) << 16) | static_cast<uint32_t>(be16(i + 2));
  };
  static const uint8_t kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (n >= 8 && std::memcmp(b, kPng, 8) == 0) {
    // The first chunk must be IHDR: length (4), type (4), width (4), height (4).
    if (n < 24 || std::memcmp(b + 12, "IHDR", 4) != 0)
      return absl::InvalidArgumentError("PNG without an IHDR header");
    const uint32_t w = be32(16), h = be32(20);
    if (w > INT32_MAX || h > INT32_MAX)
      return absl::InvalidArgumentError("PNG header size out of range");
    return std::make_pair(static_cast<int>(w), static_cast<int>(h));
  }
  if (n >= 4 && b[0] == 0xff && b[1] == 0xd8) {
    // Walk the marker segments to the first start-of-frame (SOF0..SOF15 except DHT C4,
    // JPG C8 and DAC CC): length (2), precision (1), height (2), width (2).
    size_t i = 2;
    while (i + 4 <= n) {
      if (b[i] != 0xff) return absl::InvalidArgumentError("JPEG marker expected");
      const uint8_t m = b[i + 1];
      if (m == 0xff) {  // fill byte
        ++i;
        continue;
      }
      if (m == 0xd8 || m == 0x01 || (m >= 0xd0 && m <= 0xd7)) {  // no length
        i += 2;
        continue;
      }
      const size_t len = static_cast<size_t>(be16(i + 2));
      if (len < 2) return absl::InvalidArgumentError("JPEG segment length < 2");
      if (m >= 0xc0 && m <= 0xcf && m != 0xc4 && m != 0xc8 && m != 0xcc) {
        if (i + 9 > n) break;
        return std::make_pair(be16(i + 7), be16(i + 5));
      }
      if (m == 0xd9 || m == 0xda) break;  // end of image / scan before any frame header
      i += 2 + len;
    }
    return absl::InvalidArgumentError("JPEG without a frame header");
  }
  return absl::InvalidArgumentError("neither PNG nor JPEG");
}

namespace {
// Refuses what would decode to an absurd buffer, from the header alone.
absl::Status CheckDecodable(const std::string& bytes, const char* what) {
  auto size = EncodedImageSize(bytes);
  if (!size.ok())
    return absl::InvalidArgumentError(std::string(what) + ": " +
                                      std::string(size.status().message()));
  if (size->first <= 0 || size->second <= 0 || size->first > kMaxDecodedSide ||
      size->second > kMaxDecodedSide) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": header says ", size->first, " x ",
                                                   size->second, " pixels; expected 1..",
                                                   kMaxDecodedSide, " per side"));
  }
  return absl::OkStatus();
}
}  // namespace

absl::StatusOr<DepthImage> DecodeDepthPng(const std::string& bytes, double metres_per_unit) {
  if (auto s = CheckScale(metres_per_unit); !s.ok()) return s;
  if (auto s = CheckDecodable(bytes, "depth PNG"); !s.ok()) return s;
  return DepthFromMat(Decode(bytes, cv::IMREAD_ANYDEPTH | cv::IMREAD_GRAYSCALE), metres_per_unit,
                      "depth PNG");
}

absl::StatusOr<ColorImage> DecodeColorImage(const std::string& bytes) {
  if (auto s = CheckDecodable(bytes, "colour image"); !s.ok()) return s;
  return ColorFromMat(Decode(bytes, cv::IMREAD_COLOR), "colour image");
}

absl::StatusOr<std::string> EncodeDepthPng(const DepthImage& depth, double metres_per_unit) {
  if (auto s = CheckScale(metres_per_unit); !s.ok()) return s;
  std::vector<uchar> buf;
  if (!cv::imencode(".png", DepthToMat(depth, metres_per_unit), buf)) {
    return absl::InternalError("PNG encoding of depth failed");
  }
  return std::string(buf.begin(), buf.end());
}

absl::StatusOr<std::string> EncodeColorImage(const ColorImage& color, int jpeg_quality) {
  std::vector<uchar> buf;
  const bool jpeg = jpeg_quality > 0;
  if (jpeg_quality > 100) return absl::InvalidArgumentError("JPEG quality must be in 1..100");
  const std::vector<int> params =
      jpeg ? std::vector<int>{cv::IMWRITE_JPEG_QUALITY, jpeg_quality} : std::vector<int>{};
  if (!cv::imencode(jpeg ? ".jpg" : ".png", ColorToMat(color), buf, params)) {
    return absl::InternalError("colour encoding failed");
  }
  return std::string(buf.begin(), buf.end());
}

}  // namespace scenepose
