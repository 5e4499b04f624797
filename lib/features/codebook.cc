#include "features/codebook.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <queue>
#include <random>

#include "absl/strings/str_cat.h"

namespace scenepose {

absl::Status CodebookOptions::Validate() const {
  if (codewords < 1)
    return absl::InvalidArgumentError(absl::StrCat("codewords ", codewords, "; expected >= 1"));
  if (max_iterations < 1) return absl::InvalidArgumentError("max_iterations must be >= 1");
  return absl::OkStatus();
}

Codebook::Codebook(int dim, std::vector<float> centers) : dim_(dim), centers_(std::move(centers)) {
  sq_norms_.resize(size());
  for (int k = 0; k < size(); ++k) {
    double s = 0.0;
    for (int j = 0; j < dim_; ++j)
      s += double(centers_[size_t(k) * dim_ + j]) * centers_[size_t(k) * dim_ + j];
    sq_norms_[k] = static_cast<float>(s);
  }
}

namespace {

using RowMat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

double SqDist(const float* a, const float* b, int dim) {
  double s = 0.0;
  for (int j = 0; j < dim; ++j) {
    const double d = double(a[j]) - b[j];
    s += d * d;
  }
  return s;
}

struct Leaf {
  std::vector<int> members;
  std::vector<double> mean;
  double sse = 0.0;
};

Leaf MakeLeaf(const std::vector<float>& rows, int dim, std::vector<int> members) {
  Leaf l;
  l.members = std::move(members);
  l.mean.assign(dim, 0.0);
  for (int i : l.members)
    for (int j = 0; j < dim; ++j) l.mean[j] += rows[size_t(i) * dim + j];
  for (double& m : l.mean) m /= std::max<size_t>(1, l.members.size());
  for (int i : l.members) {
    for (int j = 0; j < dim; ++j) {
      const double d = rows[size_t(i) * dim + j] - l.mean[j];
      l.sse += d * d;
    }
  }
  return l;
}

// 2-means on the leaf's members (k-means++ seeding, Lloyd); false when it cannot split.
bool Bisect(const std::vector<float>& rows,
            int dim,
            const Leaf& leaf,
            int iterations,
            std::mt19937_64& rng,
            std::vector<int>* a,
            std::vector<int>* b) {
  const auto& m = leaf.members;
  if (m.size() < 2 || !(leaf.sse > 0.0)) return false;
  std::uniform_int_distribution<size_t> pick(0, m.size() - 1);
  const size_t first = size_t(m[pick(rng)]) * dim;
  std::vector<float> c0(rows.begin() + first, rows.begin() + first + dim);
  // k-means++: the second centre with probability proportional to the squared distance.
  std::vector<double> d2(m.size());
  double total = 0.0;
  for (size_t i = 0; i < m.size(); ++i)
    total += d2[i] = SqDist(&rows[size_t(m[i]) * dim], c0.data(), dim);
  if (!(total > 0.0)) return false;
  std::uniform_real_distribution<double> u(0.0, total);
  double r = u(rng);
  size_t second = m.size() - 1;
  for (size_t i = 0; i < m.size(); ++i) {
    r -= d2[i];
    if (r <= 0.0) {
      second = i;
      break;
    }
  }
  std::vector<float> c1(rows.begin() + size_t(m[second]) * dim,
                        rows.begin() + size_t(m[second]) * dim + dim);
  std::vector<uint8_t> side(m.size(), 0);
  for (int it = 0; it < iterations; ++it) {
    bool changed = false;
    for (size_t i = 0; i < m.size(); ++i) {
      const float* x = &rows[size_t(m[i]) * dim];
      const uint8_t s = SqDist(x, c1.data(), dim) < SqDist(x, c0.data(), dim) ? 1 : 0;
      changed |= s != side[i] || it == 0;
      side[i] = s;
    }
    if (!changed) break;
    std::vector<double> s0(dim, 0.0), s1(dim, 0.0);
    size_t n0 = 0, n1 = 0;
    for (size_t i = 0; i < m.size(); ++i) {
      auto& s = side[i] ? s1 : s0;
      (side[i] ? n1 : n0)++;
      for (int j = 0; j < dim; ++j) s[j] += rows[size_t(m[i]) * dim + j];
    }
    if (n0 == 0 || n1 == 0) return false;
    for (int j = 0; j < dim; ++j) {
      c0[j] = static_cast<float>(s0[j] / n0);
      c1[j] = static_cast<float>(s1[j] / n1);
    }
  }
  a->clear();
  b->clear();
  for (size_t i = 0; i < m.size(); ++i) (side[i] ? b : a)->push_back(m[i]);
  return !a->empty() && !b->empty();
}

}  // namespace

absl::StatusOr<Codebook> Codebook::Train(const std::vector<float>& rows,
                                         int dim,
                                         const CodebookOptions& o) {
  if (auto s = o.Validate(); !s.ok()) return s;
  if (dim < 1 || rows.empty() || rows.size() % dim != 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("codebook training data: ", rows.size(), " floats for dim ", dim));
  }
  for (float v : rows)
    if (!std::isfinite(v))
      return absl::InvalidArgumentError("codebook training data is not finite");
  const int n = static_cast<int>(rows.size() / dim);
  std::mt19937_64 rng(o.seed);
  std::vector<int> all(n);
  for (int i = 0; i < n; ++i) all[i] = i;
  auto cmp = [](const Leaf& x, const Leaf& y) { return x.sse < y.sse; };
  std::priority_queue<Leaf, std::vector<Leaf>, decltype(cmp)> open(cmp);
  std::vector<Leaf> done;  // leaves that cannot be split
  open.push(MakeLeaf(rows, dim, all));
  while (!open.empty() && int(open.size() + done.size()) < o.codewords) {
    Leaf top = open.top();
    open.pop();
    std::vector<int> a, b;
    if (!Bisect(rows, dim, top, o.max_iterations, rng, &a, &b)) {
      done.push_back(std::move(top));
      continue;
    }
    open.push(MakeLeaf(rows, dim, std::move(a)));
    open.push(MakeLeaf(rows, dim, std::move(b)));
  }
  while (!open.empty()) {
    done.push_back(open.top());
    open.pop();
  }
  // Deterministic order: by first member.
  std::sort(done.begin(), done.end(), [](const Leaf& x, const Leaf& y) {
    return *std::min_element(x.members.begin(), x.members.end()) <
           *std::min_element(y.members.begin(), y.members.end());
  });
  std::vector<float> centers;
  centers.reserve(done.size() * dim);
  for (const Leaf& l : done)
    for (double v : l.mean) centers.push_back(static_cast<float>(v));
  return Codebook(dim, std::move(centers));
}

std::vector<int> Codebook::Encode(const float* rows,
                                  int n,
                                  const std::vector<uint8_t>* valid) const {
  std::vector<int> code(n, -1);
  if (n <= 0 || size() == 0) return code;
  Eigen::Map<const RowMat> X(rows, n, dim_);
  Eigen::Map<const RowMat> C(centers_.data(), size(), dim_);
  constexpr int kBlock = 512;  // rows per product, bounds scratch memory
  RowMat dots;
  for (int r0 = 0; r0 < n; r0 += kBlock) {
    const int rn = std::min(kBlock, n - r0);
    dots.noalias() = X.middleRows(r0, rn) * C.transpose();
    for (int i = 0; i < rn; ++i) {
      if (valid != nullptr && !(*valid)[r0 + i]) continue;
      int best = 0;
      float best_d = sq_norms_[0] - 2.0f * dots(i, 0);
      for (int k = 1; k < size(); ++k) {
        const float d = sq_norms_[k] - 2.0f * dots(i, k);  // + |x|^2, the same for every k
        if (d < best_d) {
          best_d = d;
          best = k;
        }
      }
      code[r0 + i] = best;
    }
  }
  return code;
}

absl::Status Codebook::Save(const std::string& path) const {
  std::ofstream f(path, std::ios::binary);
  if (!f) return absl::InternalError("cannot write " + path);
  const uint32_t version = 1, dim = dim_, k = size();
  f.write("SPCB", 4);
  f.write(reinterpret_cast<const char*>(&version), 4);
  f.write(reinterpret_cast<const char*>(&dim), 4);
  f.write(reinterpret_cast<const char*>(&k), 4);
  f.write(reinterpret_cast<const char*>(centers_.data()),
          std::streamsize(centers_.size() * sizeof(float)));
  if (!f) return absl::InternalError("failed writing " + path);
  return absl::OkStatus();
}

absl::StatusOr<Codebook> Codebook::Load(const std::string& path, int expected_dim) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    return absl::NotFoundError("codebook " + path + " is missing");
  const auto bytes = std::filesystem::file_size(path, ec);
  std::ifstream f(path, std::ios::binary);
  char magic[4] = {};
  uint32_t version = 0, dim = 0, k = 0;
  f.read(magic, 4);
  f.read(reinterpret_cast<char*>(&version), 4);
  f.read(reinterpret_cast<char*>(&dim), 4);
  f.read(reinterpret_cast<char*>(&k), 4);
  if (!f || std::memcmp(magic, "SPCB", 4) != 0 || version != 1) {
    return absl::InvalidArgumentError("codebook " + path +
                                      ": not a scenepose codebook (magic SPCB, version 1)");
  }
  if (dim == 0 || k == 0 || dim > 100000 || k > 100000 || bytes != 16 + uint64_t(dim) * k * 4) {
    return absl::InvalidArgumentError(absl::StrCat("codebook ", path, ": header says ", k, " x ",
                                                   dim, " floats but the file has ", bytes,
                                                   " bytes"));
  }
  if (expected_dim > 0 && int(dim) != expected_dim) {
    return absl::InvalidArgumentError(
        absl::StrCat("codebook ", path, ": dim ", dim, "; expected ", expected_dim));
  }
  std::vector<float> c(size_t(dim) * k);
  f.read(reinterpret_cast<char*>(c.data()), std::streamsize(c.size() * sizeof(float)));
  if (!f) return absl::InvalidArgumentError("codebook " + path + " is truncated");
  for (float v : c)
    if (!std::isfinite(v))
      return absl::InvalidArgumentError("codebook " + path + " has non-finite values");
  return Codebook(int(dim), std::move(c));
}

}  // namespace scenepose
