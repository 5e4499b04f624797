// A structural check of PCD files before PCL parses them. PCL 1.13's PCDReader crashes
// (SIGSEGV in PCDReader::read) on a file whose header has no FIELDS line, e.g. a one-line
// text file; this check refuses such files, and truncated binary data, with a clear error.
#pragma once

#include <string>

#include "absl/status/status.h"

namespace scenepose {

/// OK when the header is complete and consistent (FIELDS / SIZE / TYPE / COUNT agree,
/// WIDTH x HEIGHT = POINTS, DATA ascii | binary | binary_compressed) and binary data is not
/// shorter than the header says. INVALID_ARGUMENT otherwise, naming the problem.
absl::Status CheckPcdFile(const std::string& path);

}  // namespace scenepose
