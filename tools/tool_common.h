// Helpers shared by the offline tools (and the server's command line): logging set-up, loading
// object folders, and the workspace flags of scenepose-server and scenepose-eval.
#pragma once

#include <CLI/CLI.hpp>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "geometry/support_workspace.h"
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

/// --workspace none | support, --support-margin, --support-max-height (scenepose-server's
/// request default, scenepose-eval's run), with SupportWorkspaceOptions' defaults.
struct WorkspaceFlags {
  std::string workspace = "none";
  SupportWorkspaceOptions support;
  /// The support workspace when --workspace support, else none; INVALID_ARGUMENT for a bad
  /// margin or height.
  absl::StatusOr<std::optional<SupportWorkspaceOptions>> Resolve() const;
};
/// Declares the three flags; `workspace_help` opens --workspace's help ("for requests that ask
/// for none: ").
void AddWorkspaceFlags(CLI::App& app, WorkspaceFlags* f, const std::string& workspace_help = "");

}  // namespace scenepose::tools
