// ServerInfo's vocabulary of each pipeline, apart from pipeline_codec.cc: it reads the loaded
// pipelines (Pipeline::Find), which the request-decoding path (and its fuzz target) does not link.
#include "pipeline/pipeline_kind.h"
#include "wire/pipeline_codec.h"

namespace scenepose {

void VocabularyToProto(const Pipeline& pipeline, pb::ServerInfo* out) {
  for (const std::string& name : pipeline.bundle().pipelines()) {
    const LoadedPipeline* p = pipeline.Find(name);
    if (p == nullptr) continue;
    pb::PipelineVocabulary* v = out->add_pipeline_vocabulary();
    v->set_name(name);
    v->set_summary(p->kind().summary());
    for (const std::string& r : p->kind().registrations()) v->add_registrations(r);
    for (SegmentationChoice s : p->kind().segmentations())
      if (s != SegmentationChoice::kGroundTruth) v->add_segmentations(SegmentationName(s));
    for (const std::string& r : pipeline.RecognizerNames(name)) v->add_recognizers(r);
  }
}

}  // namespace scenepose
