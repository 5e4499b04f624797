// A fifth pipeline, `toy` (toy_pipeline.h), added the way docs/architecture.md says a new
// pipeline is added: its own folder (here outside lib/) and one line in a copy of
// lib/pipelines/registry.cc (tests/CMakeLists.txt writes the copy). Nothing else in the build
// names it, yet the registry, the trainer's flags, the bundle loader, Pipeline::Check, the
// stage driver, the server's vocabulary and the client's checks all take it.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "pipelines/registry.h"
#include "scenepose/v1/perception.grpc.pb.h"
#include "scenepose_client.h"
#include "server_runner.h"
#include "server_test_support.h"
#include "test_support.h"
#include "toy_pipeline.h"
#include "workflow/train_flags.h"
#include "workflow/trainer.h"

namespace scenepose {
namespace {
namespace fs = std::filesystem;

TEST(ToyRegistryTest, TheRegistryCopyListsTheToyAfterTheBuiltInPipelines) {
  std::vector<std::string> names;
  for (const PipelineKind* k : RegisteredPipelines()) names.push_back(k->name());
  EXPECT_EQ(names,
            (std::vector<std::string>{"baseline", "midlevel", "textured", "hierarchical", "toy"}));
  EXPECT_EQ(FindPipelineKind("toy"), ToyKind());
  EXPECT_NE(RegisteredPipelineNames().find("toy"), std::string::npos);
  EXPECT_NE(RegisteredRegistrations().find("toy: CENTROID | MEDIAN"), std::string::npos)
      << RegisteredRegistrations();
}

TEST(ToyRegistryTest, TrainFlagsGoToTheToyWhenItIsTrained) {
  auto table = TrainFlagsOf(RegisteredPipelines());
  ASSERT_TRUE(table.ok()) << table.status();
  const auto find = [&](const std::string& flag) -> const TrainFlagEntry* {
    for (const TrainFlagEntry& e : *table)
      if (e.flag == flag) return &e;
    return nullptr;
  };
  ASSERT_NE(find("--toy-depth-offset"), nullptr);
  ASSERT_NE(find("--toy-median"), nullptr);
  EXPECT_TRUE(find("--toy-median")->is_switch);
  EXPECT_EQ(find("--toy-depth-offset")->help, "toy: moves every pose along z, m");
  // textured's switch is declared the same way (it was a special case of scenepose-train).
  ASSERT_NE(find("--ransac-full-budget"), nullptr);
  EXPECT_TRUE(find("--ransac-full-budget")->is_switch);

  TrainOptions o;
  o.pipeline = "toy";
  o.also = {"baseline"};
  ASSERT_TRUE(ApplyTrainFlags(*table, {{"--toy-depth-offset", "0.25"}, {"--toy-median", ""}},
                              {"baseline.model_library.pair_width_fraction=0.5"}, &o)
                  .ok());
  ASSERT_EQ(o.settings.count("toy"), 1u);
  EXPECT_EQ(nlohmann::json::parse(o.settings.at("toy")),
            nlohmann::json::parse(R"({"depth_offset_m": 0.25, "default_registration": "MEDIAN"})"));
  EXPECT_EQ(nlohmann::json::parse(o.settings.at("baseline")),
            nlohmann::json::parse(R"({"model_library": {"pair_width_fraction": 0.5}})"));

  TrainOptions b;  // baseline only: the toy's flag has nowhere to go
  b.also = {};
  const absl::Status refused = ApplyTrainFlags(*table, {{"--toy-depth-offset", "1"}}, {}, &b);
  EXPECT_EQ(refused.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(refused.message(), "--toy-depth-offset is a setting of toy, not of pipeline baseline");
  EXPECT_EQ(ApplyTrainFlags(*table, {{"--nope", "1"}}, {}, &b).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ApplyTrainFlags(*table, {}, {"toy=1"}, &b).code(), absl::StatusCode::kInvalidArgument);
}

// One trained toy bundle of the demo objects, and a frame of the node alone.
class ToyPipelineTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(testing::FreshTempDir("toy"));
    objects_ = new std::vector<SynthObject>(
        testing::WriteProceduralModels("demo", (*root_ / "models").string()));
    TrainOptions o;
    o.pipeline = "toy";
    o.also = {};
    o.objects_dir = (*root_ / "models").string();
    o.out_dir = (*root_ / "bundle").string();
    o.calibrate = false;
    o.settings["toy"] = R"({"label_tolerance_m": 0.1})";
    bundle_ = new std::shared_ptr<const ModelBundle>(testing::TrainAndLoad(o));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
    delete objects_;
    delete bundle_;
  }
  void SetUp() override { ASSERT_NE(*bundle_, nullptr); }

  static const SynthObject& Node() {
    for (const SynthObject& o : *objects_)
      if (o.name == "node") return o;
    throw std::logic_error("the demo set has no node");
  }
  static Eigen::Isometry3d Truth() {
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.translation() = Eigen::Vector3d(0.03, -0.02, 0.7);
    return pose;
  }
  static PipelineRequest Request() {
    PipelineRequest r;
    r.object_ids = {Node().id};
    r.verification = VerificationMode::kNone;
    r.want_labels = true;
    return r;
  }

  static fs::path* root_;
  static std::vector<SynthObject>* objects_;
  static std::shared_ptr<const ModelBundle>* bundle_;
};
fs::path* ToyPipelineTest::root_ = nullptr;
std::vector<SynthObject>* ToyPipelineTest::objects_ = nullptr;
std::shared_ptr<const ModelBundle>* ToyPipelineTest::bundle_ = nullptr;

TEST_F(ToyPipelineTest, TheTrainerWroteAndTheLoaderReadItsArtefacts) {
  const ModelBundle& b = **bundle_;
  EXPECT_EQ(b.default_pipeline(), "toy");
  EXPECT_EQ(b.pipelines(), std::vector<std::string>{"toy"});
  EXPECT_TRUE(fs::exists(*root_ / "bundle" / "toy" / "centroids.json"));
  const auto* loaded = dynamic_cast<const LoadedPipeline*>(b.artefacts("toy"));
  ASSERT_NE(loaded, nullptr);
  EXPECT_EQ(&loaded->kind(), ToyKind());
  EXPECT_DOUBLE_EQ(loaded->stages().tail.label_tolerance_m, 0.1);  // its settings, as trained
}

TEST_F(ToyPipelineTest, CheckRefusesWhatItsKindDoesNotDeclare) {
  const Pipeline p(*bundle_);
  PipelineRequest r = Request();
  r.registration = "MEDIAN";
  EXPECT_TRUE(p.Check(r).ok());
  r.registration = "GO";
  const absl::Status go = p.Check(r).status();
  EXPECT_EQ(go.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(go.message().find("CENTROID, MEDIAN"), std::string::npos) << go;
  r.registration = "";
  r.segmentation = SegmentationChoice::kPredicted;
  EXPECT_EQ(p.Check(r).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(ToyPipelineTest, TheDriverPreparesRecognisesAndLabelsForIt) {
  const Pipeline p(*bundle_);
  const Frame frame = testing::RenderAlone(Node(), Truth());
  const double radius = (*bundle_)->Find(Node().id)->diameter_m / 2;
  for (const std::string reg : {"CENTROID", "MEDIAN"}) {
    PipelineRequest r = Request();
    r.registration = reg;
    auto res = p.Run(frame, r);
    ASSERT_TRUE(res.ok()) << res.status();
    EXPECT_EQ(res->pipeline, "toy");
    EXPECT_EQ(res->registration, reg);
    EXPECT_EQ(res->recognizer, "toy");
    ASSERT_EQ(res->detections.size(), 1u);
    const Detection& d = res->detections[0];
    EXPECT_EQ(d.object_name, "node");
    // The visible surface's centre lies in front of the object's: off by less than its radius.
    EXPECT_LT((d.pose.translation() - Truth().translation()).norm(), radius) << reg;
    EXPECT_GT((d.pose.translation() - Truth().translation()).norm(), 1e-4) << reg;
    // Labels: the tail renders the detection with the toy's tolerance (0.1 m, trained: its
    // unrotated pose is centimetres off, so the default 0.01 m would label nothing).
    ASSERT_EQ(res->labels.size(), frame.depth.size());
    int labelled = 0;
    for (uint16_t v : res->labels.data) labelled += v == Node().id;
    EXPECT_GT(labelled, 100) << reg;
  }
  // The driver's preprocessing honours the request's workspace: nothing left, nothing found.
  PipelineRequest away = Request();
  away.workspace = Box3{Eigen::Vector3f(1, 1, 1), Eigen::Vector3f(2, 2, 2)};
  auto none = p.Run(frame, away);
  ASSERT_TRUE(none.ok()) << none.status();
  EXPECT_TRUE(none->detections.empty());
}

TEST_F(ToyPipelineTest, TheServerListsItsVocabularyAndTheClientChecksIt) {
  ServerRunnerOptions o;
  o.listen = "127.0.0.1:0";
  auto server = ServerRunner::Start(o);
  ASSERT_TRUE(server.ok()) << server.status();
  ASSERT_TRUE((*server)->LoadBundle((*root_ / "bundle").string(), {}).ok());
  auto stub = v1::Perception::NewStub(grpc::CreateChannel(
      "127.0.0.1:" + std::to_string((*server)->port()), grpc::InsecureChannelCredentials()));
  v1::ServerInfo info;
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub->GetServerInfo(&ctx, v1::GetServerInfoRequest(), &info).ok());
  }
  ASSERT_EQ(info.pipeline_vocabulary_size(), 1);
  EXPECT_EQ(info.pipeline_vocabulary(0).name(), "toy");
  EXPECT_EQ(std::vector<std::string>(info.pipeline_vocabulary(0).registrations().begin(),
                                     info.pipeline_vocabulary(0).registrations().end()),
            (std::vector<std::string>{"CENTROID", "MEDIAN"}));
  EXPECT_EQ(CheckChoices(info, "toy", "MEDIAN", "none", ""), "");
  EXPECT_EQ(CheckChoices(info, "", "GO", "", ""),
            "registration 'GO' is not one of pipeline toy's: CENTROID, MEDIAN");

  v1::EstimateRequest req = testing::RequestFor(testing::RenderAlone(Node(), Truth()), "toy-frame");
  req.add_object_ids(Node().id);
  req.set_registration("MEDIAN");
  req.set_verification("none");
  v1::EstimateResponse resp;
  {
    grpc::ClientContext ctx;
    const grpc::Status st = stub->Estimate(&ctx, req, &resp);
    ASSERT_TRUE(st.ok()) << st.error_message();
  }
  ASSERT_EQ(resp.detections_size(), 1);
  EXPECT_EQ(resp.detections(0).object_id(), Node().id);
  req.set_registration("GB");
  grpc::ClientContext ctx;
  EXPECT_EQ(stub->Estimate(&ctx, req, &resp).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

}  // namespace
}  // namespace scenepose
