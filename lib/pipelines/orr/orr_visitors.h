// JSON visitors (model/settings_json.h) of the ObjRecRANSAC pipelines' shared settings.
// Include from .cc files only.
#pragma once

#include "pipeline/option_visitors.h"
#include "pipelines/orr/orr.h"
#include "pipelines/orr/rounds.h"

namespace scenepose {

template <class V>
void Visit(PpfSettings& o, V&& v) {
  v("models_dir", o.models_dir);
  v.Object("model", o.model);
  v.Object("search", o.search);
}
template <class V>
void Visit(StrategyOptions& o, V&& v) {
  v("t_d_m", o.t_d_m);
  v("max_rounds", o.max_rounds);
  v("max_explained_fraction", o.max_explained_fraction);
  v("go_reuse_detections", o.go_reuse_detections);
}

template <class V>
void Visit(OrrSettings& o, V&& v) {
  v("label_tolerance_m", o.label_tolerance_m);
  v.Enum("recognizer", o.recognizer, ParseRecognizer, RecognizerName);
  v.Object("preprocess", o.preprocess);
  v.Object("model_library", o.library);
  v.Object("orr", o.orr);
  v.Object("pcl", o.pcl);
  v.Object("strategy", o.strategy);
  v.Object("ppf", o.ppf);
}

}  // namespace scenepose
