// Per-stage timings of a pipeline with Google Benchmark: runs the pipeline on the frames of a
// BOP dataset in turn (frame i of n on iteration i) and reports, beside the wall time per
// frame, the mean of each of the pipeline's own stage timings as a counter (ms per frame).
//
//   scenepose-bench --dataset DIR --models BUNDLE [--pipeline NAME] [--registration B|GB|GO|...]
//                   [--threads N] [--frames N] [Google Benchmark flags, e.g. --benchmark_repetitions=5]
//
// A benchmark, not a test: nothing is asserted, the machines are shared and noisy.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "io/bop_dataset.h"
#include "pipeline/pipeline.h"
#include "pipeline/registry.h"

namespace {

struct Args {
  std::string dataset, models, pipeline, registration;
  int threads = 2, frames = 6;
};

bool TakeFlag(const std::string& arg, const char* name, std::string* out) {
  const std::string prefix = std::string("--") + name + "=";
  if (arg.rfind(prefix, 0) != 0) return false;
  *out = arg.substr(prefix.size());
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  std::vector<char*> rest{argv[0]};
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i], v;
    // Accept both --flag=value and --flag value for our own flags.
    for (const char* name : {"dataset", "models", "pipeline", "registration", "threads", "frames"}) {
      if (arg == std::string("--") + name && i + 1 < argc) arg = arg + "=" + argv[++i];
    }
    if (TakeFlag(arg, "dataset", &a.dataset) || TakeFlag(arg, "models", &a.models) ||
        TakeFlag(arg, "pipeline", &a.pipeline) || TakeFlag(arg, "registration", &a.registration)) {
      continue;
    }
    if (TakeFlag(arg, "threads", &v)) {
      a.threads = std::atoi(v.c_str());
      continue;
    }
    if (TakeFlag(arg, "frames", &v)) {
      a.frames = std::atoi(v.c_str());
      continue;
    }
    rest.push_back(argv[i]);
  }
  if (a.dataset.empty() || a.models.empty() || a.threads < 1 || a.frames < 1) {
    std::fprintf(stderr,
                 "usage: %s --dataset DIR --models BUNDLE [--pipeline NAME] [--registration R] [--threads N >= 1] "
                 "[--frames N >= 1] [benchmark flags]\n",
                 argv[0]);
    return 2;
  }
  auto bundle = scenepose::LoadBundle(a.models);
  if (!bundle.ok()) {
    std::fprintf(stderr, "%s\n", bundle.status().ToString().c_str());
    return 1;
  }
  auto dataset = scenepose::BopDataset::Open(a.dataset);
  if (!dataset.ok()) {
    std::fprintf(stderr, "%s\n", dataset.status().ToString().c_str());
    return 1;
  }
  std::vector<scenepose::Frame> frames;
  for (const auto& ref : dataset->frames()) {
    if (static_cast<int>(frames.size()) >= a.frames) break;
    auto f = dataset->Read(ref);
    if (!f.ok()) {
      std::fprintf(stderr, "%s\n", f.status().ToString().c_str());
      return 1;
    }
    frames.push_back(std::move(f->frame));
  }
  if (frames.empty()) {
    std::fprintf(stderr, "%s has no frames\n", a.dataset.c_str());
    return 1;
  }
  scenepose::PipelineRequest req;
  req.pipeline = a.pipeline;
  req.threads = a.threads;
  if (!a.registration.empty()) {
    auto r = scenepose::ParseRegistration(a.registration);
    if (!r.ok()) {
      std::fprintf(stderr, "%s\n", r.status().ToString().c_str());
      return 2;
    }
    req.registration = *r;
  }
  const scenepose::Pipeline pipeline(*bundle);
  const std::string name = (a.pipeline.empty() ? std::string("default") : a.pipeline) +
                           (a.registration.empty() ? "" : "/" + a.registration) + "/threads:" + std::to_string(a.threads);
  benchmark::RegisterBenchmark(name.c_str(), [&](benchmark::State& state) {
    std::map<std::string, double> stage_ms;
    size_t i = 0;
    int64_t detections = 0;
    for (auto _ : state) {
      auto r = pipeline.Run(frames[i++ % frames.size()], req);
      if (!r.ok()) {
        state.SkipWithError(r.status().ToString().c_str());
        return;
      }
      for (const auto& t : r->timings) stage_ms[t.stage] += t.ms;
      detections += static_cast<int64_t>(r->detections.size());
    }
    for (const auto& [stage, ms] : stage_ms) {
      state.counters[stage + "_ms"] = benchmark::Counter(ms, benchmark::Counter::kAvgIterations);
    }
    state.counters["detections"] = benchmark::Counter(static_cast<double>(detections), benchmark::Counter::kAvgIterations);
  })->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(static_cast<int64_t>(frames.size()));
  int bargc = static_cast<int>(rest.size());
  benchmark::Initialize(&bargc, rest.data());
  if (benchmark::ReportUnrecognizedArguments(bargc, rest.data())) return 2;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
