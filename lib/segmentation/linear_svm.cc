#include "segmentation/linear_svm.h"

#include <libsvm/svm.h>
#include <linear.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>

#include "absl/strings/str_cat.h"

namespace scenepose {

absl::StatusOr<SvmSolver> ParseSvmSolver(const std::string& name) {
  if (name == "libsvm") return SvmSolver::kLibsvm;
  if (name == "liblinear") return SvmSolver::kLiblinear;
  return absl::InvalidArgumentError("SVM solver '" + name + "'; expected libsvm or liblinear");
}

std::string SvmSolverName(SvmSolver s) {
  return s == SvmSolver::kLiblinear ? "liblinear" : "libsvm";
}

absl::Status LinearSvmOptions::Validate() const {
  if (!(c > 0.0) || !std::isfinite(c))
    return absl::InvalidArgumentError(absl::StrCat("SVM C ", c, "; expected > 0"));
  if (!(epsilon > 0.0)) return absl::InvalidArgumentError("SVM epsilon must be > 0");
  if (!(cache_mb > 0.0)) return absl::InvalidArgumentError("SVM cache_mb must be > 0");
  if (solver != SvmSolver::kLibsvm && solver != SvmSolver::kLiblinear) {
    return absl::InvalidArgumentError(
        absl::StrCat("SVM solver ", static_cast<int>(solver), "; expected libsvm or liblinear"));
  }
  if (!(liblinear_epsilon > 0.0))
    return absl::InvalidArgumentError("SVM liblinear_epsilon must be > 0");
  return absl::OkStatus();
}

LinearClassifier::LinearClassifier(std::vector<int> classes,
                                   int dim,
                                   std::vector<float> weights,
                                   std::vector<float> bias)
    : classes_(std::move(classes)),
      dim_(dim),
      weights_(std::move(weights)),
      bias_(std::move(bias)) {}

namespace {

void Quiet(const char*) {}

// The same binary linear SVM (L2-regularised hinge loss) by liblinear's dual coordinate
// descent (solver L2R_L1LOSS_SVC_DUAL); the bias is a constant feature of value 1, so liblinear
// regularises it where libsvm does not.
absl::Status TrainBinaryLiblinear(const std::vector<std::vector<svm_node>>& nodes,
                                  const std::vector<uint8_t>& positive,
                                  int dim,
                                  const LinearSvmOptions& o,
                                  std::vector<float>* w,
                                  float* b) {
  std::vector<std::vector<feature_node>> fx(nodes.size());
  std::vector<feature_node*> x(nodes.size());
  std::vector<double> y(nodes.size());
  for (size_t i = 0; i < nodes.size(); ++i) {
    for (const svm_node* n = nodes[i].data(); n->index != -1; ++n)
      fx[i].push_back(feature_node{n->index, n->value});
    fx[i].push_back(feature_node{dim + 1, 1.0});  // the bias feature
    fx[i].push_back(feature_node{-1, 0.0});
    x[i] = fx[i].data();
    y[i] = positive[i] ? 1.0 : -1.0;
  }
  problem prob{};
  prob.l = static_cast<int>(nodes.size());
  prob.n = dim + 1;
  prob.y = y.data();
  prob.x = x.data();
  prob.bias = 1.0;
  parameter p{};
  p.solver_type = L2R_L1LOSS_SVC_DUAL;
  p.C = o.c;
  p.eps = o.liblinear_epsilon;
  if (const char* err = check_parameter(&prob, &p))
    return absl::InternalError(std::string("liblinear: ") + err);
  set_print_string_function(&Quiet);
  std::srand(o.liblinear_seed);  // liblinear's coordinate order comes from std::rand()
  model* m = train(&prob, &p);
  if (m == nullptr) return absl::InternalError("liblinear returned no model");
  const double sign = m->label[0] == 1 ? 1.0 : -1.0;  // decision values are for label[0]
  w->resize(dim);
  for (int j = 0; j < dim; ++j) (*w)[j] = static_cast<float>(sign * m->w[j]);
  *b = static_cast<float>(sign * m->w[dim]);
  free_and_destroy_model(&m);
  return absl::OkStatus();
}

// One binary C-SVC: `positive[i]` says whether sample i is +1. Returns w (dim) and b with
// decision value w.x + b > 0 for the positive class.
absl::Status TrainBinary(const std::vector<std::vector<svm_node>>& nodes,
                         const std::vector<uint8_t>& positive,
                         int dim,
                         const LinearSvmOptions& o,
                         std::vector<float>* w,
                         float* b) {
  svm_problem prob;
  prob.l = static_cast<int>(nodes.size());
  std::vector<double> y(nodes.size());
  std::vector<svm_node*> x(nodes.size());
  for (size_t i = 0; i < nodes.size(); ++i) {
    y[i] = positive[i] ? 1.0 : -1.0;
    x[i] = const_cast<svm_node*>(nodes[i].data());
  }
  prob.y = y.data();
  prob.x = x.data();
  svm_parameter p{};
  p.svm_type = C_SVC;
  p.kernel_type = LINEAR;
  p.C = o.c;
  p.eps = o.epsilon;
  p.cache_size = o.cache_mb;
  p.shrinking = 1;
  p.probability = 0;
  p.nr_weight = 0;
  if (const char* err = svm_check_parameter(&prob, &p))
    return absl::InternalError(std::string("libsvm: ") + err);
  svm_set_print_string_function(&Quiet);
  svm_model* m = svm_train(&prob, &p);
  if (m == nullptr) return absl::InternalError("libsvm returned no model");
  // libsvm's decision value is positive for label[0]; sum_i coef_i x_i - rho.
  const double sign = m->label[0] == 1 ? 1.0 : -1.0;
  std::vector<double> acc(dim, 0.0);
  for (int s = 0; s < m->l; ++s) {
    const double coef = m->sv_coef[0][s];
    for (const svm_node* n = m->SV[s]; n->index != -1; ++n) acc[n->index - 1] += coef * n->value;
  }
  w->resize(dim);
  for (int j = 0; j < dim; ++j) (*w)[j] = static_cast<float>(sign * acc[j]);
  *b = static_cast<float>(-sign * m->rho[0]);
  svm_free_and_destroy_model(&m);
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<LinearClassifier> LinearClassifier::Train(const std::vector<SparseFeature>& features,
                                                         const std::vector<int>& labels,
                                                         int dim,
                                                         const LinearSvmOptions& o) {
  if (auto s = o.Validate(); !s.ok()) return s;
  if (features.size() != labels.size() || features.empty() || dim < 1) {
    return absl::InvalidArgumentError(absl::StrCat("SVM training: ", features.size(), " features, ",
                                                   labels.size(), " labels, dim ", dim));
  }
  const std::set<int> distinct(labels.begin(), labels.end());
  if (distinct.size() < 2)
    return absl::InvalidArgumentError("SVM training needs at least two classes");
  std::vector<std::vector<svm_node>> nodes(features.size());
  for (size_t i = 0; i < features.size(); ++i) {
    for (const auto& [j, v] : features[i]) {
      if (j < 0 || j >= dim || !std::isfinite(v)) {
        return absl::InvalidArgumentError(
            absl::StrCat("SVM training feature ", i, " has index ", j, " / value ", v));
      }
      nodes[i].push_back(svm_node{j + 1, v});
    }
    nodes[i].push_back(svm_node{-1, 0.0});
  }
  const auto binary = o.solver == SvmSolver::kLiblinear ? &TrainBinaryLiblinear : &TrainBinary;
  std::vector<int> classes(distinct.begin(), distinct.end());
  std::vector<float> weights(classes.size() * size_t(dim)), bias(classes.size());
  std::vector<uint8_t> positive(features.size());
  std::vector<float> w;
  float b = 0.0f;
  if (classes.size() == 2) {
    for (size_t i = 0; i < labels.size(); ++i) positive[i] = labels[i] == classes[1];
    if (auto s = binary(nodes, positive, dim, o, &w, &b); !s.ok()) return s;
    for (int j = 0; j < dim; ++j) {
      weights[j] = -w[j];
      weights[size_t(dim) + j] = w[j];
    }
    bias[0] = -b;
    bias[1] = b;
  } else {
    for (size_t k = 0; k < classes.size(); ++k) {
      for (size_t i = 0; i < labels.size(); ++i) positive[i] = labels[i] == classes[k];
      if (auto s = binary(nodes, positive, dim, o, &w, &b); !s.ok()) return s;
      std::copy(w.begin(), w.end(), weights.begin() + k * size_t(dim));
      bias[k] = b;
    }
  }
  return LinearClassifier(std::move(classes), dim, std::move(weights), std::move(bias));
}

std::vector<float> LinearClassifier::Scores(const SparseFeature& x) const {
  std::vector<float> s(bias_);
  for (size_t k = 0; k < classes_.size(); ++k) {
    const float* w = weights(int(k));
    for (const auto& [j, v] : x)
      if (j >= 0 && j < dim_) s[k] += w[j] * v;
  }
  return s;
}

int LinearClassifier::Predict(const SparseFeature& x) const {
  const auto s = Scores(x);
  return classes_[std::max_element(s.begin(), s.end()) - s.begin()];
}

absl::Status LinearClassifier::Save(const std::string& path) const {
  std::ofstream f(path, std::ios::binary);
  if (!f) return absl::InternalError("cannot write " + path);
  const uint32_t version = 1, k = uint32_t(classes_.size()), dim = uint32_t(dim_);
  f.write("SPSV", 4);
  f.write(reinterpret_cast<const char*>(&version), 4);
  f.write(reinterpret_cast<const char*>(&k), 4);
  f.write(reinterpret_cast<const char*>(&dim), 4);
  for (int c : classes_) {
    const int32_t v = c;
    f.write(reinterpret_cast<const char*>(&v), 4);
  }
  f.write(reinterpret_cast<const char*>(weights_.data()), std::streamsize(weights_.size() * 4));
  f.write(reinterpret_cast<const char*>(bias_.data()), std::streamsize(bias_.size() * 4));
  if (!f) return absl::InternalError("failed writing " + path);
  return absl::OkStatus();
}

absl::StatusOr<LinearClassifier> LinearClassifier::Load(const std::string& path, int expected_dim) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    return absl::NotFoundError("classifier " + path + " is missing");
  const auto bytes = std::filesystem::file_size(path, ec);
  std::ifstream f(path, std::ios::binary);
  char magic[4] = {};
  uint32_t version = 0, k = 0, dim = 0;
  f.read(magic, 4);
  f.read(reinterpret_cast<char*>(&version), 4);
  f.read(reinterpret_cast<char*>(&k), 4);
  f.read(reinterpret_cast<char*>(&dim), 4);
  if (!f || std::memcmp(magic, "SPSV", 4) != 0 || version != 1) {
    return absl::InvalidArgumentError("classifier " + path +
                                      ": not a scenepose SVM (magic SPSV, version 1)");
  }
  if (k < 2 || k > 1000 || dim == 0 || dim > 10000000 ||
      bytes != 16 + uint64_t(k) * 4 * (1 + uint64_t(dim) + 1)) {
    return absl::InvalidArgumentError(absl::StrCat("classifier ", path, ": header says ", k,
                                                   " classes x ", dim, " weights but the file has ",
                                                   bytes, " bytes"));
  }
  if (expected_dim > 0 && int(dim) != expected_dim) {
    return absl::InvalidArgumentError(
        absl::StrCat("classifier ", path, ": dim ", dim, "; expected ", expected_dim));
  }
  std::vector<int32_t> ids(k);
  std::vector<float> w(size_t(k) * dim), b(k);
  f.read(reinterpret_cast<char*>(ids.data()), std::streamsize(k * 4));
  f.read(reinterpret_cast<char*>(w.data()), std::streamsize(w.size() * 4));
  f.read(reinterpret_cast<char*>(b.data()), std::streamsize(b.size() * 4));
  if (!f) return absl::InvalidArgumentError("classifier " + path + " is truncated");
  for (float v : w)
    if (!std::isfinite(v))
      return absl::InvalidArgumentError("classifier " + path + " has non-finite weights");
  for (float v : b)
    if (!std::isfinite(v))
      return absl::InvalidArgumentError("classifier " + path + " has a non-finite bias");
  return LinearClassifier(std::vector<int>(ids.begin(), ids.end()), int(dim), std::move(w),
                          std::move(b));
}

}  // namespace scenepose
