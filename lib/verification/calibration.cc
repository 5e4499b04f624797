#include "verification/calibration.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"

namespace scenepose {
namespace {
double Sigmoid(double z) {
  return z >= 0 ? 1.0 / (1.0 + std::exp(-z)) : std::exp(z) / (1.0 + std::exp(z));
}

// Newton's method on the logistic loss of X (bias last) and y, penalised towards `prior`.
Eigen::VectorXd NewtonFit(const Eigen::MatrixXd& X,
                          const Eigen::VectorXd& y,
                          const Eigen::VectorXd& prior,
                          const CalibrationOptions& o) {
  const int n = static_cast<int>(X.rows());
  const size_t d = static_cast<size_t>(X.cols()) - 1;
  Eigen::VectorXd w = prior;
  Eigen::MatrixXd penalty = o.l2 * Eigen::MatrixXd::Identity(d + 1, d + 1);
  if (!o.penalise_bias) penalty(d, d) = 0.0;
  for (int it = 0; it < o.iterations; ++it) {
    const Eigen::VectorXd z = X * w;
    Eigen::VectorXd p(n), r(n);
    for (int i = 0; i < n; ++i) {
      p(i) = Sigmoid(z(i));
      r(i) = std::max(1e-9, p(i) * (1 - p(i)));
    }
    const Eigen::VectorXd g = X.transpose() * (p - y) + penalty * (w - prior);
    const Eigen::MatrixXd H = X.transpose() * r.asDiagonal() * X + penalty +
                              1e-9 * Eigen::MatrixXd::Identity(d + 1, d + 1);
    const Eigen::VectorXd step = H.ldlt().solve(g);
    if (!step.allFinite()) break;
    w -= step;
    if (step.norm() < 1e-9) break;
  }
  return w;
}
}  // namespace

const std::vector<std::string>& FeatureNames() {
  static const std::vector<std::string> kNames = {"inlier_fraction",
                                                  "violation_fraction",
                                                  "occluded_fraction",
                                                  "visible_fraction",
                                                  "log_inlier_px",
                                                  "normal_agreement",
                                                  "has_color",
                                                  "color_agreement",
                                                  "texture_correlation",
                                                  "depth_rms_cm",
                                                  "edge_support",
                                                  "clutter_fraction",
                                                  "raw_score",
                                                  "interior_violation_fraction",
                                                  "depth_rms_over_noise",
                                                  "unoccluded_inlier_fraction"};
  return kNames;
}

std::vector<double> CalibrationFeatures(const VerificationFeatures& f,
                                        double raw_score,
                                        bool has_color) {
  const bool colored = has_color && f.color_agreement >= 0.0;
  return {f.inlier_fraction,
          f.violation_fraction,
          f.occluded_fraction,
          f.visible_fraction,
          std::log1p(static_cast<double>(f.inlier_px)),
          f.normal_agreement,
          colored ? 1.0 : 0.0,
          colored ? f.color_agreement : 0.0,
          colored ? f.texture_correlation : 0.0,
          100.0 * f.depth_rms_m,
          f.edge_support,
          std::min(3.0, f.clutter_fraction),
          raw_score,
          f.interior_violation_fraction,
          std::min(10.0, f.depth_rms_over_noise),
          f.unoccluded_inlier_fraction};
}

absl::Status CalibrationOptions::Validate() const {
  if (!(l2 >= 0) || iterations < 1)
    return absl::InvalidArgumentError("calibration: l2 >= 0 and iterations >= 1");
  for (const auto& f : features)
    if (std::find(FeatureNames().begin(), FeatureNames().end(), f) == FeatureNames().end() &&
        f != ScoreCalibration::FinalNames().front())
      return absl::InvalidArgumentError("calibration: unknown feature '" + f + "'");
  return absl::OkStatus();
}

absl::StatusOr<LogisticModel> LogisticModel::Fit(const std::vector<CalibrationSample>& samples,
                                                 const std::vector<std::string>& names,
                                                 const CalibrationOptions& o) {
  {  // The features are checked against `names` (Select): a model of other features than
     // verification's (the fused probability's) fits too.
    CalibrationOptions general = o;
    general.features.clear();
    SP_RETURN_IF_ERROR(general.Validate());
  }
  for (const auto& s : samples) {
    if (s.features.size() != names.size()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "calibration: a sample has ", s.features.size(), " features, expected ", names.size()));
    }
  }
  LogisticModel c;
  SP_RETURN_IF_ERROR(c.Select(o.features.empty() ? names : o.features, names));
  const size_t d = c.names_.size();
  int pos = 0;
  for (const auto& s : samples) {
    for (int j : c.index_)
      if (!std::isfinite(s.features[j]))
        return absl::InvalidArgumentError("calibration: a feature is not finite");
    pos += s.correct;
  }
  if (samples.empty()) return absl::InvalidArgumentError("calibration: no samples");
  if (!o.platt_targets && (pos == 0 || pos == static_cast<int>(samples.size()))) {
    return absl::InvalidArgumentError(
        absl::StrCat("calibration: need both correct and wrong detections (", pos, " of ",
                     samples.size(), " correct)"));
  }
  const int n = static_cast<int>(samples.size());
  c.samples_ = n;
  c.positives_ = pos;
  c.mean_.assign(d, 0.0);
  c.scale_.assign(d, 1.0);
  if (!o.prior_weights.empty() && o.prior_weights.size() != d) {
    return absl::InvalidArgumentError("calibration: prior_weights need one value per feature");
  }
  auto x = [&](int i, size_t j) { return samples[i].features[c.index_[j]]; };
  if (o.standardise) {
    for (int i = 0; i < n; ++i)
      for (size_t j = 0; j < d; ++j) c.mean_[j] += x(i, j) / n;
    for (size_t j = 0; j < d; ++j) {
      double v = 0.0;
      for (int i = 0; i < n; ++i) v += (x(i, j) - c.mean_[j]) * (x(i, j) - c.mean_[j]) / n;
      c.scale_[j] = v > 1e-12 ? std::sqrt(v) : 1.0;
    }
  }
  Eigen::MatrixXd X(n, d + 1);
  Eigen::VectorXd y(n);
  for (int i = 0; i < n; ++i) {
    for (size_t j = 0; j < d; ++j) X(i, j) = (x(i, j) - c.mean_[j]) / c.scale_[j];
    X(i, d) = 1.0;  // bias, not penalised
    const double neg = static_cast<double>(n - pos);
    y(i) = samples[i].correct ? (o.platt_targets ? (pos + 1.0) / (pos + 2.0) : 1.0)
                              : (o.platt_targets ? 1.0 / (neg + 2.0) : 0.0);
  }
  Eigen::VectorXd prior = Eigen::VectorXd::Zero(d + 1);
  for (size_t j = 0; j < o.prior_weights.size(); ++j) prior(j) = o.prior_weights[j] * c.scale_[j];
  const Eigen::VectorXd w = NewtonFit(X, y, prior, o);
  c.weights_.assign(w.data(), w.data() + d);
  c.bias_ = w(d);
  if (o.signs.empty()) return c;
  // Monotone in the direction each feature's meaning gives it: among correlated features a
  // fit on rendered frames can give one the opposite sign (more free-space violations, a
  // higher probability, given the others), and such a weight turns a sensor's shift of that
  // feature into a verdict. The worst offender is dropped and the model fitted again.
  int worst = -1;
  double worst_value = 0.0;
  for (size_t j = 0; j < d; ++j) {
    auto it = o.signs.find(c.names_[j]);
    const double signed_w = it == o.signs.end() ? 0.0 : it->second * c.weights_[j];
    if (signed_w < worst_value) worst_value = signed_w, worst = static_cast<int>(j);
  }
  if (worst < 0) return c;
  CalibrationOptions fewer = o;
  fewer.features = c.names_;
  fewer.features.erase(fewer.features.begin() + worst);
  if (fewer.features.empty())
    return absl::InvalidArgumentError("calibration: no feature keeps its expected sign");
  if (!fewer.prior_weights.empty()) fewer.prior_weights.erase(fewer.prior_weights.begin() + worst);
  return Fit(samples, names, fewer);
}

const std::map<std::string, int>& ExpectedSigns() {
  // +1: evidence for the pose, -1: against it; occlusion and colour presence are neutral.
  static const std::map<std::string, int> kSigns = {{"inlier_fraction", 1},
                                                    {"violation_fraction", -1},
                                                    {"visible_fraction", 1},
                                                    {"log_inlier_px", 1},
                                                    {"normal_agreement", 1},
                                                    {"color_agreement", 1},
                                                    {"texture_correlation", 1},
                                                    {"depth_rms_cm", -1},
                                                    {"edge_support", 1},
                                                    {"clutter_fraction", -1},
                                                    {"raw_score", 1},
                                                    {"interior_violation_fraction", -1},
                                                    {"depth_rms_over_noise", -1},
                                                    {"unoccluded_inlier_fraction", 1}};
  return kSigns;
}

const std::vector<std::string>& RobustFeatureNames() {
  // What a correct candidate shows on a real sensor as on the Kinect model's rendered frames
  // (README, "A score that carries over"): support and contradiction away from the depth edges,
  // colour robust to saturation, edges, clutter; not the depth residual (lmo_frame3's true
  // poses 0.45 cm against 0.13 cm rendered: mesh and depth calibration, not noise, which
  // measured 1.15 mm at 1 m there and 1.1-1.6 mm rendered), the raw acceptance score (0.81
  // against 0.98) or violations at the silhouette (0.08 against 0.00).
  static const std::vector<std::string> kNames = {"inlier_fraction",
                                                  "occluded_fraction",
                                                  "visible_fraction",
                                                  "log_inlier_px",
                                                  "normal_agreement",
                                                  "has_color",
                                                  "color_agreement",
                                                  "texture_correlation",
                                                  "edge_support",
                                                  "clutter_fraction",
                                                  "interior_violation_fraction",
                                                  "unoccluded_inlier_fraction"};
  return kNames;
}

LogisticModel LogisticModel::Linear(const std::vector<std::string>& names,
                                    const std::vector<double>& weights,
                                    double bias) {
  LogisticModel m;
  m.names_ = names;
  for (size_t j = 0; j < names.size(); ++j) m.index_.push_back(static_cast<int>(j));
  m.mean_.assign(names.size(), 0.0);
  m.scale_.assign(names.size(), 1.0);
  m.weights_ = weights;
  m.weights_.resize(names.size(), 0.0);
  m.bias_ = bias;
  return m;
}

absl::Status LogisticModel::Select(const std::vector<std::string>& used,
                                   const std::vector<std::string>& universe) {
  names_.clear();
  index_.clear();
  for (const auto& n : used) {
    auto it = std::find(universe.begin(), universe.end(), n);
    if (it == universe.end()) {
      return absl::InvalidArgumentError("calibration: feature '" + n +
                                        "' is not one this version computes (retrain the bundle)");
    }
    if (std::find(names_.begin(), names_.end(), n) != names_.end())
      return absl::InvalidArgumentError("calibration: feature '" + n + "' named twice");
    names_.push_back(n);
    index_.push_back(static_cast<int>(it - universe.begin()));
  }
  return absl::OkStatus();
}

double LogisticModel::Probability(const std::vector<double>& f) const {
  double z = bias_;
  for (size_t j = 0; j < weights_.size(); ++j) {
    const size_t at = static_cast<size_t>(index_[j]);
    if (at < f.size()) z += weights_[j] * (f[at] - mean_[j]) / scale_[j];
  }
  return Sigmoid(z);
}

std::string LogisticModel::ToJson() const {
  nlohmann::json j = {{"model", "logistic"}, {"features", names_},     {"mean", mean_},
                      {"scale", scale_},     {"weights", weights_},    {"bias", bias_},
                      {"samples", samples_}, {"positives", positives_}};
  return j.dump();
}

absl::StatusOr<LogisticModel> LogisticModel::FromJson(const std::string& text,
                                                      const std::vector<std::string>& names) {
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object())
    return absl::InvalidArgumentError("calibration: not a JSON object");
  try {
    if (j.at("model").get<std::string>() != "logistic")
      return absl::InvalidArgumentError("calibration: model is not 'logistic'");
    LogisticModel c;
    SP_RETURN_IF_ERROR(c.Select(j.at("features").get<std::vector<std::string>>(), names));
    c.mean_ = j.at("mean").get<std::vector<double>>();
    c.scale_ = j.at("scale").get<std::vector<double>>();
    c.weights_ = j.at("weights").get<std::vector<double>>();
    c.bias_ = j.at("bias").get<double>();
    c.samples_ = j.value("samples", 0);
    c.positives_ = j.value("positives", 0);
    const size_t d = c.names_.size();
    if (c.mean_.size() != d || c.scale_.size() != d || c.weights_.size() != d) {
      return absl::InvalidArgumentError(
          "calibration: mean, scale and weights need one value per feature");
    }
    for (double s : c.scale_)
      if (!(s > 0) || !std::isfinite(s))
        return absl::InvalidArgumentError("calibration: scales must be finite and > 0");
    for (size_t k = 0; k < d; ++k)
      if (!std::isfinite(c.weights_[k]) || !std::isfinite(c.mean_[k]))
        return absl::InvalidArgumentError("calibration: weights and means must be finite");
    if (!std::isfinite(c.bias_))
      return absl::InvalidArgumentError("calibration: bias must be finite");
    return c;
  } catch (const nlohmann::json::exception& e) {
    return absl::InvalidArgumentError(std::string("calibration: ") + e.what());
  }
}

std::vector<double> ScoreCalibration::FinalFeatures(double p) {
  const double q = std::clamp(p, 1e-6, 1.0 - 1e-6);
  return {std::log(q / (1.0 - q))};
}

const std::vector<std::string>& ScoreCalibration::FinalNames() {
  static const std::vector<std::string> kNames = {"candidate_log_odds"};
  return kNames;
}

std::string ScoreCalibration::ToJson() const {
  return nlohmann::json{{"candidate", nlohmann::json::parse(candidate_.ToJson())},
                        {"final", nlohmann::json::parse(final_.ToJson())}}
      .dump();
}

absl::StatusOr<ScoreCalibration> ScoreCalibration::FromJson(const std::string& text) {
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object() || !j.contains("candidate") || !j.contains("final")) {
    return absl::InvalidArgumentError(
        "calibration: expected {\"candidate\": {...}, \"final\": {...}}");
  }
  SP_ASSIGN_OR_RETURN(LogisticModel c,
                      LogisticModel::FromJson(j["candidate"].dump(), FeatureNames()));
  SP_ASSIGN_OR_RETURN(LogisticModel f, LogisticModel::FromJson(j["final"].dump(), FinalNames()));
  return ScoreCalibration(std::move(c), std::move(f));
}

ReliabilityReport Reliability(const std::vector<std::pair<double, bool>>& scored, int bins) {
  ReliabilityReport r;
  bins = std::max(1, bins);
  r.bins.resize(bins);
  for (int b = 0; b < bins; ++b)
    r.bins[b].lo = static_cast<double>(b) / bins, r.bins[b].hi = static_cast<double>(b + 1) / bins;
  for (const auto& [s, ok] : scored) {
    const int b = std::clamp(static_cast<int>(s * bins), 0, bins - 1);
    ++r.bins[b].count;
    r.bins[b].mean_score += s;
    r.bins[b].accuracy += ok ? 1.0 : 0.0;
  }
  r.detections = static_cast<int>(scored.size());
  for (auto& b : r.bins) {
    if (b.count == 0) continue;
    b.mean_score /= b.count;
    b.accuracy /= b.count;
    r.ece += static_cast<double>(b.count) / r.detections * std::abs(b.accuracy - b.mean_score);
  }
  return r;
}

ColorImage DrawReliabilityDiagram(const ReliabilityReport& r, const std::string& title) {
  const int W = 520, H = 590, x0 = 60, y0 = 510, side = 420;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  auto px = [&](double x, double y) {
    return cv::Point(x0 + static_cast<int>(x * side), y0 - static_cast<int>(y * side));
  };
  const int bins = static_cast<int>(r.bins.size());
  int most = 1;
  for (const auto& b : r.bins) most = std::max(most, b.count);
  for (int i = 0; i < bins; ++i) {
    const auto& b = r.bins[i];
    // Light bars: the bin's share of detections; dark bars: its accuracy; red: the gap.
    cv::rectangle(img, px(b.lo, 0), px(b.hi, 0.25 * b.count / most), cv::Scalar(225, 225, 225),
                  cv::FILLED);
    if (b.count == 0) continue;
    cv::rectangle(img, px(b.lo + 0.005, 0), px(b.hi - 0.005, b.accuracy), cv::Scalar(170, 90, 30),
                  cv::FILLED);
    const double mid = 0.5 * (b.lo + b.hi);
    cv::rectangle(img, px(b.lo + 0.005, std::min(b.accuracy, mid)),
                  px(b.hi - 0.005, std::max(b.accuracy, mid)), cv::Scalar(60, 60, 220), 1);
  }
  cv::line(img, px(0, 0), px(1, 1), cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  cv::rectangle(img, px(0, 0), px(1, 1), cv::Scalar(0, 0, 0), 1);
  for (int t = 0; t <= 10; t += 2) {
    char buf[8];
    std::snprintf(buf, sizeof buf, "%.1f", t / 10.0);
    cv::putText(img, buf, px(t / 10.0, 0) + cv::Point(-10, 18), cv::FONT_HERSHEY_SIMPLEX, 0.4,
                cv::Scalar(0, 0, 0), 1);
    cv::putText(img, buf, px(0, t / 10.0) + cv::Point(-32, 4), cv::FONT_HERSHEY_SIMPLEX, 0.4,
                cv::Scalar(0, 0, 0), 1);
  }
  cv::putText(img, "score (predicted probability correct)", {x0 + 70, y0 + 40},
              cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1);
  cv::putText(img, "share correct", {8, y0 - side - 10}, cv::FONT_HERSHEY_SIMPLEX, 0.45,
              cv::Scalar(0, 0, 0), 1);
  char line[160];
  std::snprintf(line, sizeof line, "ECE %.3f over %d detections", r.ece, r.detections);
  cv::putText(img, title, {8, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1);
  cv::putText(img, line, {8, 44}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1);
  ColorImage out(W, H);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const cv::Vec3b p = img.at<cv::Vec3b>(v, u);
      out.at(u, v) = Rgb8{p[2], p[1], p[0]};
    }
  return out;
}

}  // namespace scenepose
