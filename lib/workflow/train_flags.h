// scenepose-train's short setting flags: every pipeline's PipelineKind::train_flags(), declared
// once each, and how a given flag (or `--set PIPELINE.KEY=VALUE`) becomes a JSON patch of one
// pipeline's settings (TrainOptions::settings).
#pragma once

#include <map>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "pipeline/pipeline_kind.h"
#include "workflow/trainer.h"

namespace scenepose {

/// One short flag and the pipelines that declare it, in the order of `kinds`.
struct TrainFlagEntry {
  std::string flag;
  bool is_switch = false;  ///< given without a value (TrainFlag::switch_value)
  std::string help;        ///< every declarer's own words, "midlevel: ...; hierarchical: ..."
  std::vector<std::pair<const PipelineKind*, PipelineKind::TrainFlag>> declared;
};

/// The flags of `kinds` (registry order), each once, in the order they are first declared.
/// INVALID_ARGUMENT when two pipelines declare one flag as a switch and as a value.
absl::StatusOr<std::vector<TrainFlagEntry>> TrainFlagsOf(
    const std::vector<const PipelineKind*>& kinds);

/// Writes the given flags (flag -> value as typed; a switch's value is ignored) and `sets`
/// (`PIPELINE.KEY[.KEY...]=VALUE`) into o->settings, a JSON patch per pipeline. A flag goes to
/// o->pipeline when that pipeline declares it, else to the first pipeline of o->also that does.
/// A value that is not JSON is a string. INVALID_ARGUMENT for an unknown flag, a flag no
/// trained pipeline declares, or a malformed --set.
absl::Status ApplyTrainFlags(const std::vector<TrainFlagEntry>& table,
                             const std::map<std::string, std::string>& given,
                             const std::vector<std::string>& sets,
                             TrainOptions* o);

}  // namespace scenepose
