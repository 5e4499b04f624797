// The plain point-pair-feature recognisers of the Debian libraries, on the same frames as
// ours: OpenCV 4.6's cv::ppf_match_3d::PPF3DDetector (Drost CVPR'10, with OpenCV's ICP) and
// PCL 1.13's pcl::PPFRegistration. A comparison, not a pipeline: every object of a BOP frame
// (or its targets) is searched alone in the scene scenepose's preprocessing leaves (support
// plane removed), with the bundle's surface samples as the model and the scene normals
// scenepose's ppf recogniser uses (a plane fit over 12 mm of the depth image), and each of its
// top N poses is scored with the seeds' criterion: "candidates" = ground truth some pose is
// correct for, "top 1" = the best-voted pose is correct.
//
//   scenepose-ppf-peers --dataset DIR [--split test] --models BUNDLE [--targets] --peer opencv|pcl
//                       [--top 5] [--icp]
//
// Parameters are the libraries' documented defaults with Drost's values: sampling and distance
// step 0.05 of the diameter, 30 angles, every 5th scene point a reference.
#include <pcl/features/ppf.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/ppf_registration.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/surface_matching.hpp>
#include <opencv2/surface_matching/ppf_helpers.hpp>
#include <set>
#include <string>
#include <vector>

#include "eval/pose_metric.h"
#include "geometry/depth_normals.h"
#include "io/bop_dataset.h"
#include "pipeline/preprocess.h"
#include "pipelines/registry.h"
#include "registration/ppf_model.h"

namespace {

using namespace scenepose;

/// Points with normals as OpenCV's N x 6 float matrix.
cv::Mat ToCv(const OrientedPoints& p) {
  cv::Mat m(static_cast<int>(p.size()), 6, CV_32F);
  for (int i = 0; i < m.rows; ++i) {
    for (int k = 0; k < 3; ++k) {
      m.at<float>(i, k) = p.points[i][k];
      m.at<float>(i, 3 + k) = p.normals[i][k];
    }
  }
  return m;
}

pcl::PointCloud<pcl::PointNormal>::Ptr ToPcl(const OrientedPoints& p) {
  pcl::PointCloud<pcl::PointNormal>::Ptr c(new pcl::PointCloud<pcl::PointNormal>);
  for (size_t i = 0; i < p.size(); ++i) {
    pcl::PointNormal q;
    q.x = p.points[i].x(), q.y = p.points[i].y(), q.z = p.points[i].z();
    q.normal_x = p.normals[i].x(), q.normal_y = p.normals[i].y(), q.normal_z = p.normals[i].z();
    c->push_back(q);
  }
  return c;
}

/// The top poses of one object in the scene: OpenCV's detector (trained once per object).
std::vector<Eigen::Isometry3d> OpenCvPoses(cv::ppf_match_3d::PPF3DDetector& det,
                                           const cv::Mat& model,
                                           const cv::Mat& scene,
                                           int top,
                                           bool icp) {
  std::vector<cv::ppf_match_3d::Pose3DPtr> results;
  det.match(scene, results, 1.0 / 5.0, 0.05);
  if (static_cast<int>(results.size()) > top) results.resize(top);
  if (icp && !results.empty()) {
    cv::ppf_match_3d::ICP refine(100, 0.005f, 2.5f, 8);
    refine.registerModelToScene(model, scene, results);
  }
  std::vector<Eigen::Isometry3d> out;
  for (const auto& r : results) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 4; ++b) T.matrix()(a, b) = r->pose(a, b);
    out.push_back(T);
  }
  return out;
}

/// PCL's registration gives one pose: the best cluster's.
Eigen::Isometry3d PclPose(const pcl::PointCloud<pcl::PointNormal>::Ptr& model,
                          const pcl::PointCloud<pcl::PointNormal>::Ptr& scene,
                          double diameter) {
  pcl::PointCloud<pcl::PPFSignature>::Ptr features(new pcl::PointCloud<pcl::PPFSignature>);
  pcl::PPFEstimation<pcl::PointNormal, pcl::PointNormal, pcl::PPFSignature> est;
  est.setInputCloud(model);
  est.setInputNormals(model);
  est.compute(*features);
  pcl::PPFHashMapSearch::Ptr hash(new pcl::PPFHashMapSearch(
      12.0f / 180.0f * static_cast<float>(M_PI), static_cast<float>(0.05 * diameter)));
  hash->setInputFeatureCloud(features);
  pcl::PPFRegistration<pcl::PointNormal, pcl::PointNormal> reg;
  reg.setSceneReferencePointSamplingRate(5);
  reg.setPositionClusteringThreshold(static_cast<float>(0.1 * diameter));
  reg.setRotationClusteringThreshold(12.0f / 180.0f * static_cast<float>(M_PI));
  reg.setSearchMethod(hash);
  reg.setInputSource(model);
  reg.setInputTarget(scene);
  pcl::PointCloud<pcl::PointNormal> aligned;
  reg.align(aligned);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.matrix() = reg.getFinalTransformation().cast<double>();
  return T;
}

// scenepose-ppf-peers' flags.
struct PeerFlags {
  std::string dataset_dir, split, models_dir, peer = "opencv", targets_path;
  bool use_targets = false, icp = false;
  int top = 5;
};

// Declares every flag of scenepose-ppf-peers.
void AddPeerFlags(CLI::App& app, PeerFlags* f) {
  app.add_option("--dataset", f->dataset_dir, "BOP root")->required();
  app.add_option("--split", f->split, "split (default: test, or the only one)");
  app.add_option("--models", f->models_dir,
                 "a scenepose bundle of the dataset's objects (its surfaces are the models)")
      ->required();
  app.add_option("--peer", f->peer, "opencv | pcl")
      ->check(CLI::IsMember({"opencv", "pcl"}))
      ->capture_default_str();
  app.add_option("--top", f->top, "poses kept per object (opencv; pcl gives one)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_flag("--icp", f->icp,
               "opencv: refine the kept poses with OpenCV's ICP (100 iterations, as its sample)");
  app.add_flag("--targets", f->use_targets,
               "only the objects of ROOT/test_targets_bop19.json per image");
}

// What the peer found over all frames.
struct Tally {
  int gt_total = 0, found = 0, top1 = 0, poses_total = 0;
  std::map<int, std::pair<int, int>> per_object;  // id -> (ground truth, found)
  double ms_total = 0;
  int frames = 0;
};

// Scores one object's poses against the frame's ground truth instances of it.
void ScoreObjectPoses(const std::vector<Eigen::Isometry3d>& poses,
                      const std::vector<GtInstance>& gt,
                      int id,
                      const BundleObject& o,
                      Tally* t) {
  t->poses_total += static_cast<int>(poses.size());
  for (const auto& g : gt) {
    if (g.object_id != id) continue;
    ++t->gt_total;
    ++t->per_object[id].first;
    bool any = false;
    for (size_t k = 0; k < poses.size(); ++k) {
      const bool ok = PoseCorrect(poses[k], g.pose, o.surface.points);
      any = any || ok;
      if (k == 0 && ok) ++t->top1;
    }
    t->found += any;
    t->per_object[id].second += any;
  }
}

// Runs the peer on the objects `ids` of one frame and scores its poses; false when a step
// fails.
bool RunFrame(const PeerFlags& fl,
              const ModelBundle& bundle,
              const BopFrame& frame,
              const std::set<int>* target_ids,
              const PpfModelOptions& mo,
              std::map<int, OrientedPoints>* model_points,
              std::map<int, cv::ppf_match_3d::PPF3DDetector*>* detectors,
              Tally* t) {
  auto scene = Preprocess(frame.frame, PreprocessOptions{});
  if (!scene.ok()) return false;
  DepthNormalOptions dn;
  dn.radius_m = 0.012;
  dn.threads = 2;
  auto normals = DepthNormals(frame.frame.depth, frame.frame.intrinsics, scene->explainable, dn);
  if (!normals.ok()) return false;
  const auto t0 = std::chrono::steady_clock::now();
  std::set<int> ids;
  for (const auto& g : frame.gt) ids.insert(g.object_id);
  if (target_ids != nullptr) ids = *target_ids;
  for (int id : ids) {
    const BundleObject* o = bundle.Find(id);
    if (o == nullptr) continue;
    std::vector<Eigen::Isometry3d> poses;
    if (fl.peer == "opencv") {
      poses =
          OpenCvPoses(*(*detectors)[id], ToCv(o->surface), ToCv(normals->points), fl.top, fl.icp);
    } else {
      auto s = SamplePpfPoints(normals->points, mo.sampling_step_fraction * o->diameter_m, mo);
      if (!s.ok()) return false;
      poses = {PclPose(ToPcl((*model_points)[id]), ToPcl(*s), o->diameter_m)};
    }
    ScoreObjectPoses(poses, frame.gt, id, *o, t);
  }
  t->ms_total +=
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  ++t->frames;
  return true;
}

// Prints the totals and the per-object counts.
void PrintSummary(const PeerFlags& fl, const Tally& t) {
  std::printf("%s peer%s on %s: %d frames, %d ground-truth instances\n", fl.peer.c_str(),
              fl.icp ? " + ICP" : "", fl.dataset_dir.c_str(), t.frames, t.gt_total);
  std::printf(
      "candidates (top %d) correct for %d (%.3f), top 1 correct for %d (%.3f); %.1f poses per "
      "frame; %.0f ms "
      "per frame\n",
      fl.peer == "pcl" ? 1 : fl.top, t.found, t.gt_total ? double(t.found) / t.gt_total : 0.0,
      t.top1, t.gt_total ? double(t.top1) / t.gt_total : 0.0,
      t.frames ? double(t.poses_total) / t.frames : 0.0, t.frames ? t.ms_total / t.frames : 0.0);
  for (const auto& [id, c] : t.per_object)
    std::printf("  object %d: %d of %d\n", id, c.second, c.first);
}

}  // namespace

int main(int argc, char** argv) {
  PeerFlags fl;
  CLI::App app{
      "OpenCV's and PCL's point-pair-feature recognisers on a BOP dataset, scored like "
      "scenepose's"};
  AddPeerFlags(app, &fl);
  CLI11_PARSE(app, argc, argv);
  auto bundle = LoadBundle(fl.models_dir);
  auto dataset = BopDataset::Open(fl.dataset_dir, fl.split);
  if (!bundle.ok() || !dataset.ok()) {
    std::fprintf(stderr, "%s\n",
                 (!bundle.ok() ? bundle.status() : dataset.status()).ToString().c_str());
    return 1;
  }
  std::map<std::pair<int, int>, std::set<int>> targets;
  if (fl.use_targets) {
    auto t = ReadBopTargets(fl.dataset_dir + "/test_targets_bop19.json");
    if (!t.ok()) {
      std::fprintf(stderr, "%s\n", t.status().ToString().c_str());
      return 1;
    }
    for (const auto& e : *t) targets[{e.scene_id, e.im_id}].insert(e.obj_id);
  }
  // Models: the bundle's surface, sampled as ours (Vidal's two passes at 0.05 x diameter), so
  // the peers get the same points.
  std::map<int, OrientedPoints> model_points;
  std::map<int, cv::ppf_match_3d::PPF3DDetector*> detectors;
  PpfModelOptions mo;
  for (const auto& o : (*bundle)->objects()) {
    auto s = SamplePpfPoints(o.surface, mo.sampling_step_fraction * o.diameter_m, mo);
    if (!s.ok()) return 1;
    model_points[o.id] = *s;
    if (fl.peer == "opencv") {
      auto* d = new cv::ppf_match_3d::PPF3DDetector(0.05, 0.05, 30);
      d->trainModel(ToCv(o.surface));
      detectors[o.id] = d;
    }
  }
  Tally tally;
  for (const auto& ref : dataset->frames()) {
    if (fl.use_targets && !targets.count({ref.scene_id, ref.im_id})) continue;
    auto f = dataset->Read(ref);
    if (!f.ok()) return 1;
    const std::set<int>* target_ids =
        fl.use_targets ? &targets[{ref.scene_id, ref.im_id}] : nullptr;
    if (!RunFrame(fl, **bundle, *f, target_ids, mo, &model_points, &detectors, &tally)) return 1;
  }
  PrintSummary(fl, tally);
  for (auto& [id, d] : detectors) delete d;
  return 0;
}
