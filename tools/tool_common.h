// Helpers shared by the offline tools: logging set-up and loading object folders.
#pragma once

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "synth/scene_generator.h"
#include "workflow/trainer.h"

namespace scenepose::tools {

/// Adds `--log-level` to `app`; call SetUpLogging after parsing.
void AddLogFlag(CLI::App& app, std::string* level);
/// One stderr logger for the binary, level trace|debug|info|warn|error|off.
void SetUpLogging(const std::string& name, const std::string& level);

/// Objects of a folder or procedural set (see DiscoverObjects) with their scanned surfaces,
/// ready to place in synthetic scenes.
absl::StatusOr<std::vector<SynthObject>> LoadSynthObjects(
    const std::string& dir,
    const std::string& units,
    const std::string& default_set = "all",
    PointNormals point_normals = PointNormals::kScan);

}  // namespace scenepose::tools
