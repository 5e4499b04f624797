#include "tool_common.h"

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "core/status_macros.h"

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
                                                          const std::string& default_set) {
  SP_ASSIGN_OR_RETURN(auto sources, DiscoverObjects(dir, units, default_set));
  std::vector<SynthObject> out;
  for (const auto& s : sources) {
    SP_ASSIGN_OR_RETURN(ModelGeometry g, LoadSource(s));
    SynthObject o;
    o.id = s.id;
    o.name = s.name;
    o.symmetries = s.symmetries;
    o.symmetry_axis = s.symmetry_axis;
    SP_ASSIGN_OR_RETURN(o.surface, BuildSurface(g, SurfaceOptions{}));
    if (g.is_mesh()) {
      o.mesh = std::move(g.mesh);
    } else {
      o.points = o.surface;  // oriented, so splats can be culled
    }
    out.push_back(std::move(o));
  }
  return out;
}

}  // namespace scenepose::tools
