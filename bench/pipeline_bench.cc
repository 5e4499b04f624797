// Per-stage timings of a pipeline with Google Benchmark: runs the pipeline on the frames of a
// BOP dataset in turn (frame i of n on iteration i) and reports, beside the wall time per
// frame, the mean of each of the pipeline's own stage timings as a counter (ms per frame).
//
//   scenepose-bench --dataset DIR --models BUNDLE [--pipeline NAME] [--registration B|GB|GO|...]
//                   [--recognizer orr|ppf|union] [--threads N] [--frames N]
//                   [Google Benchmark flags, e.g. --benchmark_repetitions=5]
//
// Memory: `loaded_mb` is the resident set once the bundle and frames are loaded (what every worker
// of a server shares), `request_peak_mb` the peak above it while the frames run one at a time
// (what one worker adds while it answers a request): the kernel's high-water mark is reset
// (/proc/self/clear_refs) before the first frame and read (VmHWM) after the last.
//
// A benchmark, not a test: nothing is asserted, the machines are shared and noisy.
#include <benchmark/benchmark.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "io/bop_dataset.h"
#include "pipeline/pipeline.h"
#include "pipelines/registry.h"

namespace {

// A field of /proc/self/status in MB ("VmRSS", "VmHWM"); -1 where it cannot be read.
double StatusMb(const std::string& field) {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(field + ":", 0) == 0) return std::stod(line.substr(field.size() + 1)) / 1024.0;
  }
  return -1.0;
}

// Resets the peak resident set to the current one; false where the kernel does not allow it.
bool ResetPeakRss() {
  std::ofstream out("/proc/self/clear_refs");
  out << "5";
  out.flush();
  return static_cast<bool>(out);
}

}  // namespace

int main(int argc, char** argv) {
  // Our flags by CLI11, as every tool here; what it does not know goes to Google Benchmark.
  std::string dataset_dir, models, pipeline_name, registration, recognizer;
  int threads = 2, max_frames = 6;
  CLI::App app{"per-stage timings of a pipeline over a dataset's frames (Google Benchmark)"};
  app.allow_extras();
  app.add_option("--dataset", dataset_dir, "BOP root or split folder")->required();
  app.add_option("--models", models, "model bundle")->required();
  app.add_option("--pipeline", pipeline_name, "pipeline (default: the bundle's)");
  app.add_option("--registration", registration, "registration (B, GB, GO, SORSAC, ...)");
  app.add_option("--recognizer", recognizer, "orr | ppf | union (default: the pipeline's)")
      ->check(CLI::IsMember({"", "orr", "ppf", "union"}));
  app.add_option("--threads", threads, "threads per frame")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--frames", max_frames, "frames to cycle through")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  std::vector<std::string> extras = app.remaining();
  std::vector<char*> rest{argv[0]};
  for (auto& e : extras) rest.push_back(e.data());
  auto bundle = scenepose::LoadBundle(models);
  if (!bundle.ok()) {
    std::fprintf(stderr, "%s\n", bundle.status().ToString().c_str());
    return 1;
  }
  auto dataset = scenepose::BopDataset::Open(dataset_dir);
  if (!dataset.ok()) {
    std::fprintf(stderr, "%s\n", dataset.status().ToString().c_str());
    return 1;
  }
  std::vector<scenepose::Frame> frames;
  for (const auto& ref : dataset->frames()) {
    if (static_cast<int>(frames.size()) >= max_frames) break;
    auto f = dataset->Read(ref);
    if (!f.ok()) {
      std::fprintf(stderr, "%s\n", f.status().ToString().c_str());
      return 1;
    }
    frames.push_back(std::move(f->frame));
  }
  if (frames.empty()) {
    std::fprintf(stderr, "%s has no frames\n", dataset_dir.c_str());
    return 1;
  }
  scenepose::PipelineRequest req;
  req.pipeline = pipeline_name;
  req.threads = threads;
  req.registration = registration;  // checked against the pipeline's by Pipeline::Check
  {
    auto r = scenepose::ParseRecognizer(recognizer);
    if (!r.ok()) {
      std::fprintf(stderr, "%s\n", r.status().ToString().c_str());
      return 2;
    }
    req.recognizer = *r;
  }
  const scenepose::Pipeline pipeline(*bundle);
  const std::string name = (pipeline_name.empty() ? std::string("default") : pipeline_name) +
                           (registration.empty() ? "" : "/" + registration) +
                           (recognizer.empty() ? "" : "/" + recognizer) +
                           "/threads:" + std::to_string(threads);
  benchmark::RegisterBenchmark(
      name.c_str(),
      [&](benchmark::State& state) {
        std::map<std::string, double> stage_ms;
        size_t i = 0;
        int64_t detections = 0;
        const bool reset = ResetPeakRss();
        const double loaded_mb = StatusMb("VmRSS");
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
          state.counters[stage + "_ms"] =
              benchmark::Counter(ms, benchmark::Counter::kAvgIterations);
        }
        state.counters["detections"] =
            benchmark::Counter(static_cast<double>(detections), benchmark::Counter::kAvgIterations);
        state.counters["loaded_mb"] = loaded_mb;
        if (reset) state.counters["request_peak_mb"] = StatusMb("VmHWM") - loaded_mb;
      })
      ->Unit(benchmark::kMillisecond)
      ->UseRealTime()
      ->Iterations(static_cast<int64_t>(frames.size()));
  int bargc = static_cast<int>(rest.size());
  benchmark::Initialize(&bargc, rest.data());
  if (benchmark::ReportUnrecognizedArguments(bargc, rest.data())) return 2;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
