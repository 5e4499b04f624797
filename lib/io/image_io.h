// Depth and colour images: files and in-memory encodings (PNG, JPEG, TIFF via OpenCV).
#pragma once

#include <string>
#include <utility>

#include "absl/status/statusor.h"
#include "core/image.h"

namespace scenepose {

/// Reads a 16-bit single-channel depth image (PNG or TIFF) and converts it to metres with
/// `metres_per_unit` (> 0). NOT_FOUND for a missing file, INVALID_ARGUMENT for another format.
absl::StatusOr<DepthImage> ReadDepthImage(const std::string& path, double metres_per_unit);
/// Reads an 8-bit colour image (PNG, JPEG, TIFF) as RGB.
absl::StatusOr<ColorImage> ReadColorImage(const std::string& path);

/// Writes depth as a 16-bit PNG in units of `metres_per_unit` (BOP: 0.001, millimetres),
/// rounding to the nearest unit; depths beyond the uint16 range become 0 (no measurement).
absl::Status WriteDepthPng(const std::string& path,
                           const DepthImage& depth,
                           double metres_per_unit = 0.001);
absl::Status WriteColorPng(const std::string& path, const ColorImage& color);
/// Writes a label image as a 16-bit PNG (labels must be in [0, 65535]).
absl::Status WriteLabelPng(const std::string& path, const LabelImage& labels);
/// Reads labels (8- or 16-bit single-channel PNG, e.g. BOP masks or our labels/).
absl::StatusOr<LabelImage> ReadLabelPng(const std::string& path);
/// Writes an 8-bit single-channel PNG (BOP masks: 255 = inside).
absl::Status WriteMaskPng(const std::string& path, const Image<uint8_t>& mask);

/// Width and height from the header of PNG or JPEG bytes, without decoding: so a request can
/// be checked against its intrinsics before any pixel buffer is allocated (a 70-byte PNG can
/// claim 20000 x 20000 pixels). INVALID_ARGUMENT when the bytes are neither, or the header is
/// cut short.
absl::StatusOr<std::pair<int, int>> EncodedImageSize(const std::string& bytes);

/// Decodes a 16-bit PNG held in memory into metres. Like DecodeColorImage, refuses (before
/// decoding) an image whose header claims more than kMaxDecodedSide pixels on a side.
inline constexpr int kMaxDecodedSide = 8192;
absl::StatusOr<DepthImage> DecodeDepthPng(const std::string& bytes, double metres_per_unit);
/// Decodes a PNG or JPEG colour image held in memory.
absl::StatusOr<ColorImage> DecodeColorImage(const std::string& bytes);
/// Depth in units of `metres_per_unit` as a 16-bit PNG, in memory.
absl::StatusOr<std::string> EncodeDepthPng(const DepthImage& depth, double metres_per_unit);
/// Colour as PNG (or JPEG with `jpeg_quality` in 1..100), in memory.
absl::StatusOr<std::string> EncodeColorImage(const ColorImage& color, int jpeg_quality = 0);

}  // namespace scenepose
