// scenepose-client view: streams frames to a server (StreamEstimate) and serves a page on
// loopback that shows each answer as it comes: the overlay (the eval's), the label image, a
// table of detections, the server's stage timings and the latency of the last 100 frames;
// pause / step, a score threshold, and with ground truth correct / wrong / missed as in the
// eval. The page is plain HTML + JavaScript (client/view/),
// compiled in; frames go to it as JPEG (/frame.jpg), everything else as JSON (/state),
// polled. Closing the page stops nothing: the stream runs until the command is stopped.
#pragma once

#include <string>

#include "estimate_flags.h"
#include "scenepose_client.h"

namespace scenepose {

struct ViewFlags {
  std::string listen = "127.0.0.1:8080";  ///< HOST:PORT of the page (loopback by default)
  double fps = 5.0;                       ///< frames sent per second at most; 0 = as answered
  bool once = false;      ///< one pass over the frames, then keep serving the last (default: loop)
  int jpeg_quality = 85;  ///< of /frame.jpg, 1..100
};

/// Runs until SIGINT / SIGTERM. Returns the exit code: 0 when stopped, 2 for bad flags, no
/// frames or a port that cannot be bound; server and stream errors are shown on the page
/// (and logged) and the stream is opened again, they do not end the command.
int RunView(const ClientOptions& c, const EstimateFlags& f, const ViewFlags& v);

}  // namespace scenepose
