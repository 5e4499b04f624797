// Shared set-up for the loopback integration tests: a trained bundle of the procedural
// objects and rendered frames, encoded as wire requests.
#pragma once

#include <filesystem>
#include <memory>

#include <gtest/gtest.h>

#include "convert.h"
#include "test_support.h"

namespace scenepose::testing {

inline RenderedFrame RenderScene(const std::vector<SynthObject>& objects, uint64_t seed) {
  SceneGeneratorOptions so;
  so.seed = seed;
  so.frames = 1;
  so.sensor.depth_noise_at_1m = 0.0015;
  auto s = GenerateScene(objects, so);
  EXPECT_TRUE(s.ok());
  auto f = RenderSceneFrame(objects, *s, 0, so);
  EXPECT_TRUE(f.ok());
  return *f;
}

inline ::scenepose::v1::EstimateRequest RequestFor(const Frame& frame, const std::string& id) {
  ::scenepose::v1::EstimateRequest req;
  Frame f = frame;
  f.frame_id = id;
  f.timestamp_s = 1765000000.25;
  EXPECT_TRUE(FrameToProto(f, FrameEncoding{}, req.mutable_frame()).ok());
  return req;
}

}  // namespace scenepose::testing
