// ICRA'16 Table I, UW-RGBD-like: instance recognition of whole object views with the pooled
// CSHOT codes over LAB, SIFT and FPFH domains and their combinations. Each view's object (its
// label mask) is described as the pipeline describes a frame, its feature is Eq. 5 over all its
// supervoxels (one region = the whole object), and one linear SVM per domain set is trained on
// the --train views and scored on the --test views (other viewpoints, other sensor noise), or,
// without --test, UW-RGBD's own protocol on the turntable rings of --train: train on the 30
// and 60 degree rings, test on the 45 degree one (views 0..A-1, A..2A-1, 2A..3A-1 of each
// object for --azimuths A; the random views after them are not used).
//   hierarchical_ablation --models BUNDLE --train VIEWS [--test VIEWS | --azimuths A]
//                         [--solver liblinear|libsvm|both]
// The codebooks and seeds are the bundle's (trained on its own views, without labels).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "core/status_macros.h"
#include "core/timing.h"
#include "io/bop_dataset.h"
#include "pipelines/hierarchical/hierarchical_pipeline.h"
#include "pipelines/registry.h"

using namespace scenepose;

namespace {

struct DomainSet {
  const char* name;
  PoolingDomains domains;
  double paper;  // Table I, instance accuracy on UW-RGBD; < 0: not in the table
};

struct Described {
  int class_id = 0;
  std::vector<SparseFeature> features;  // per domain set
};

/// `keep(im_id)`: whether to use a view (by its index among its object's views).
absl::StatusOr<std::vector<Described>> Describe(const std::string& dir,
                                                const HierarchicalModel& model,
                                                const std::vector<DomainSet>& sets,
                                                int threads,
                                                const std::function<bool(int)>& keep) {
  SP_ASSIGN_OR_RETURN(BopDataset ds, BopDataset::Open(dir, "train"));
  const PoolingLayout layout = model.layout();
  std::vector<Described> out;
  for (const auto& ref : ds.frames()) {
    if (!keep(ref.im_id)) continue;
    SP_ASSIGN_OR_RETURN(BopFrame f, ds.Read(ref));
    if (f.gt.empty() || f.labels.empty()) continue;
    Described d;
    d.class_id = f.gt[0].object_id;
    std::vector<uint8_t> mask(f.labels.size());
    for (size_t p = 0; p < mask.size(); ++p) mask[p] = f.labels.data[p] == d.class_id;
    SP_ASSIGN_OR_RETURN(HierarchicalScene s,
                        DescribeScene(f.frame, mask, model, /*full=*/true, threads));
    Region all(s.supervoxels.count);
    for (int v = 0; v < s.supervoxels.count; ++v) all[v] = v;
    if (all.empty()) continue;
    for (const auto& set : sets)
      d.features.push_back(RegionFeature(s.pooled, all, layout, set.domains));
    out.push_back(std::move(d));
  }
  if (out.empty()) return absl::InvalidArgumentError(dir + ": no labelled views");
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ICRA'16 Table I (UW-RGBD-like): instance accuracy per pooling domain set"};
  std::string bundle_dir, train_dir, test_dir, solver = "liblinear";
  int threads = 2;
  app.add_option("--models", bundle_dir, "a bundle with the hierarchical pipeline")->required();
  app.add_option("--train", train_dir, "views to train on (scenepose-synth views)")->required();
  int azimuths = 8;
  app.add_option("--test", test_dir,
                 "held-out views of the same objects (default: the 45 degree ring of --train)");
  app.add_option("--azimuths", azimuths,
                 "without --test: views per ring of --train (its scenepose-synth views --azimuths)")
      ->check(CLI::PositiveNumber);
  app.add_option("--solver", solver, "libsvm | liblinear | both (side by side)")
      ->check(CLI::IsMember({"libsvm", "liblinear", "both"}));
  app.add_option("--threads", threads);
  CLI11_PARSE(app, argc, argv);
  auto fail = [](const absl::Status& s) {
    std::fprintf(stderr, "%s\n", s.ToString().c_str());
    return 1;
  };
  auto bundle = LoadBundle(bundle_dir);
  if (!bundle.ok()) return fail(bundle.status());
  const auto* h = dynamic_cast<const HierarchicalPipeline*>((*bundle)->artefacts("hierarchical"));
  if (h == nullptr)
    return fail(
        absl::InvalidArgumentError("bundle " + bundle_dir + " has no hierarchical pipeline"));
  const HierarchicalModel& model = h->model();
  const std::vector<DomainSet> sets = {
      {"LAB", {true, false, false}, 89.1},   {"SIFT", {false, true, false}, 88.5},
      {"FPFH", {false, false, true}, 74.5},  {"LAB+SIFT", {true, true, false}, -1},
      {"LAB+FPFH", {true, false, true}, -1}, {"LAB+SIFT+FPFH", {true, true, true}, 95.7}};
  const auto t = Now();
  const bool rings = test_dir.empty();
  auto ring = [azimuths](int im) {
    return im < 3 * azimuths ? im / azimuths : -1;
  };  // 0: 30, 1: 45, 2: 60 degrees
  auto train = Describe(train_dir, model, sets, threads,
                        [&](int im) { return !rings || ring(im) == 0 || ring(im) == 2; });
  if (!train.ok()) return fail(train.status());
  auto test = rings
                  ? Describe(train_dir, model, sets, threads, [&](int im) { return ring(im) == 1; })
                  : Describe(test_dir, model, sets, threads, [](int) { return true; });
  if (!test.ok()) return fail(test.status());
  std::printf(
      "hierarchical_ablation: %zu training views, %zu held-out views (%s), described in %.0f s\n\n",
      train->size(), test->size(),
      rings ? "train on the 30 and 60 degree rings, test on 45" : test_dir.c_str(),
      MsSince(t) / 1e3);
  const std::vector<std::string> solvers = solver == "both"
                                               ? std::vector<std::string>{"liblinear", "libsvm"}
                                               : std::vector<std::string>{solver};
  std::printf("%-16s %-8s", "domains", "paper");
  for (const auto& sv : solvers) std::printf(" %-11s %-9s", (sv + " acc").c_str(), "train s");
  std::printf("\n");
  for (size_t k = 0; k < sets.size(); ++k) {
    std::vector<SparseFeature> x;
    std::vector<int> y;
    for (const auto& d : *train) {
      x.push_back(d.features[k]);
      y.push_back(d.class_id);
    }
    const std::string paper = sets[k].paper < 0 ? "-" : std::to_string(sets[k].paper).substr(0, 4);
    std::printf("%-16s %-8s", sets[k].name, paper.c_str());
    for (const auto& sv : solvers) {
      LinearSvmOptions svm = model.options.svm;
      auto parsed = ParseSvmSolver(sv);
      if (!parsed.ok()) return fail(parsed.status());
      svm.solver = *parsed;
      const auto ts = Now();
      auto c = LinearClassifier::Train(x, y, model.layout().dim(), svm);
      if (!c.ok()) return fail(c.status());
      const double train_s = MsSince(ts) / 1e3;
      int right = 0;
      for (const auto& d : *test) right += c->Predict(d.features[k]) == d.class_id;
      std::printf(" %-11.3f %-9.1f", double(right) / test->size(), train_s);
    }
    std::printf("\n");
  }
  return 0;
}
