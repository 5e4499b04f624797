// LoadBundle: the registry's PipelineLoader for ModelBundle::Load.
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "pipelines/registry.h"

namespace scenepose {

const PipelineKind* FindPipelineKind(const std::string& name) {
  for (const PipelineKind* k : RegisteredPipelines())
    if (k->name() == name) return k;
  return nullptr;
}

std::string RegisteredPipelineNames() {
  std::vector<std::string> names;
  for (const PipelineKind* k : RegisteredPipelines()) names.push_back(k->name());
  return absl::StrJoin(names, ", ");
}

std::string RegisteredRegistrations() {
  std::vector<std::string> parts;
  for (const PipelineKind* k : RegisteredPipelines()) {
    const std::vector<std::string> r = k->registrations();
    if (!r.empty()) parts.push_back(k->name() + ": " + absl::StrJoin(r, " | "));
  }
  return absl::StrJoin(parts, "; ");
}

namespace {

absl::StatusOr<LoadedPipelines> LoadRegistered(const nlohmann::json& pipelines,
                                               const ModelBundle& bundle,
                                               const BundleLoadOptions& o) {
  for (const auto& [name, unused] : pipelines.items()) {
    if (FindPipelineKind(name) == nullptr) {
      return absl::InvalidArgumentError(absl::StrCat("manifest.json: pipelines.", name,
                                                     ": no such pipeline in this build (",
                                                     RegisteredPipelineNames(), ")"));
    }
  }
  LoadedPipelines loaded;
  for (const PipelineKind* kind : RegisteredPipelines()) {
    const std::string name = kind->name();
    if (!pipelines.contains(name)) continue;
    nlohmann::json settings = pipelines[name];
    if (settings.is_object()) settings.erase("training");  // a record of the training run
    LoadedPipelines deps;
    for (const std::string& d : kind->depends_on()) {
      auto it = loaded.find(d);
      if (it == loaded.end()) {
        return absl::InvalidArgumentError(
            absl::StrCat("manifest.json: pipelines.", name, " needs pipelines.", d));
      }
      deps.insert(*it);
    }
    auto p = kind->Load(settings, bundle, deps, o);
    if (!p.ok())
      return absl::Status(p.status().code(),
                          absl::StrCat(name, " pipeline: ", p.status().message()));
    loaded.emplace(name, std::move(*p));
  }
  return loaded;
}

}  // namespace

absl::StatusOr<std::shared_ptr<const ModelBundle>> LoadBundle(const std::string& dir,
                                                              const BundleLoadOptions& o) {
  return ModelBundle::Load(dir, LoadRegistered, o);
}

}  // namespace scenepose
