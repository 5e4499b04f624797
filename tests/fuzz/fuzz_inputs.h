// Input decoding shared by the fuzz targets (request_fuzz, pipeline_fuzz): a frame built around
// fuzzed image bytes, its size taken from the input's first 4 bytes.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "wire/pipeline_codec.h"

namespace scenepose::fuzz {

namespace pb = ::scenepose::v1;

/// mode 1: depth PNG16 bytes, 2: colour PNG, 3: colour JPEG (with a constant depth), 4: raw
/// uint16 depth; width and height (each below `max_side`) from the first 4 bytes.
inline pb::EstimateRequest Framed(const uint8_t* data, size_t size, int mode, int max_side = 1024) {
  pb::EstimateRequest req;
  const int w = size >= 2 ? (data[0] | data[1] << 8) % max_side : 8;
  const int h = size >= 4 ? (data[2] | data[3] << 8) % max_side : 8;
  const size_t skip = size >= 4 ? 4 : size;
  const std::string bytes(reinterpret_cast<const char*>(data) + skip, size - skip);
  pb::Frame* f = req.mutable_frame();
  auto* k = f->mutable_depth_intrinsics();
  k->set_fx(500);
  k->set_fy(500);
  k->set_cx(w / 2.0);
  k->set_cy(h / 2.0);
  k->set_width(static_cast<uint32_t>(w));
  k->set_height(static_cast<uint32_t>(h));
  f->mutable_depth()->set_metres_per_unit(0.001);
  if (mode == 1 || mode == 4) {
    f->mutable_depth()->set_encoding(mode == 1 ? pb::DepthImage::DEPTH_ENCODING_PNG16
                                               : pb::DepthImage::DEPTH_ENCODING_RAW_UINT16_LE);
    f->mutable_depth()->set_data(bytes);
  } else {
    std::string depth(static_cast<size_t>(w) * h * 2, '\0');
    for (size_t i = 0; i < depth.size(); i += 2) depth[i + 1] = 3;  // 768 mm everywhere
    f->mutable_depth()->set_encoding(pb::DepthImage::DEPTH_ENCODING_RAW_UINT16_LE);
    f->mutable_depth()->set_data(depth);
    f->mutable_color()->set_encoding(mode == 2 ? pb::ColorImage::COLOR_ENCODING_PNG
                                               : pb::ColorImage::COLOR_ENCODING_JPEG);
    f->mutable_color()->set_data(bytes);
  }
  return req;
}

/// The targets' use of one input: its first byte picks the mode (0: the rest is a serialised
/// EstimateRequest; 1-4: image bytes framed by Framed), and `use` gets the request.
template <class Use>
void Dispatch(const uint8_t* data, size_t size, int max_side, Use&& use) {
  if (size == 0) return;
  const int mode = data[0] % 5;
  if (mode == 0) {
    pb::EstimateRequest req;
    if (req.ParseFromArray(data + 1, static_cast<int>(size - 1))) use(req);
  } else {
    use(Framed(data + 1, size - 1, mode, max_side));
  }
}

}  // namespace scenepose::fuzz
