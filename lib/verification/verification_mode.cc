// The verification mode's names on their own, so the request decoding path
// (proto/wire/pipeline_codec.cc, the request fuzz target) parses them without the verifier.
#include "verification/verifier.h"

namespace scenepose {

absl::StatusOr<VerificationMode> ParseVerificationMode(const std::string& name) {
  if (name == "none") return VerificationMode::kNone;
  if (name == "local") return VerificationMode::kLocal;
  if (name == "global") return VerificationMode::kGlobal;
  if (name == "pcl-go") return VerificationMode::kPclGo;
  if (name == "pcl-papazov") return VerificationMode::kPclPapazov;
  return absl::InvalidArgumentError("unknown verification '" + name +
                                    "'; expected none, local, global, pcl-go or pcl-papazov");
}

std::string VerificationModeName(VerificationMode m) {
  switch (m) {
    case VerificationMode::kNone:
      return "none";
    case VerificationMode::kLocal:
      return "local";
    case VerificationMode::kPclGo:
      return "pcl-go";
    case VerificationMode::kPclPapazov:
      return "pcl-papazov";
    default:
      return "global";
  }
}

}  // namespace scenepose
