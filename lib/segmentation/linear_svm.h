// Linear SVMs trained with libsvm (C-SVC, linear kernel) and applied through their primal
// weight vectors, so scoring a sparse feature is one sparse dot product per class
// (ISRR'15 Sec. 3.1.3). Two classes: one binary machine (w, -w). More: one-vs-rest.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"

namespace scenepose {

using SparseFeature = std::vector<std::pair<int32_t, float>>;  ///< (index, value), index < dim

/// How a linear SVM is trained.
enum class SvmSolver {
  kLibsvm,     ///< C-SVC with a linear kernel (the papers')
  kLiblinear,  ///< the same hinge-loss linear SVM by dual coordinate descent
};
/// "libsvm" | "liblinear"; INVALID_ARGUMENT otherwise.
absl::StatusOr<SvmSolver> ParseSvmSolver(const std::string& name);
std::string SvmSolverName(SvmSolver s);

struct LinearSvmOptions {
  double c = 1.0;         ///< libsvm's cost C, > 0
  double epsilon = 1e-3;  ///< libsvm's stopping tolerance, > 0
  double cache_mb = 200;  ///< libsvm kernel cache, MB, > 0
  /// libsvm (C-SVC with a linear kernel, the papers') or liblinear (the same hinge-loss
  /// linear SVM by dual coordinate descent, much faster on many high-dimensional samples;
  /// its bias is regularised).
  SvmSolver solver = SvmSolver::kLibsvm;
  double liblinear_epsilon =
      0.1;  ///< liblinear's stopping tolerance (its default for dual solvers), > 0
  /// liblinear visits the samples in an order it draws from std::rand(), so a machine depended
  /// on how many were trained before it in the process; std::srand(seed) before each one makes
  /// it depend on its data only.
  unsigned liblinear_seed = 1;

  absl::Status Validate() const;
};

/// The segmentation pipelines' default: liblinear. The papers name a linear SVM, not a solver;
/// on lmo_frame3's 468 training views liblinear trains midlevel's 9 one-vs-rest machines in
/// 1.5 s where libsvm takes 179 s, at F within 0.4 of libsvm's on ln66 seeds 66 and 2626 and
/// +1.2 on the clutter preset (issue 27); hierarchical's published figures all used it.
inline LinearSvmOptions LiblinearSvm() {
  LinearSvmOptions o;
  o.solver = SvmSolver::kLiblinear;
  return o;
}

class LinearClassifier {
 public:
  LinearClassifier() = default;
  LinearClassifier(std::vector<int> classes,
                   int dim,
                   std::vector<float> weights,
                   std::vector<float> bias);

  /// `labels[i]` is the class of `features[i]`; at least two distinct classes.
  static absl::StatusOr<LinearClassifier> Train(const std::vector<SparseFeature>& features,
                                                const std::vector<int>& labels,
                                                int dim,
                                                const LinearSvmOptions& options);

  const std::vector<int>& classes() const { return classes_; }
  int dim() const { return dim_; }
  /// Row k: the weights of class classes()[k] (dim floats).
  const float* weights(int k) const { return &weights_[size_t(k) * dim_]; }
  float bias(int k) const { return bias_[k]; }
  /// Decision value of every class.
  std::vector<float> Scores(const SparseFeature& x) const;
  /// The class with the highest decision value.
  int Predict(const SparseFeature& x) const;

  /// Binary file: "SPSV", version 1, classes, dim, class ids, weights, biases.
  absl::Status Save(const std::string& path) const;
  /// INVALID_ARGUMENT for corrupt files or a dim other than `expected_dim` (when > 0).
  static absl::StatusOr<LinearClassifier> Load(const std::string& path, int expected_dim = 0);

 private:
  std::vector<int> classes_;
  int dim_ = 0;
  std::vector<float> weights_;  ///< classes x dim
  std::vector<float> bias_;
};

}  // namespace scenepose
