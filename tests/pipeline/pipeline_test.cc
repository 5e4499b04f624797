#include "pipeline/pipeline.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>

#include "eval/pose_metric.h"
#include "pipeline/fusion.h"
#include "pipeline/stages.h"
#include "pipeline/tracking.h"
#include "pipelines/registry.h"
#include "test_support.h"
#include "verification/calibration.h"

namespace scenepose {
namespace {
namespace fs = std::filesystem;

class PipelineTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(testing::FreshTempDir("pipeline"));
    const std::string dir = testing::TrainProceduralBundle(*root_);
    auto b = LoadBundle(dir);
    ASSERT_TRUE(b.ok()) << b.status();
    bundle_ = new std::shared_ptr<const ModelBundle>(*b);
    objects_ = new std::vector<SynthObject>(testing::ProceduralSynthObjects());
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
    delete bundle_;
    delete objects_;
  }
  static RenderedFrame Scene(uint64_t seed) {
    SceneGeneratorOptions so;
    so.seed = seed;
    so.frames = 1;
    so.sensor.depth_noise_at_1m = 0.0015;
    auto s = GenerateScene(*objects_, so);
    EXPECT_TRUE(s.ok());
    auto f = RenderSceneFrame(*objects_, *s, 0, so);
    EXPECT_TRUE(f.ok());
    return *f;
  }
  static fs::path* root_;  // the bundle's folder, kept for tests that copy it
  static std::shared_ptr<const ModelBundle>* bundle_;
  static std::vector<SynthObject>* objects_;
};
fs::path* PipelineTest::root_ = nullptr;
std::shared_ptr<const ModelBundle>* PipelineTest::bundle_ = nullptr;
std::vector<SynthObject>* PipelineTest::objects_ = nullptr;

TEST_F(PipelineTest, BaselineFindsMostObjectsAndLabelsTheirPixels) {
  const Pipeline pipeline(*bundle_);
  std::map<int, std::vector<Vec3f>> pm;
  for (const auto& o : (*bundle_)->objects()) pm[o.id] = o.surface.points;
  PrecisionRecall pr;
  int label_agree = 0, label_total = 0;
  for (uint64_t seed = 21; seed <= 23; ++seed) {
    const RenderedFrame f = Scene(seed);
    PipelineRequest req;
    req.want_labels = true;
    req.threads = 2;
    auto r = pipeline.Run(f.frame, req);
    ASSERT_TRUE(r.ok()) << r.status();
    pr.Add(MatchFrame(r->detections, f.gt, pm));
    ASSERT_EQ(r->labels.width, 640);
    for (size_t i = 0; i < r->labels.size(); ++i) {
      if (r->labels.data[i] == 0) continue;
      ++label_total;
      label_agree += r->labels.data[i] == f.labels.data[i];
    }
    std::vector<std::string> stages;
    for (const auto& t : r->timings) stages.push_back(t.stage);
    EXPECT_EQ(stages,
              (std::vector<std::string>{"preprocess", "segment", "register", "verify", "labels"}));
    EXPECT_EQ(r->verification, VerificationMode::kGlobal);
    EXPECT_FALSE(r->calibrated) << "the test bundle has no calibration: raw scores";
    for (const auto& d : r->detections) {
      EXPECT_DOUBLE_EQ(d.score, d.raw_score);
      EXPECT_EQ(d.verification_features.size(), FeatureNames().size());
    }
  }
  std::printf(
      "baseline on 3 rendered frames: %d/%d correct, precision %.2f, recall %.2f; labels %.3f\n",
      pr.tp, pr.gt, pr.precision(), pr.recall(), double(label_agree) / std::max(1, label_total));
  EXPECT_GE(pr.recall(), 0.6);
  EXPECT_GE(pr.precision(), 0.8);
  EXPECT_GT(label_agree, 0.9 * label_total);
}

TEST_F(PipelineTest, RequestOptionsFilterDetections) {
  const Pipeline pipeline(*bundle_);
  const RenderedFrame f = Scene(22);
  PipelineRequest all;
  auto r_all = pipeline.Run(f.frame, all);
  ASSERT_TRUE(r_all.ok());
  ASSERT_GE(r_all->detections.size(), 2u);
  PipelineRequest high = all;
  high.score_threshold = 0.99;
  EXPECT_TRUE(pipeline.Run(f.frame, high)->detections.empty());
  PipelineRequest one = all;
  one.object_ids = {r_all->detections[0].object_id};
  one.max_instances_per_object = 1;
  auto r_one = pipeline.Run(f.frame, one);
  ASSERT_TRUE(r_one.ok());
  ASSERT_EQ(r_one->detections.size(), 1u);
  EXPECT_EQ(r_one->detections[0].object_id, one.object_ids[0]);
  // A workspace that excludes the whole scene leaves nothing to find.
  PipelineRequest empty = all;
  empty.workspace = Box3{Eigen::Vector3f(-1, -1, 5), Eigen::Vector3f(1, 1, 6)};
  auto r_empty = pipeline.Run(f.frame, empty);
  ASSERT_TRUE(r_empty.ok());
  EXPECT_TRUE(r_empty->detections.empty());
}

TEST_F(PipelineTest, BadRequestsAreInvalidArgument) {
  const Pipeline pipeline(*bundle_);
  const RenderedFrame f = Scene(21);
  PipelineRequest r;
  r.object_ids = {42};
  auto res = pipeline.Run(f.frame, r);
  EXPECT_EQ(res.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(res.status().message().find("unknown object id 42"), std::string::npos);
  r = PipelineRequest{};
  r.pipeline = "midlevel";
  EXPECT_EQ(pipeline.Run(f.frame, r).status().code(), absl::StatusCode::kInvalidArgument);
  r = PipelineRequest{};
  r.recognizer = RecognizerChoice::kPcl;  // not loaded in this bundle
  EXPECT_EQ(pipeline.Run(f.frame, r).status().code(), absl::StatusCode::kInvalidArgument);
  r = PipelineRequest{};
  r.score_threshold = 2;
  EXPECT_EQ(pipeline.Run(f.frame, r).status().code(), absl::StatusCode::kInvalidArgument);
  Frame empty = f.frame;
  std::fill(empty.depth.data.begin(), empty.depth.data.end(), 0.0f);
  EXPECT_EQ(pipeline.Run(empty, PipelineRequest{}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST_F(PipelineTest, CancellationStopsAtTheNextStageBoundary) {
  const Pipeline pipeline(*bundle_);
  const RenderedFrame f = Scene(21);
  PipelineRequest req;
  int checks = 0;
  req.cancelled = [&checks] { return ++checks >= 1; };  // cancelled from the start
  auto r = pipeline.Run(f.frame, req);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kCancelled);
  EXPECT_NE(r.status().message().find("after preprocessing"), std::string::npos) << r.status();
  EXPECT_EQ(checks, 1);  // no stage after the first check ran
  // The baseline has no foreground / background stage to register every class over.
  PipelineRequest fg;
  fg.segmentation = SegmentationChoice::kForeground;
  r = pipeline.Run(f.frame, fg);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find(
                "segmentation 'foreground' is not one of pipeline baseline's; expected none, "
                "groundtruth"),
            std::string::npos)
      << r.status();
  // Cancelled after the segmentation stage (GS: one region per class, checked between them).
  checks = 0;
  req.segmentation = SegmentationChoice::kGroundTruth;
  req.ground_truth_labels = &f.labels;
  req.cancelled = [&checks] { return ++checks >= 3; };
  r = pipeline.Run(f.frame, req);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kCancelled);
  EXPECT_NE(r.status().message().find("between class regions"), std::string::npos) << r.status();
  // Cancelled inside ObjRecRANSAC's sampling loop (polled every 64 samples, any thread).
  auto polls = std::make_shared<std::atomic<int>>(0);
  PipelineRequest ns;
  ns.threads = 2;
  ns.recognizer = RecognizerChoice::kOrr;
  ns.cancelled = [polls] { return polls->fetch_add(1) >= 3; };
  r = pipeline.Run(f.frame, ns);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kCancelled);
  EXPECT_NE(r.status().message().find("while sampling"), std::string::npos) << r.status();
  // ... and inside the point-pair recogniser's voting (the baseline's default).
  polls->store(0);
  ns.recognizer = RecognizerChoice::kDefault;
  r = pipeline.Run(f.frame, ns);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kCancelled);
  EXPECT_NE(r.status().message().find("while voting"), std::string::npos) << r.status();
  // Never cancelled: the same request completes.
  req.cancelled = [] { return false; };
  EXPECT_TRUE(pipeline.Run(f.frame, req).ok());
}

}  // namespace
}  // namespace scenepose

namespace scenepose {
namespace {

// A hand-held video of one scene: `frames` camera poses 1 degree apart with a little jitter.
SceneGeneratorOptions VideoOptions(uint64_t seed, int frames) {
  SceneGeneratorOptions so;
  so.seed = seed;
  so.frames = frames;
  so.sweep_deg_per_frame = 1.0;
  so.jitter_deg = 0.3;
  so.sensor.depth_noise_at_1m = 0.0015;
  return so;
}
std::vector<RenderedFrame> Video(const std::vector<SynthObject>& objects,
                                 uint64_t seed,
                                 int frames) {
  const SceneGeneratorOptions so = VideoOptions(seed, frames);
  auto s = GenerateScene(objects, so);
  EXPECT_TRUE(s.ok());
  std::vector<RenderedFrame> out;
  for (int i = 0; i < frames; ++i) {
    auto f = RenderSceneFrame(objects, *s, i, so);
    EXPECT_TRUE(f.ok());
    out.push_back(*std::move(f));
  }
  return out;
}

// The tracking of the video tests: a full detection every 4th frame; `trigger`: also when a
// new region appears (TrackingOptions' default).
TrackingOptions EveryFourthFrame(bool trigger) {
  TrackingOptions to;
  to.full_every = 4;
  if (!trigger) to.new_region_pixels = 0;
  return to;
}
PipelineRequest OnTwoThreads() {
  PipelineRequest req;
  req.threads = 2;
  return req;
}

// Tracking a hand-held video: the first frame runs the full detection, the next ones are
// tracked (until full_every), every detection keeps its track id and stays correct; a frame of
// another scene (the objects moved) loses the tracks and is detected afresh the same frame.
TEST_F(PipelineTest, TrackingFollowsAVideoAndDetectsAfreshWhenObjectsMove) {
  const Pipeline pipeline(*bundle_);
  std::map<int, std::vector<Vec3f>> pm;
  for (const auto& o : (*bundle_)->objects()) pm[o.id] = o.surface.points;
  Tracker tracker(EveryFourthFrame(true));
  const PipelineRequest req = OnTwoThreads();
  const std::vector<RenderedFrame> video = Video(*objects_, 41, 6);
  std::map<uint64_t, int> object_of_track;
  std::set<uint64_t> first_ids;
  for (size_t i = 0; i < video.size(); ++i) {
    auto r = tracker.Step(pipeline, video[i].frame, req);
    ASSERT_TRUE(r.ok()) << r.status();
    EXPECT_EQ(r->full_detection, i % 4 == 0) << "frame " << i;
    EXPECT_EQ(r->lost, 0) << "frame " << i;
    const auto& dets = r->result.detections;
    ASSERT_GE(dets.size(), video[i].gt.size() - 1) << "frame " << i;
    const FrameMatch m = MatchFrame(dets, video[i].gt, pm);
    EXPECT_EQ(m.tp, static_cast<int>(dets.size())) << "frame " << i << ": a wrong detection";
    for (const Detection& d : dets) {
      EXPECT_GT(d.track_id, 0u);
      EXPECT_GT(d.score, 0.0);
      if (i == 0) first_ids.insert(d.track_id);
      auto it = object_of_track.emplace(d.track_id, d.object_id).first;
      EXPECT_EQ(it->second, d.object_id) << "track " << d.track_id << " changed object";
      if (i > 0) {
        EXPECT_TRUE(first_ids.count(d.track_id)) << "frame " << i << ": new track " << d.track_id;
      }
    }
    if (i > 0 && !r->full_detection) {
      EXPECT_EQ(r->result.registration, "track");
      // Prepared as the pipeline's own frames are, then followed.
      ASSERT_GE(r->result.timings.size(), 2u);
      EXPECT_EQ(r->result.timings[0].stage, "preprocess");
      EXPECT_EQ(r->result.timings[1].stage, "track");
    }
  }
  // Another layout: the tracks no longer fit, the frame is detected afresh.
  const RenderedFrame moved = Scene(77);
  auto r = tracker.Step(pipeline, moved.frame, req);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->full_detection);
  EXPECT_GT(r->lost, 0);
  const FrameMatch m = MatchFrame(r->result.detections, moved.gt, pm);
  EXPECT_GE(m.tp, static_cast<int>(moved.gt.size()) - 1);
}

// An object put down in view of a tracking stream: the frames before it are tracked, the
// frame it appears on runs a full detection though every track still fits (a new region), the
// new object gets a new track id and the others keep theirs. Without the trigger the same
// frame is tracked and the object waits for the next scheduled detection.
// A tracked frame ends as the pipeline's own runs do: its label image uses the pipeline's
// label_tolerance_m (here 3 cm, not the 1 cm the tracker once hard-coded).
TEST_F(PipelineTest, TrackedFramesAreLabelledWithThePipelinesTolerance) {
  const fs::path copy = *root_ / "wide_labels";
  fs::remove_all(copy);
  fs::copy((*bundle_)->dir(), copy, fs::copy_options::recursive);
  {
    std::ifstream in(copy / "manifest.json");
    nlohmann::json m = nlohmann::json::parse(in);
    m["pipelines"]["baseline"]["label_tolerance_m"] = 0.03;
    std::ofstream(copy / "manifest.json") << m.dump(2);
  }
  auto wide = LoadBundle(copy.string());
  ASSERT_TRUE(wide.ok()) << wide.status();
  const Pipeline pipeline(*wide);
  ASSERT_DOUBLE_EQ(pipeline.Find("")->stages().tail.label_tolerance_m, 0.03);
  Tracker tracker(EveryFourthFrame(false));
  PipelineRequest req = OnTwoThreads();
  req.want_labels = true;
  const std::vector<RenderedFrame> video = Video(*objects_, 41, 6);  // the test above's
  ASSERT_TRUE(tracker.Step(pipeline, video[0].frame, req).ok());
  auto r = tracker.Step(pipeline, video[1].frame, req);
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_FALSE(r->full_detection);
  ASSERT_FALSE(r->result.detections.empty());
  const Frame& f = video[1].frame;
  auto at = [&](double tol) {
    auto l = LabelsFromDetections(**wide, r->result.detections, f.intrinsics, f.depth, tol);
    EXPECT_TRUE(l.ok()) << l.status();
    return l.ok() ? *l : LabelImage();
  };
  const LabelImage wide_labels = at(0.03), narrow = at(0.01);
  auto labelled = [](const LabelImage& l) {
    return std::count_if(l.data.begin(), l.data.end(), [](int32_t v) { return v != 0; });
  };
  ASSERT_GT(labelled(wide_labels), labelled(narrow));  // the tolerance is visible in the labels
  EXPECT_EQ(r->result.labels.data, wide_labels.data);
  fs::remove_all(copy);
}

// A tracked frame is prepared as the pipeline prepares its own (the stage driver's
// preprocessing): the request's workspace holds for it too. The second frame's workspace
// leaves out the object seen furthest right in the first; the tracker, which once followed
// every track over the whole depth image, loses that track there and detects afresh, so no
// answer lies outside the workspace.
TEST_F(PipelineTest, TrackedFramesArePreparedLikeThePipelinesOwn) {
  const Pipeline pipeline(*bundle_);
  Tracker tracker(EveryFourthFrame(false));
  PipelineRequest req = OnTwoThreads();
  const std::vector<RenderedFrame> video = Video(*objects_, 41, 6);
  auto first = tracker.Step(pipeline, video[0].frame, req);
  ASSERT_TRUE(first.ok()) << first.status();
  const std::vector<Detection>& seen = first->result.detections;
  ASSERT_GE(seen.size(), 2u);
  std::vector<double> xs;
  for (const Detection& d : seen) xs.push_back(d.pose.translation().x());
  std::sort(xs.begin(), xs.end());
  ASSERT_GT(xs.back() - xs[xs.size() - 2], 0.04);  // the right-most object stands apart
  const float cut = static_cast<float>((xs.back() + xs[xs.size() - 2]) / 2);
  // Without the workspace the second frame is tracked and keeps the right-most object.
  Tracker control(EveryFourthFrame(false));
  ASSERT_TRUE(control.Step(pipeline, video[0].frame, req).ok());
  auto tracked = control.Step(pipeline, video[1].frame, req);
  ASSERT_TRUE(tracked.ok()) << tracked.status();
  ASSERT_FALSE(tracked->full_detection);
  auto right = [cut](const std::vector<Detection>& ds) {
    return std::count_if(ds.begin(), ds.end(),
                         [cut](const Detection& d) { return d.pose.translation().x() > cut; });
  };
  ASSERT_EQ(right(tracked->result.detections), 1);
  Box3 left;
  left.min = Eigen::Vector3f::Constant(-10.f);
  left.max = Eigen::Vector3f(cut, 10.f, 10.f);
  req.workspace = left;
  auto r = tracker.Step(pipeline, video[1].frame, req);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(right(r->result.detections), 0);
  EXPECT_TRUE(r->full_detection);
  EXPECT_GE(r->lost, 1);
}

TEST_F(PipelineTest, TrackingDetectsAfreshWhenANewObjectAppears) {
  const Pipeline pipeline(*bundle_);
  std::map<int, std::vector<Vec3f>> pm;
  for (const auto& o : (*bundle_)->objects()) pm[o.id] = o.surface.points;
  // The generator spreads its elevation and distance drift over the whole sequence, so a
  // 5-frame scene moves the camera centimetres per frame; 60 frames of which the first 5
  // are rendered move it as a hand-held camera does (~1 degree per frame).
  const SceneGeneratorOptions so = VideoOptions(41, 60);
  auto spec = GenerateScene(*objects_, so);
  ASSERT_TRUE(spec.ok());
  // The placed object most visible at frame 3 is put down between frames 2 and 3.
  auto at3 = RenderSceneFrame(*objects_, *spec, 3, so);
  ASSERT_TRUE(at3.ok());
  size_t most = 0, most_px = 0;
  for (size_t k = 0; k < at3->gt.size(); ++k) {
    const size_t px =
        std::count(at3->mask_visib[k].data.begin(), at3->mask_visib[k].data.end(), 255);
    if (px > most_px) most = k, most_px = px;
  }
  ASSERT_GT(most_px, 4000u);
  SceneSpec before = *spec;
  const Eigen::Isometry3d world_to_cam = spec->camera_to_world[3].inverse();
  const size_t removed = before.objects.size();
  for (size_t p = 0; p < before.objects.size(); ++p) {
    const Eigen::Isometry3d pose = world_to_cam * before.objects[p].object_to_world;
    if (before.objects[p].object_id == at3->gt[most].object_id &&
        (pose.translation() - at3->gt[most].pose.translation()).norm() < 1e-6) {
      before.objects.erase(before.objects.begin() + static_cast<long>(p));
      break;
    }
  }
  ASSERT_EQ(before.objects.size(), removed - 1);
  const int appeared = at3->gt[most].object_id;
  for (int trigger : {1500, 0}) {
    TrackingOptions to;
    to.full_every = 10;
    to.new_region_pixels = trigger;
    Tracker tracker(to);
    PipelineRequest req;
    req.threads = 2;
    std::set<uint64_t> ids;
    for (int i = 0; i < 5; ++i) {
      auto f = RenderSceneFrame(*objects_, i < 3 ? before : *spec, i, so);
      ASSERT_TRUE(f.ok());
      auto r = tracker.Step(pipeline, f->frame, req);
      ASSERT_TRUE(r.ok()) << r.status();
      EXPECT_EQ(r->lost, 0) << "frame " << i;
      const bool expect_full = i == 0 || (i == 3 && trigger > 0);
      EXPECT_EQ(r->full_detection, expect_full) << "frame " << i << ", trigger " << trigger;
      EXPECT_EQ(r->new_region, i == 3 && trigger > 0) << "frame " << i << ", trigger " << trigger;
      const FrameMatch m = MatchFrame(r->result.detections, f->gt, pm);
      EXPECT_EQ(m.tp, static_cast<int>(r->result.detections.size()))
          << "frame " << i << ": a wrong detection";
      int of_appeared = 0;
      for (const Detection& d : r->result.detections) {
        if (i == 0) ids.insert(d.track_id);
        if (i >= 3 && d.object_id == appeared && !ids.count(d.track_id)) ++of_appeared;
        if (i < 3 || d.object_id != appeared) {
          EXPECT_TRUE(ids.count(d.track_id))
              << "frame " << i << ": track " << d.track_id << " is new";
        }
      }
      if (trigger == 0) {
        EXPECT_EQ(r->unexplained_pixels, 0);  // not counted when off
      }
      if (i >= 3) {
        EXPECT_EQ(of_appeared, trigger > 0 ? 1 : 0) << "frame " << i << ", trigger " << trigger;
      }
    }
  }
}

TEST_F(PipelineTest, TrackingRejectsBadOptionsAndBadFramesKeepTheTracks) {
  const Pipeline pipeline(*bundle_);
  TrackingOptions bad;
  bad.new_region_pixels = -1;
  EXPECT_EQ(bad.Validate().code(), absl::StatusCode::kInvalidArgument);
  bad = TrackingOptions{};
  bad.region_stride = 0;
  EXPECT_EQ(bad.Validate().code(), absl::StatusCode::kInvalidArgument);
  bad = TrackingOptions{};
  bad.full_every = 0;
  Tracker broken(bad);
  const RenderedFrame f = Scene(21);
  PipelineRequest req;
  EXPECT_EQ(broken.Step(pipeline, f.frame, req).status().code(),
            absl::StatusCode::kInvalidArgument);

  Tracker tracker;
  ASSERT_TRUE(tracker.Step(pipeline, f.frame, req).ok());
  const size_t tracks = tracker.tracks().size();
  ASSERT_GT(tracks, 0u);
  Frame nan = f.frame;
  nan.intrinsics.fx = std::nan("");
  EXPECT_EQ(tracker.Step(pipeline, nan, req).status().code(), absl::StatusCode::kInvalidArgument);
  Frame empty = f.frame;
  empty.depth = DepthImage();
  EXPECT_EQ(tracker.Step(pipeline, empty, req).status().code(), absl::StatusCode::kInvalidArgument);
  PipelineRequest unknown = req;  // a tracked frame checks the request as a full one does
  unknown.object_ids = {42};
  const absl::Status s = tracker.Step(pipeline, f.frame, unknown).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("unknown object id 42"), std::string::npos) << s;
  EXPECT_EQ(tracker.tracks().size(), tracks);
  auto next = tracker.Step(pipeline, f.frame, req);
  ASSERT_TRUE(next.ok()) << next.status();
  EXPECT_FALSE(next->full_detection);  // the same frame again: every track still fits
  EXPECT_EQ(next->result.detections.size(), tracks);
}

}  // namespace
}  // namespace scenepose

namespace scenepose {
namespace {

// Multi-view fusion (issue 28). The scene's frames carry the camera's pose in the world.
class FusionTest : public PipelineTest {
 protected:
  struct Sequence {
    SceneSpec spec;
    std::vector<RenderedFrame> frames;
  };
  static Sequence Sweep(uint64_t seed, int frames) {
    SceneGeneratorOptions so;
    so.seed = seed;
    so.frames = frames;
    so.sensor.depth_noise_at_1m = 0.0015;
    Sequence s;
    auto spec = GenerateScene(*objects_, so);
    EXPECT_TRUE(spec.ok());
    s.spec = *spec;
    for (int i = 0; i < frames; ++i) {
      auto f = RenderSceneFrame(*objects_, s.spec, i, so);
      EXPECT_TRUE(f.ok());
      s.frames.push_back(*std::move(f));
    }
    return s;
  }
  /// A frame's result holding one detection of `object_id` at object-to-world `pose`.
  static PipelineResult Proposing(const RenderedFrame& f,
                                  int object_id,
                                  const Eigen::Isometry3d& pose,
                                  double p) {
    PipelineResult r;
    Detection d;
    d.object_id = object_id;
    d.pose = f.frame.camera_to_world->inverse() * pose;
    d.score = p;
    r.detections.push_back(d);
    return r;
  }
  static double Diameter(int object_id) {
    return (*bundle_)->verification_objects().at(object_id)->diameter_m;
  }
};

// The pipeline on every frame of a sweep, fused: each detection's pose_in_world is the camera's
// pose times its pose; the fused instances more likely right than wrong are correct in the
// world frame, most are supported by more than one view, and no placed object is missed by
// more than one instance.
TEST_F(FusionTest, FusingASweepFindsThePlacedObjectsInTheWorld) {
  const Pipeline pipeline(*bundle_);
  const Sequence s = Sweep(61, 3);
  std::map<int, std::vector<Vec3f>> pm;
  for (const auto& o : (*bundle_)->objects()) pm[o.id] = o.surface.points;
  std::vector<GtInstance> world;
  for (const PlacedObject& p : s.spec.objects)
    world.push_back({p.object_id, p.object_to_world, 1.0});
  SceneFusion fusion;
  PipelineRequest req;
  req.threads = 2;
  req.keep_candidates = true;
  for (const RenderedFrame& f : s.frames) {
    ASSERT_TRUE(f.frame.camera_to_world.has_value());
    auto r = pipeline.Run(f.frame, req);
    ASSERT_TRUE(r.ok()) << r.status();
    for (const Detection& d : r->detections) {
      ASSERT_TRUE(d.pose_in_world.has_value());
      EXPECT_TRUE(d.pose_in_world->isApprox(*f.frame.camera_to_world * d.pose, 1e-9));
    }
    auto st = fusion.Step(pipeline.bundle(), f.frame, *r);
    ASSERT_TRUE(st.ok()) << st.status();
  }
  EXPECT_EQ(fusion.views(), 3);
  std::vector<Detection> likely;
  int multi = 0;
  for (const SceneInstance& i : fusion.instances()) {
    if (i.probability < 0.5) continue;
    Detection d;
    d.object_id = i.object_id;
    d.pose = i.pose_in_world;
    d.score = i.probability;
    likely.push_back(d);
    multi += i.views.size() > 1;
    EXPECT_GT(i.id, 0u);
  }
  const FrameMatch m = MatchFrame(likely, world, pm);
  EXPECT_EQ(m.tp, static_cast<int>(likely.size())) << "a fused instance is wrong";
  EXPECT_GE(m.tp, static_cast<int>(world.size()) - 1);
  EXPECT_GE(multi, m.tp - 1);
}

// Joint refinement: a candidate 6 mm off the truth in each of two views ends within 2 mm of it;
// without refinement it keeps its error. Probabilities of the views combine (0.8 and 0.8 on a
// prior of 0.5 without a calibration: 0.94).
TEST_F(FusionTest, TwoViewsRefineAnInstanceAndCombineTheirProbabilities) {
  const Sequence s = Sweep(62, 2);
  const PlacedObject& truth = s.spec.objects.front();
  Eigen::Isometry3d off = truth.object_to_world;
  off.translation() += Eigen::Vector3d(0.006, 0.0, 0.0);
  for (int iterations : {5, 0}) {
    FusionOptions o;
    o.calibration.reset();
    o.refine_iterations = iterations;
    SceneFusion fusion(o);
    for (const RenderedFrame& f : s.frames) {
      auto st = fusion.Step(**bundle_, f.frame, Proposing(f, truth.object_id, off, 0.8));
      ASSERT_TRUE(st.ok()) << st.status();
    }
    ASSERT_EQ(fusion.instances().size(), 1u);
    const SceneInstance& i = fusion.instances().front();
    EXPECT_EQ(i.views, (std::vector<int>{0, 1}));
    EXPECT_NEAR(i.probability, 0.8 * 0.8 / (0.8 * 0.8 + 0.2 * 0.2), 1e-9);
    const double err = (i.pose_in_world.translation() - truth.object_to_world.translation()).norm();
    if (iterations > 0) {
      EXPECT_LT(err, 0.002) << "refined";
    } else {
      EXPECT_NEAR(err, 0.006, 1e-6) << "not refined";
    }
  }
}

// Free space: an instance floating between the camera and the table is seen through (the
// table is measured behind it) and removed by the view that proposes it; one beneath the
// table top is occluded, not free, and stays.
TEST_F(FusionTest, AViewShowingFreeSpaceRemovesAnInstanceAndOcclusionDoesNot) {
  const Sequence s = Sweep(63, 1);
  const RenderedFrame& f = s.frames.front();
  const PlacedObject& truth = s.spec.objects.front();
  const Eigen::Vector3d cam = f.frame.camera_to_world->translation();
  Eigen::Isometry3d floating = truth.object_to_world;
  floating.translation() +=
      0.5 * (cam - truth.object_to_world.translation());  // half-way to the camera
  SceneFusion fusion;
  auto st = fusion.Step(**bundle_, f.frame, Proposing(f, truth.object_id, floating, 0.9));
  ASSERT_TRUE(st.ok()) << st.status();
  EXPECT_EQ(st->removed_free_space, 1);
  EXPECT_TRUE(fusion.instances().empty());
  Eigen::Isometry3d below = truth.object_to_world;
  below.translation().z() -= 0.1 + Diameter(truth.object_id);
  SceneFusion occluded;
  st = occluded.Step(**bundle_, f.frame, Proposing(f, truth.object_id, below, 0.9));
  ASSERT_TRUE(st.ok()) << st.status();
  EXPECT_EQ(st->removed_free_space, 0);
  ASSERT_EQ(occluded.instances().size(), 1u);
  EXPECT_EQ(occluded.instances().front().free_space_share, 0.0);
}

// Bad input and the caps: no camera pose or bad options are INVALID_ARGUMENT; a frame beyond
// max_views or max_instances is RESOURCE_EXHAUSTED and leaves the scene as it was; Reset
// starts over and ids keep increasing.
TEST_F(FusionTest, CapsAndBadFramesHaveClearStatusesAndResetStartsOver) {
  const Sequence s = Sweep(64, 2);
  const PlacedObject& a = s.spec.objects[0];
  const PlacedObject& b = s.spec.objects[1];
  Frame no_pose = s.frames[0].frame;
  no_pose.camera_to_world.reset();
  SceneFusion fusion;
  EXPECT_EQ(fusion.Step(**bundle_, no_pose, PipelineResult{}).status().code(),
            absl::StatusCode::kInvalidArgument);
  FusionOptions bad;
  bad.associate_m = 0.0;
  EXPECT_EQ(SceneFusion(bad).Step(**bundle_, s.frames[0].frame, PipelineResult{}).status().code(),
            absl::StatusCode::kInvalidArgument);
  PipelineResult unknown = Proposing(s.frames[0], 999, a.object_to_world, 0.9);
  EXPECT_EQ(fusion.Step(**bundle_, s.frames[0].frame, unknown).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(fusion.views(), 0);

  FusionOptions capped;
  capped.max_views = 1;
  capped.max_instances = 1;
  SceneFusion small(capped);
  PipelineResult two = Proposing(s.frames[0], a.object_id, a.object_to_world, 0.9);
  two.detections.push_back(
      Proposing(s.frames[0], b.object_id, b.object_to_world, 0.9).detections[0]);
  auto st = small.Step(**bundle_, s.frames[0].frame, two);
  EXPECT_EQ(st.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(std::string(st.status().message()).find("max_instances"), std::string::npos)
      << st.status();
  EXPECT_EQ(small.views(), 0);
  EXPECT_TRUE(small.instances().empty());
  ASSERT_TRUE(small
                  .Step(**bundle_, s.frames[0].frame,
                        Proposing(s.frames[0], a.object_id, a.object_to_world, 0.9))
                  .ok());
  ASSERT_EQ(small.instances().size(), 1u);
  const uint64_t first = small.instances().front().id;
  st = small.Step(**bundle_, s.frames[1].frame,
                  Proposing(s.frames[1], a.object_id, a.object_to_world, 0.9));
  EXPECT_EQ(st.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(std::string(st.status().message()).find("max_views"), std::string::npos) << st.status();
  EXPECT_EQ(small.views(), 1);
  EXPECT_EQ(small.instances().front().views, std::vector<int>{0});
  small.Reset();
  EXPECT_EQ(small.views(), 0);
  EXPECT_TRUE(small.instances().empty());
  ASSERT_TRUE(small
                  .Step(**bundle_, s.frames[1].frame,
                        Proposing(s.frames[1], a.object_id, a.object_to_world, 0.9))
                  .ok());
  ASSERT_EQ(small.instances().size(), 1u);
  EXPECT_GT(small.instances().front().id, first);
}

// A kinematic error: the second view reports its camera 8 mm and 1 degree off. Its depth,
// aligned to the two instances of the first view, corrects it: the cameras' relative pose is
// the true one within 2.5 mm (from 7.8) and 0.2 degrees, and each placed object stays one
// instance.
TEST_F(FusionTest, AViewsCameraPoseIsCorrectedOnTheScene) {
  const Sequence s = Sweep(65, 2);
  ASSERT_GE(s.spec.objects.size(), 2u);
  Eigen::Isometry3d wrong = s.spec.camera_to_world[1];
  wrong.translation() += Eigen::Vector3d(0.006, -0.005, 0.0);
  wrong.linear() =
      Eigen::AngleAxisd(M_PI / 180.0, Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix() *
      wrong.linear();
  SceneFusion fusion;
  for (int v = 0; v < 2; ++v) {
    RenderedFrame f = s.frames[v];
    PipelineResult r;
    for (const PlacedObject& p :
         s.spec.objects) {  // what a detector sees: poses in the true camera
      PipelineResult one = Proposing(f, p.object_id, p.object_to_world, 0.95);
      r.detections.push_back(one.detections[0]);
    }
    if (v == 1) f.frame.camera_to_world = wrong;
    auto st = fusion.Step(**bundle_, f.frame, r);
    ASSERT_TRUE(st.ok()) << st.status();
    if (v == 1) {
      EXPECT_TRUE(st->camera_corrected);
    }
  }
  const Eigen::Isometry3d truth = s.spec.camera_to_world[0].inverse() * s.spec.camera_to_world[1];
  const Eigen::Isometry3d got = fusion.camera_to_world(0).inverse() * fusion.camera_to_world(1);
  const Eigen::Isometry3d reported = s.spec.camera_to_world[0].inverse() * wrong;
  EXPECT_GT((reported.translation() - truth.translation()).norm(), 0.005);
  EXPECT_LT((got.translation() - truth.translation()).norm(), 0.0025);
  EXPECT_LT(Eigen::AngleAxisd((got.inverse() * truth).rotation()).angle() * 180.0 / M_PI, 0.2);
  std::map<int, int> per_object, placed;
  for (const SceneInstance& i : fusion.instances()) ++per_object[i.object_id];
  for (const PlacedObject& p : s.spec.objects) ++placed[p.object_id];
  EXPECT_EQ(per_object, placed);
}

}  // namespace
}  // namespace scenepose
