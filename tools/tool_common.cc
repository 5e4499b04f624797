#include "tool_common.h"

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "core/status_macros.h"
#include "geometry/normals.h"
#include "render/rasterizer.h"

namespace scenepose::tools {

void AddLogFlag(CLI::App& app, std::string* level) {
  app.add_option("--log-level", *level, "trace|debug|info|warn|error|off")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}))
      ->capture_default_str();
}

void SetUpLogging(const std::string& name, const std::string& level) {
  auto logger = spdlog::stderr_color_mt(name);
  logger->set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ %n: %v");
  spdlog::set_default_logger(logger);
  spdlog::set_level(spdlog::level::from_str(level));
}

absl::StatusOr<std::vector<SynthObject>> LoadSynthObjects(const std::string& dir,
                                                          const std::string& units,
                                                          const std::string& default_set,
                                                          PointNormals point_normals) {
  SP_ASSIGN_OR_RETURN(auto sources, DiscoverObjects(dir, units, default_set));
  SurfaceOptions surface_options;
  surface_options.point_normals = point_normals;
  std::vector<SynthObject> out;
  for (const auto& s : sources) {
    SP_ASSIGN_OR_RETURN(ModelGeometry g, LoadSource(s));
    SynthObject o;
    o.id = s.id;
    o.name = s.name;
    o.symmetries = s.symmetries;
    o.symmetry_axis = s.symmetry_axis;
    SP_ASSIGN_OR_RETURN(o.surface, BuildSurface(g, surface_options));
    if (g.is_mesh()) {
      o.mesh = std::move(g.mesh);
    } else if (point_normals == PointNormals::kSensor && g.points.has_colors()) {
      // A coloured scan: render every point with its colour (textured training views), normals
      // towards the recording sensor.
      o.points = g.points;
      NormalOptions no;
      no.radius_m = std::max(3.0 * MedianSpacing(o.points.points), 0.005);
      SP_ASSIGN_OR_RETURN(o.points.normals, EstimateNormals(o.points.points, no, g.sensor_origin));
      KeepWithNormals(&o.points);
    } else {
      o.points = o.surface;  // oriented, so splats can be culled
    }
    out.push_back(std::move(o));
  }
  return out;
}

absl::StatusOr<std::optional<SupportWorkspaceOptions>> WorkspaceFlags::Resolve() const {
  if (workspace != "support") return std::optional<SupportWorkspaceOptions>();
  const absl::Status valid = support.Validate();
  if (!valid.ok()) return valid;
  return std::optional<SupportWorkspaceOptions>(support);
}

void AddWorkspaceFlags(CLI::App& app, WorkspaceFlags* f, const std::string& workspace_help) {
  app.add_option("--workspace", f->workspace,
                 workspace_help +
                     "none | support: keep only what stands on the dominant support plane (above "
                     "it, inside its outline plus --support-margin, below --support-max-height)")
      ->check(CLI::IsMember({"none", "support"}))
      ->capture_default_str();
  app.add_option("--support-margin", f->support.margin_m,
                 "support workspace: outline margin, metres")
      ->capture_default_str();
  app.add_option("--support-max-height", f->support.max_height_m,
                 "support workspace: highest point above the support, metres")
      ->capture_default_str();
}

}  // namespace scenepose::tools
