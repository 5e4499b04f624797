// The pipelines of this build: the registry's table (registry.cc, one line per pipeline) and
// loading a bundle with it. The interface a pipeline implements is pipeline/pipeline_kind.h.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "model/model_bundle.h"
#include "pipeline/pipeline_kind.h"

namespace scenepose {

/// Every pipeline of this build, dependencies before their dependants (pipelines/registry.cc).
const std::vector<const PipelineKind*>& RegisteredPipelines();
/// nullptr when no pipeline has that name.
const PipelineKind* FindPipelineKind(const std::string& name);
/// The registered names, comma-separated (for error messages and --help).
std::string RegisteredPipelineNames();
/// Each registered pipeline's registrations, "baseline: B | GB | GO; ..." (for --help).
std::string RegisteredRegistrations();

/// ModelBundle::Load with the registered pipelines: every entry of the manifest's
/// "pipelines" is loaded by the pipeline of that name; an unknown name is INVALID_ARGUMENT.
absl::StatusOr<std::shared_ptr<const ModelBundle>> LoadBundle(const std::string& dir,
                                                              const BundleLoadOptions& o = {});

}  // namespace scenepose
