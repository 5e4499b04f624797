// What every PipelineKind does with its settings struct: defaults, parse + validate, write,
// all through the struct's JSON visitor (model/settings_json.h). Include from a pipeline's .cc
// after its Visit(Settings&, V&&); `Settings` needs Validate().
#pragma once

#include "core/status_macros.h"
#include "model/settings_json.h"
#include "pipeline/pipeline_kind.h"

namespace scenepose {

template <class Settings>
class KindWithSettings : public PipelineKind {
 public:
  nlohmann::json DefaultSettings() const override { return settings_json::ToJson(Settings()); }
  absl::StatusOr<nlohmann::json> CheckSettings(const nlohmann::json& j) const override {
    SP_ASSIGN_OR_RETURN(Settings s, Parse(j));
    return settings_json::ToJson(s);
  }
  /// Missing keys keep their defaults, unknown keys and invalid values are INVALID_ARGUMENT.
  static absl::StatusOr<Settings> Parse(const nlohmann::json& j) {
    auto s = settings_json::FromJson<Settings>(j);
    if (!s.ok()) return s.status();
    SP_RETURN_IF_ERROR(s->Validate());
    return s;
  }
};

}  // namespace scenepose
