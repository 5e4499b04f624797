// Shared helpers for tests: the procedural objects as recognizable models, rendered scenes.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "geometry/voxel_grid.h"
#include "pipelines/registry.h"
#include "registration/model_library.h"
#include "render/rasterizer.h"
#include "render/virtual_scan.h"
#include "synth/bop_writer.h"
#include "synth/procedural_objects.h"
#include "synth/scene_generator.h"
#include "synth/sensor_model.h"
#include "synth/training_views.h"
#include "workflow/trainer.h"

namespace scenepose::testing {

/// `obj` alone at `pose` (no table) with the default camera; `kinect`: through the Kinect v1
/// model (seed 11).
inline Frame RenderAlone(const SynthObject& obj,
                         const Eigen::Isometry3d& pose,
                         bool kinect = false) {
  RenderObject r;
  r.mesh = &obj.mesh;
  r.pose = pose;
  auto img = Render({r}, Intrinsics::Default());
  EXPECT_TRUE(img.ok());
  Frame f;
  f.intrinsics = Intrinsics::Default();
  f.depth = img->depth;
  f.color = img->color;
  if (kinect) {
    auto sf = SimulateSensor(*img, f.intrinsics, SensorOptions::KinectV1(), 11);
    EXPECT_TRUE(sf.ok()) << sf.status();
    if (sf.ok()) f = *std::move(sf);
  }
  return f;
}

/// ../shared/data, or empty (and the test is skipped by the caller) when absent.
inline std::string SharedData() {
  const std::string p = SCENEPOSE_SHARED_DATA;
  return std::filesystem::is_directory(p) ? p : std::string();
}

#define SKIP_WITHOUT_SHARED_DATA()                                                  \
  if (::scenepose::testing::SharedData().empty()) {                                 \
    GTEST_SKIP() << "../shared/data is absent: skipping the test on the real data"; \
  }

/// A procedural object with its scanned surface (2 mm spacing).
inline SynthObject ToSynth(const ProceduralObject& p) {
  SynthObject s;
  s.id = p.id;
  s.name = p.name;
  s.mesh = p.mesh;
  auto scan = ScanMesh(p.mesh, VirtualScanOptions{});
  EXPECT_TRUE(scan.ok()) << scan.status();
  auto vox = VoxelDownsample(*scan, {0.002});
  EXPECT_TRUE(vox.ok());
  s.surface = vox->cloud;
  return s;
}

inline std::vector<SynthObject> ProceduralSynthObjects() {
  std::vector<SynthObject> out;
  for (const auto& p : ProceduralObjectSet()) out.push_back(ToSynth(p));
  return out;
}

inline std::shared_ptr<const ModelLibrary> LibraryFor(const std::vector<SynthObject>& objects,
                                                      const ModelLibraryOptions& o = {}) {
  std::vector<ModelInput> in;
  for (const auto& s : objects) in.push_back({s.id, s.name, s.surface, 0.0});
  auto lib = ModelLibrary::Build(in, o);
  EXPECT_TRUE(lib.ok()) << lib.status();
  return lib.ok() ? *lib : nullptr;
}

/// Renders turntable views of each object and writes them as `dir`/train (one BOP scene per
/// object, as scenepose-synth views does).
inline void WriteTrainingViews(const std::vector<SynthObject>& objects,
                               const TrainingViewOptions& vo,
                               const std::string& dir) {
  for (const auto& obj : objects) {
    auto v = RenderTrainingViews(obj, vo);
    ASSERT_TRUE(v.ok()) << v.status();
    BopSceneWriter w(dir, dir + "/train", obj.id);
    for (size_t i = 0; i < v->size(); ++i) ASSERT_TRUE(w.Add(int(i), (*v)[i]).ok());
    ASSERT_TRUE(w.Finish().ok());
  }
}

/// The textured tests' training views: 6 azimuths of every resting orientation, no random or
/// background views (quick to render, and every face a dropped object turns up).
inline TrainingViewOptions TexturedViews() {
  TrainingViewOptions vo;
  vo.azimuths = 6;
  vo.random_views = 0;
  vo.background_views = 0;
  vo.all_resting_orientations = true;
  return vo;
}

/// A test suite's own scratch folder, temp/scenepose_NAME_PID, empty.
inline std::filesystem::path FreshTempDir(const std::string& name) {
  const std::filesystem::path p = std::filesystem::temp_directory_path() /
                                  ("scenepose_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(p);
  return p;
}

/// The objects of procedural set `set` that `keep` accepts (all when empty), as recognizable
/// objects, with their BOP models written to `models_dir` (the fixture of the pipeline tests).
inline std::vector<SynthObject> WriteProceduralModels(
    const std::string& set,
    const std::string& models_dir,
    const std::function<bool(const ProceduralObject&)>& keep = {}) {
  std::vector<SynthObject> objects;
  auto procedural = ProceduralObjects(set);
  EXPECT_TRUE(procedural.ok()) << procedural.status();
  if (!procedural.ok()) return objects;
  std::vector<BopModelEntry> models;
  for (const auto& p : *procedural) {
    if (keep && !keep(p)) continue;
    objects.push_back(ToSynth(p));
    models.push_back(BopModelOf(p));
  }
  const absl::Status written = WriteBopModels(models_dir, models);
  EXPECT_TRUE(written.ok()) << written;
  return objects;
}

/// Trains a bundle with `o` (printing the trainer's report) and loads it; nullptr, and a
/// failed expectation, when either step fails.
inline std::shared_ptr<const ModelBundle> TrainAndLoad(const TrainOptions& o) {
  auto r = TrainBundle(o);
  EXPECT_TRUE(r.ok()) << r.status();
  if (!r.ok()) return nullptr;
  for (const auto& l : r->lines) std::printf("%s\n", l.c_str());
  auto b = LoadBundle(o.out_dir);
  EXPECT_TRUE(b.ok()) << b.status();
  return b.ok() ? *b : nullptr;
}
/// Writes the procedural objects as a BOP models/ folder in `root`/objects and trains a
/// baseline bundle into `root`/bundle; returns the bundle folder.
inline std::string TrainProceduralBundle(const std::filesystem::path& root,
                                         const std::string& bundle_id = "itest",
                                         const std::string& version = "") {
  std::vector<BopModelEntry> models;
  for (const auto& p : ProceduralObjectSet()) models.push_back(BopModelOf(p));
  EXPECT_TRUE(WriteBopModels((root / "objects").string(), models).ok());
  TrainOptions o;
  o.objects_dir = (root / "objects").string();
  o.out_dir = (root / "bundle").string();
  o.bundle_id = bundle_id;
  o.version = version;
  o.calibrate = false;  // fast: tests of the calibration train their own
  auto r = TrainBundle(o);
  EXPECT_TRUE(r.ok()) << r.status();
  return o.out_dir;
}

}  // namespace scenepose::testing
