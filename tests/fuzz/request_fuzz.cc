// libFuzzer entry point over what the server does with a request's bytes before any pipeline
// runs. The first input byte picks how the rest is used, so the image decoders are reached
// directly as well as through a parsed message:
//   0: the rest is a serialised EstimateRequest (FrameFromProto + RequestFromProto);
//   1: depth PNG16 bytes, 2: colour PNG bytes, 3: colour JPEG bytes, each in a frame whose
//      intrinsics take their size from the next 4 bytes (2 x uint16, little-endian);
//   4: raw uint16 depth with the same sizes.
// Every call must return OK or an error status: no crash, no sanitizer report, no leak, no
// allocation beyond libFuzzer's -rss_limit_mb / -malloc_limit_mb.
//
// SCENEPOSE_FUZZ_WRITE_SEEDS=DIR ./request_fuzz writes a seed corpus of valid requests (a
// small synthetic frame in every encoding) to DIR and exits.
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <string>

#include "fuzz_inputs.h"
#include "wire/pipeline_codec.h"

namespace {

namespace pb = ::scenepose::v1;
using scenepose::ColorImage;
using scenepose::DepthImage;
using scenepose::Frame;

void Check(const pb::EstimateRequest& req) {
  auto frame = scenepose::FrameFromProto(req.frame());
  if (frame.ok() && (frame->depth.width <= 0 || frame->depth.height <= 0))
    std::abort();  // OK must be usable
  (void)scenepose::RequestFromProto(req);
}

void WriteSeeds(const std::string& dir) {
  Frame frame;
  frame.intrinsics = {60.0, 60.0, 15.5, 11.5, 32, 24};
  frame.depth = DepthImage(32, 24);
  frame.color = ColorImage(32, 24);
  for (int v = 0; v < 24; ++v) {
    for (int u = 0; u < 32; ++u) {
      frame.depth.at(u, v) = (u + v) % 7 == 0 ? 0.0f : 0.6f + 0.01f * u;
      frame.color.at(u, v) = {static_cast<uint8_t>(8 * u), static_cast<uint8_t>(10 * v),
                              static_cast<uint8_t>(60 + u + v)};
    }
  }
  frame.frame_id = "seed";
  int n = 0;
  auto write = [&](char mode, const std::string& rest) {
    std::ofstream(dir + "/seed" + std::to_string(n++), std::ios::binary) << mode << rest;
  };
  for (const char* color : {"png", "jpeg", "raw", "none"}) {
    for (bool depth_png : {true, false}) {
      scenepose::FrameEncoding enc;
      enc.color = color;
      enc.depth_png = depth_png;
      pb::EstimateRequest req;
      if (!scenepose::FrameToProto(frame, enc, req.mutable_frame()).ok()) std::abort();
      req.add_object_ids(1);
      req.set_score_threshold(0.5f);
      req.mutable_workspace()->mutable_min_m()->set_z(0.1);
      req.mutable_workspace()->mutable_max_m()->set_z(2.0);
      write('\0', req.SerializeAsString());
      const std::string size("\x20\x00\x18\x00", 4);  // 32 x 24
      if (depth_png) write('\1', size + req.frame().depth().data());
      if (std::string(color) == "png") write('\2', size + req.frame().color().data());
      if (std::string(color) == "jpeg") write('\3', size + req.frame().color().data());
      if (!depth_png) write('\4', size + req.frame().depth().data());
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  if (const char* dir = std::getenv("SCENEPOSE_FUZZ_WRITE_SEEDS")) {
    WriteSeeds(dir);
    std::exit(0);
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  scenepose::fuzz::Dispatch(data, size, 1024, [](const pb::EstimateRequest& req) { Check(req); });
  return 0;
}
