#include "verification/global_selection.h"

#include <algorithm>
#include <cstdint>

namespace scenepose {
namespace {

/// The pixel state of the active set and the cost changes of toggling one hypothesis.
class State {
 public:
  State(const std::vector<const HypothesisEvidence*>& h, size_t pixels, const SelectionOptions& o)
      : h_(h), o_(o), explained_(pixels, 0), clutter_(pixels, 0), active_(h.size(), 0) {}

  double AddGain(size_t i) const {
    const HypothesisEvidence& h = *h_[i];
    double g = h.weight * static_cast<double>(h.inliers.size()) -
               o_.outlier_weight * h.features.violation_px;
    for (int p : h.inliers) {
      if (explained_[p] > 0) {
        g -= o_.duplicity_weight;
      } else if (clutter_[p] > 0) {
        g += o_.clutter_weight;  // no longer unexplained clutter
      }
    }
    for (int p : h.clutter)
      if (clutter_[p] == 0 && explained_[p] == 0) g -= o_.clutter_weight;
    return g;
  }
  double RemoveGain(size_t i) const {
    const HypothesisEvidence& h = *h_[i];
    double g = -h.weight * static_cast<double>(h.inliers.size()) +
               o_.outlier_weight * h.features.violation_px;
    for (int p : h.inliers) {
      if (explained_[p] > 1) {
        g += o_.duplicity_weight;
      } else if (clutter_[p] > 0) {
        g -= o_.clutter_weight;  // becomes unexplained clutter
      }
    }
    for (int p : h.clutter)
      if (clutter_[p] == 1 && explained_[p] == 0) g += o_.clutter_weight;
    return g;
  }
  void Toggle(size_t i) {
    const int d = active_[i] ? -1 : 1;
    active_[i] = !active_[i];
    for (int p : h_[i]->inliers) explained_[p] = static_cast<uint16_t>(explained_[p] + d);
    for (int p : h_[i]->clutter) clutter_[p] = static_cast<uint16_t>(clutter_[p] + d);
  }
  bool active(size_t i) const { return active_[i] != 0; }
  double Gain(size_t i) const { return active(i) ? RemoveGain(i) : AddGain(i); }

 private:
  const std::vector<const HypothesisEvidence*>& h_;
  const SelectionOptions& o_;
  std::vector<uint16_t> explained_, clutter_;
  std::vector<uint8_t> active_;
};

}  // namespace

absl::Status SelectionOptions::Validate() const {
  if (outlier_weight < 0 || clutter_weight < 0 || duplicity_weight < 0)
    return absl::InvalidArgumentError("selection: weights must be >= 0");
  if (max_moves < 1) return absl::InvalidArgumentError("selection: max_moves must be >= 1");
  return absl::OkStatus();
}

SelectionResult SelectHypotheses(const std::vector<const HypothesisEvidence*>& h,
                                 size_t pixels,
                                 const SelectionOptions& o) {
  SelectionResult out;
  State s(h, pixels, o);
  constexpr double kEps = 1e-9;
  // Single toggles (additions first: they are the greedy phase), best first, ties by index.
  auto best_toggle = [&](double* gain) {
    int best = -1;
    *gain = kEps;
    for (size_t i = 0; i < h.size(); ++i) {
      const double g = s.Gain(i);
      if (g > *gain) *gain = g, best = static_cast<int>(i);
    }
    return best;
  };
  while (out.moves < o.max_moves) {
    double gain;
    const int i = best_toggle(&gain);
    if (i >= 0) {
      s.Toggle(i);
      out.cost += gain;
      ++out.moves;
      continue;
    }
    // No single toggle helps: try swapping an active hypothesis for an inactive one.
    double best_gain = kEps;
    int best_out = -1, best_in = -1;
    for (size_t a = 0; a < h.size(); ++a) {
      if (!s.active(a)) continue;
      const double g_remove = s.RemoveGain(a);
      s.Toggle(a);
      for (size_t b = 0; b < h.size(); ++b) {
        if (b == a || s.active(b)) continue;
        const double g = g_remove + s.AddGain(b);
        if (g > best_gain)
          best_gain = g, best_out = static_cast<int>(a), best_in = static_cast<int>(b);
      }
      s.Toggle(a);
    }
    if (best_out < 0) break;
    s.Toggle(best_out);
    s.Toggle(best_in);
    out.cost += best_gain;
    ++out.moves;
  }
  for (size_t i = 0; i < h.size(); ++i)
    if (s.active(i)) out.kept.push_back(static_cast<int>(i));
  return out;
}

}  // namespace scenepose
