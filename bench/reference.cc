// The machine's reference figure: two fixed single-thread workloads, timed in the same run as
// the benchmark rows so that rows measured on different machines can be compared by their
// ratio to it (issue 27).
//
//   scenepose-reference [--repetitions N]
//
// - gemm: a 2,000 x 1,376 by 1,376 x 200 float product with Eigen on one thread, the shape of
//   a codebook encoding of 2,000 CSHOT descriptors (midlevel and hierarchical spend much of
//   their segmentation on it);
// - scalar: sorting 4,000,000 seeded 64-bit integers with std::sort (branchy integer code,
//   like the recognisers' hashing and voting).
// Prints one JSON object: {"gemm_ms": ..., "scalar_ms": ..., "repetitions": N}; each figure is
// the median of N runs. A benchmark, not a test: nothing is asserted.
#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <random>
#include <vector>

namespace {

template <typename Work>
double MedianMs(int reps, const Work& work) {
  std::vector<double> ms;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    work();
    ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  int reps = 7;
  CLI::App app{"the machine's reference figure: fixed single-thread GEMM and sort workloads"};
  app.add_option("--repetitions", reps, "runs of each workload (the median is printed)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  Eigen::setNbThreads(1);
  std::mt19937 rng(27);
  std::uniform_real_distribution<float> uni(0.0f, 1.0f);
  Eigen::MatrixXf a(2000, 1376), b(1376, 200);
  for (Eigen::Index i = 0; i < a.size(); ++i) a.data()[i] = uni(rng);
  for (Eigen::Index i = 0; i < b.size(); ++i) b.data()[i] = uni(rng);
  Eigen::MatrixXf c(2000, 200);
  float sink = 0.0f;
  const double gemm = MedianMs(reps, [&] {
    c.noalias() = a * b;
    sink += c(17, 3);
  });
  std::vector<uint64_t> base(4000000);
  std::mt19937_64 rng64(27);
  for (auto& x : base) x = rng64();
  uint64_t sink2 = 0;
  const double scalar = MedianMs(reps, [&] {
    std::vector<uint64_t> v = base;
    std::sort(v.begin(), v.end());
    sink2 += v[12345];
  });
  std::printf("{\"gemm_ms\": %.1f, \"scalar_ms\": %.1f, \"repetitions\": %d, \"check\": %u}\n",
              gemm, scalar, reps,
              static_cast<unsigned>((static_cast<uint64_t>(sink) + sink2) & 1u));
  return 0;
}
