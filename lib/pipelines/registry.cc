// The pipelines of this build, one line each; a pipeline's dependencies come before it.
#include "pipelines/registry.h"

#include "pipelines/baseline/baseline.h"
#include "pipelines/hierarchical/hierarchical_pipeline.h"
#include "pipelines/midlevel/midlevel_pipeline.h"
#include "pipelines/textured/textured_pipeline.h"

namespace scenepose {

const std::vector<const PipelineKind*>& RegisteredPipelines() {
  static const std::vector<const PipelineKind*> kinds = {
      BaselineKind(),
      MidlevelKind(),
      TexturedKind(),
      HierarchicalKind(),
  };
  return kinds;
}

}  // namespace scenepose
