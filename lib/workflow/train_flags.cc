#include "workflow/train_flags.h"

#include <algorithm>
#include <iterator>
#include <nlohmann/json.hpp>

#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"

namespace scenepose {

absl::StatusOr<std::vector<TrainFlagEntry>> TrainFlagsOf(
    const std::vector<const PipelineKind*>& kinds) {
  std::vector<TrainFlagEntry> table;
  for (const PipelineKind* k : kinds) {
    for (const PipelineKind::TrainFlag& tf : k->train_flags()) {
      auto it = std::find_if(table.begin(), table.end(),
                             [&](const TrainFlagEntry& e) { return e.flag == tf.flag; });
      const bool is_switch = !tf.switch_value.empty();
      if (it == table.end()) {
        table.push_back({tf.flag, is_switch, "", {}});
        it = std::prev(table.end());
      } else if (it->is_switch != is_switch) {
        return absl::InvalidArgumentError(tf.flag + " is a switch of one pipeline and takes a " +
                                          "value in another (" + k->name() + ")");
      }
      it->help += (it->help.empty() ? "" : "; ") + k->name() + ": " + tf.help;
      it->declared.emplace_back(k, tf);
    }
  }
  return table;
}

namespace {

// The declaration a given flag goes to: o.pipeline's, else the first trained pipeline's.
absl::StatusOr<const std::pair<const PipelineKind*, PipelineKind::TrainFlag>*> Route(
    const TrainFlagEntry& e, const TrainOptions& o) {
  auto trained = [&](const std::string& name) {
    return name == o.pipeline || std::find(o.also.begin(), o.also.end(), name) != o.also.end();
  };
  auto it = std::find_if(e.declared.begin(), e.declared.end(),
                         [&](const auto& d) { return d.first->name() == o.pipeline; });
  if (it == e.declared.end())
    it = std::find_if(e.declared.begin(), e.declared.end(),
                      [&](const auto& d) { return trained(d.first->name()); });
  if (it != e.declared.end()) return &*it;
  std::vector<std::string> names;
  for (const auto& d : e.declared) names.push_back(d.first->name());
  return absl::InvalidArgumentError(e.flag + " is a setting of " + absl::StrJoin(names, ", ") +
                                    ", not of pipeline " + o.pipeline);
}

}  // namespace

absl::Status ApplyTrainFlags(const std::vector<TrainFlagEntry>& table,
                             const std::map<std::string, std::string>& given,
                             const std::vector<std::string>& sets,
                             TrainOptions* o) {
  std::map<std::string, nlohmann::json> patches;
  auto put = [&](const std::string& pipeline, const std::string& path, const std::string& text) {
    nlohmann::json value = nlohmann::json::parse(text, nullptr, false);
    if (value.is_discarded()) value = text;  // a bare word: a string setting
    nlohmann::json* at = &patches[pipeline];
    for (const auto& key : absl::StrSplit(path, '.')) at = &(*at)[std::string(key)];
    *at = value;
  };
  for (const auto& g : given) {
    const std::string& flag = g.first;  // a plain name: C++17 lambdas cannot capture bindings
    if (std::none_of(table.begin(), table.end(),
                     [&](const TrainFlagEntry& e) { return e.flag == flag; }))
      return absl::InvalidArgumentError("unknown setting flag " + flag);
  }
  for (const TrainFlagEntry& e : table) {  // declaration order, as the flags were applied
    const auto g = given.find(e.flag);
    if (g == given.end()) continue;
    auto to = Route(e, *o);
    if (!to.ok()) return to.status();
    const PipelineKind::TrainFlag& tf = (*to)->second;
    put((*to)->first->name(), tf.path, e.is_switch ? tf.switch_value : g->second);
  }
  for (const std::string& s : sets) {
    const size_t eq = s.find('='), dot = s.find('.');
    if (eq == std::string::npos || dot == std::string::npos || dot > eq)
      return absl::InvalidArgumentError("--set " + s + ": expected PIPELINE.KEY[.KEY...]=VALUE");
    put(s.substr(0, dot), s.substr(dot + 1, eq - dot - 1), s.substr(eq + 1));
  }
  for (const auto& [pipeline, patch] : patches) o->settings[pipeline] = patch.dump();
  return absl::OkStatus();
}

}  // namespace scenepose
