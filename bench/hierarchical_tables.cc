// ICRA'16 Table II on a BOP dataset: per-point precision / recall of the foreground after
// O_1, O_1+O_2, ... and of the object labels after O_2, O_2+O_3, ..., per environment (from
// each scene's scene_info.json) and overall, plus the hierarchy's sizes and stage times.
//   hierarchical_tables --dataset DIR --models BUNDLE [--environment auto|given] [--frames N]
// Points are the hierarchy's 3 mm voxels; ground truth is the label image at their pixel
// (foreground = any known object). Precision and recall are averaged over frames, as the
// paper does, and pooled over all points beside it.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <map>
#include <string>

#include "io/bop_dataset.h"
#include "pipeline/preprocess.h"
#include "pipelines/hierarchical/hierarchical_pipeline.h"
#include "pipelines/registry.h"

using namespace scenepose;

namespace {

struct Counts {
  double tp = 0, fp = 0, fn = 0;
  double P() const { return tp + fp > 0 ? tp / (tp + fp) : 0; }
  double R() const { return tp + fn > 0 ? tp / (tp + fn) : 0; }
};

struct Acc {
  std::vector<Counts> pooled;        // per column, over all points
  std::vector<double> p_sum, r_sum;  // per column, frame means
  int frames = 0;
  void Add(const std::vector<Counts>& frame) {
    if (pooled.empty()) {
      pooled.resize(frame.size());
      p_sum.assign(frame.size(), 0);
      r_sum.assign(frame.size(), 0);
    }
    for (size_t c = 0; c < frame.size(); ++c) {
      pooled[c].tp += frame[c].tp;
      pooled[c].fp += frame[c].fp;
      pooled[c].fn += frame[c].fn;
      p_sum[c] += frame[c].P();
      r_sum[c] += frame[c].R();
    }
    ++frames;
  }
};

// The tables' sums over frames: foreground and object counts per environment (and overall),
// the hierarchy's sizes and its stage times.
struct Tables {
  std::map<std::string, Acc> fg, obj;
  std::map<std::string, std::vector<double>> sizes, times;
  int done = 0, chose_right = 0, capped = 0;
};

// Counts one frame's voxel points against the ground truth labels: foreground after each of
// the F orders (`cf`), object labels after each of the M - 1 object orders (`co`).
void CountPoints(const HierarchicalSegmentation& seg,
                 const LabelImage& labels,
                 int F,
                 int M,
                 std::vector<Counts>* cf,
                 std::vector<Counts>* co) {
  for (size_t i = 0; i < seg.point_pixel.size(); ++i) {
    const int gt = labels.data[seg.point_pixel[i]];
    for (int k = 0; k < F; ++k) {
      const bool p = seg.foreground_by_order[k][i];
      (*cf)[k].tp += p && gt > 0;
      (*cf)[k].fp += p && gt <= 0;
      (*cf)[k].fn += !p && gt > 0;
    }
    for (int k = 0; k < M - 1; ++k) {
      const int p = seg.object_by_order[k][i];
      (*co)[k].tp += p > 0 && p == gt;
      (*co)[k].fp += p > 0 && p != gt;
      (*co)[k].fn += gt > 0 && p != gt;
    }
  }
}

// Adds one segmented frame of environment `env` to the tables (all but the frame count).
void AddFrame(const HierarchicalSegmentation& seg,
              const LabelImage& labels,
              const std::string& env,
              int F,
              int M,
              Tables* t) {
  t->chose_right += seg.environment == env;
  std::vector<Counts> cf(F), co(M - 1);
  CountPoints(seg, labels, F, M, &cf, &co);
  for (const std::string& key : {env, std::string("overall")}) {
    t->fg[key].Add(cf);
    t->obj[key].Add(co);
  }
  auto& sizes = t->sizes;
  sizes["supervoxels"].push_back(seg.supervoxels);
  sizes["foreground supervoxels"].push_back(seg.foreground_supervoxels);
  t->capped += seg.object_orders_used < M;
  for (size_t k = 0; k < seg.regions_per_order.size(); ++k)
    sizes[(k < size_t(F) ? "H_f |O_" + std::to_string(k + 1)
                         : "H_m |O_" + std::to_string(k - F + 2)) +
          "|"]
        .push_back(seg.regions_per_order[k]);
  auto& times = t->times;
  times["descriptors"].push_back(seg.descriptors_ms);
  times["supervoxels"].push_back(seg.supervoxels_ms);
  times["pooling"].push_back(seg.pooling_ms);
  times["foreground"].push_back(seg.foreground_ms);
  times["objects"].push_back(seg.objects_ms);
}

// Prints one row per environment: P / R of the first `columns` columns.
void PrintRows(const std::map<std::string, Acc>& table, int columns) {
  for (const auto& [env, a] : table) {
    std::printf("%-16s", env.c_str());
    for (int k = 0; k < columns; ++k)
      std::printf("  %.3f/%.3f (%.2f/%.2f)", a.p_sum[k] / a.frames, a.r_sum[k] / a.frames,
                  a.pooled[k].P(), a.pooled[k].R());
    std::printf("\n");
  }
}

// The median of `v` (0 when empty).
double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// Prints the summary line, both tables and the medians of sizes and stage times.
void PrintTables(const Tables& t, const std::string& environment, int F, int M) {
  std::printf(
      "\n%d frames; environment %s (chosen right %d / %d); H_m stopped below O_%d (region bound) "
      "on %d\n",
      t.done, environment.c_str(), t.chose_right, t.done, M, t.capped);
  std::printf("\nforeground P / R (frame means; pooled over points in brackets)\n%-16s",
              "environment");
  for (int k = 1; k <= F; ++k) std::printf("  O1..O%d           ", k);
  std::printf("\n");
  PrintRows(t.fg, F);
  std::printf("\nobjects P / R\n%-16s", "environment");
  for (int k = 2; k <= M; ++k) std::printf("  O2..O%d           ", k);
  std::printf("\n");
  PrintRows(t.obj, M - 1);
  std::printf("\nmedians per frame:");
  for (const auto& [k, v] : t.sizes) std::printf("  %s %.0f", k.c_str(), Median(v));
  std::printf("\nstage medians, ms:");
  for (const auto& [k, v] : t.times) std::printf("  %s %.0f", k.c_str(), Median(v));
  std::printf("\n");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ICRA'16 Table II: foreground and object segmentation per order set"};
  std::string dataset_dir, bundle_dir, split, environment = "given";
  int max_frames = 0, threads = 2;
  app.add_option("--dataset", dataset_dir)->required();
  app.add_option("--split", split);
  app.add_option("--models", bundle_dir)->required();
  app.add_option("--environment", environment, "given (the scene's) | auto (chosen from colours)")
      ->check(CLI::IsMember({"given", "auto"}));
  app.add_option("--frames", max_frames, "at most this many frames (0: all)");
  app.add_option("--threads", threads);
  CLI11_PARSE(app, argc, argv);
  auto bundle = LoadBundle(bundle_dir);
  if (!bundle.ok()) {
    std::fprintf(stderr, "%s\n", bundle.status().ToString().c_str());
    return 1;
  }
  const auto* h = dynamic_cast<const HierarchicalPipeline*>((*bundle)->artefacts("hierarchical"));
  if (h == nullptr) {
    std::fprintf(stderr, "bundle %s has no hierarchical pipeline\n", bundle_dir.c_str());
    return 1;
  }
  auto ds = BopDataset::Open(dataset_dir, split);
  if (!ds.ok()) {
    std::fprintf(stderr, "%s\n", ds.status().ToString().c_str());
    return 1;
  }
  const int F = h->model().options.foreground_orders, M = h->model().options.object_orders;
  Tables t;
  for (const auto& ref : ds->frames()) {
    if (max_frames > 0 && t.done >= max_frames) break;
    auto f = ds->Read(ref);
    if (!f.ok() || f->labels.empty()) continue;
    const std::string scene_env = ds->SceneInfo(ref.scene_id, "environment");
    const std::string env = scene_env.empty() ? "unknown" : scene_env;
    auto scene = Preprocess(f->frame, h->settings().registration.preprocess);
    if (!scene.ok()) continue;
    auto seg = SegmentHierarchical(f->frame, scene->explainable, h->model(),
                                   environment == "given" ? env : "", threads);
    if (!seg.ok()) {
      std::fprintf(stderr, "scene %d image %d: %s\n", ref.scene_id, ref.im_id,
                   seg.status().ToString().c_str());
      continue;
    }
    AddFrame(*seg, f->labels, env, F, M, &t);
    ++t.done;
    std::fprintf(stderr, "\rframe %d", t.done);
  }
  PrintTables(t, environment, F, M);
  return 0;
}
