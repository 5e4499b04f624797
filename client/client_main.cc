// scenepose-client: health | objects | info | reload | estimate | view | load against a scenepose
// server.
// Every call carries a deadline (--deadline-ms).
#include <grpcpp/grpcpp.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <thread>

#include "core/timing.h"
#include "estimate_flags.h"
#include "eval/model_points.h"
#include "eval/overlay.h"
#include "eval/pose_metric.h"
#include "frame_source.h"
#include "io/image_io.h"
#include "load.h"
#include "scenepose/v1/perception.grpc.pb.h"
#include "scenepose_client.h"
#include "view.h"
#include "wire/error_details.h"
#include "wire/frame_codec.h"

using namespace scenepose;
namespace v1 = ::scenepose::v1;
using nlohmann::json;

namespace {

std::unique_ptr<Client> ConnectOrExit(const ClientOptions& c) {
  auto client = Client::Connect(c);
  if (!client.ok()) {
    std::fprintf(stderr, "%s\n", client.status().ToString().c_str());
    std::exit(2);
  }
  return *std::move(client);
}

int Fail(const grpc::Status& s, const char* what) {
  std::fprintf(stderr, "%s failed: %s: %s\n", what, CodeName(s.error_code()),
               s.error_message().c_str());
  ErrorDetails d;
  if (ParseErrorDetails(s, &d)) {
    std::string meta;
    for (const auto& [k, v] : d.metadata) meta += " " + k + "=" + v;
    std::fprintf(
        stderr, "  reason %s%s%s%s\n", d.reason.c_str(), meta.c_str(),
        d.field.empty() ? "" : (" field=" + d.field).c_str(),
        d.retry_after_ms >= 0
            ? (" retry_after_ms=" + std::to_string(static_cast<int>(d.retry_after_ms))).c_str()
            : "");
  }
  return 1;
}

int RunHealth(const ClientOptions& c, const std::string& service, bool wait) {
  ClientOptions once = c;
  once.retries = 0;  // --wait polls instead
  once.deadline_ms = std::min(c.deadline_ms, 2000);
  auto client = ConnectOrExit(once);
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(c.deadline_ms);
  for (;;) {
    bool serving = false;
    const grpc::Status s = client->Health(service, &serving);
    if (serving || !wait || std::chrono::steady_clock::now() > until) {
      if (!s.ok()) return Fail(s, "health check");
      std::printf("%s\n", serving ? "SERVING" : "NOT_SERVING");
      return serving ? 0 : 3;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
}

int RunObjects(const ClientOptions& c) {
  auto client = ConnectOrExit(c);
  v1::ListObjectsResponse resp;
  const grpc::Status s = client->ListObjects(&resp);
  if (!s.ok()) return Fail(s, "ListObjects");
  std::printf("bundle %s\n%4s  %-16s %12s %8s\n", resp.bundle_id().c_str(), "id", "name",
              "diameter_m", "points");
  for (const auto& o : resp.objects()) {
    std::printf("%4d  %-16s %12.4f %8u\n", o.id(), o.name().c_str(), o.diameter_m(),
                o.model_points());
  }
  return 0;
}

int RunInfo(const ClientOptions& c) {
  auto client = ConnectOrExit(c);
  v1::ServerInfo info;
  const grpc::Status s = client->GetServerInfo(&info);
  if (!s.ok()) return Fail(s, "GetServerInfo");
  std::printf("%s", info.DebugString().c_str());
  return 0;
}

int RunReload(const ClientOptions& c, const std::string& models) {
  auto client = ConnectOrExit(c);
  v1::ReloadBundleResponse resp;
  const grpc::Status s = client->ReloadBundle(models, &resp);
  if (!s.ok()) return Fail(s, "ReloadBundle");
  std::printf("bundle %s version %s, generation %u, loaded in %.0f ms\n", resp.bundle_id().c_str(),
              resp.bundle_version().c_str(), resp.bundle_generation(), resp.load_ms());
  return 0;
}

/// One table block per frame: the detections (correct / wrong when there is ground truth),
/// then the ground truth nobody found.
void PrintFrameTable(FILE* out,
                     const SourceFrame& sf,
                     const v1::EstimateResponse& resp,
                     double ms,
                     const std::vector<Detection>& dets,
                     const std::optional<FrameMatch>& match,
                     const std::map<int, EvalModel>& models) {
  const std::string found = match ? ", " + std::to_string(match->tp) + "/" +
                                        std::to_string(match->gt) + " ground truth found"
                                  : "";
  std::fprintf(out, "frame %s: %d detections%s, %.0f ms (server compute %.0f ms)%s\n",
               resp.frame_id().c_str(), resp.detections_size(), found.c_str(), ms,
               resp.compute_ms(), resp.tracked() ? ", tracked" : "");
  for (size_t k = 0; k < dets.size(); ++k) {
    const auto& d = dets[k];
    const char* verdict = !match ? "" : match->matched_gt[k] >= 0 ? "correct" : "wrong";
    const Eigen::AngleAxisd aa(d.pose.rotation());
    const std::string inl = (d.inliers > 0 ? "  " + std::to_string(d.inliers) + " inliers" : "") +
                            (d.track_id > 0 ? "  track " + std::to_string(d.track_id) : "");
    std::fprintf(out,
                 "  %3d %-12s score %.2f (raw %.2f)  t = (%+.3f, %+.3f, %+.3f) m  R %.1f deg  fit "
                 "%.1f mm%s  %s\n",
                 d.object_id, d.object_name.c_str(), d.score, d.raw_score, d.pose.translation().x(),
                 d.pose.translation().y(), d.pose.translation().z(), aa.angle() * 180.0 / M_PI,
                 d.fit_error_m * 1e3, inl.c_str(), verdict);
  }
  if (resp.scene_views() > 0) {
    std::fprintf(out, "  scene after %u views: %d instances\n", resp.scene_views(),
                 resp.scene_instances_size());
    for (const auto& s : resp.scene_instances()) {
      const auto& t = s.pose_in_world().translation_m();
      std::fprintf(
          out, "    #%-4llu %3d %-12s p %.2f  world t = (%+.3f, %+.3f, %+.3f) m  from %d views\n",
          static_cast<unsigned long long>(s.id()), s.object_id(), s.object_name().c_str(),
          s.probability(), t.x(), t.y(), t.z(), s.views_size());
    }
  }
  if (!match) return;
  std::vector<char> matched(sf.gt.size(), 0);
  for (int g : match->matched_gt)
    if (g >= 0) matched[g] = 1;
  for (size_t g = 0; g < sf.gt.size(); ++g) {
    if (matched[g]) continue;
    const auto& gt = sf.gt[g];
    const auto it = models.find(gt.object_id);
    std::fprintf(out, "  %3d %-12s missed       t = (%+.3f, %+.3f, %+.3f) m  visible %.0f %%\n",
                 gt.object_id, it != models.end() ? it->second.name.c_str() : "?",
                 gt.pose.translation().x(), gt.pose.translation().y(), gt.pose.translation().z(),
                 100 * std::max(0.0, gt.visib_fract));
  }
}

/// One overlay PNG: `path` itself, or (several frames) `path`/SCENE_IMAGE.png.
absl::Status WriteOverlay(const std::string& path,
                          bool many,
                          const SourceFrame& sf,
                          const std::vector<Detection>& dets,
                          const std::optional<FrameMatch>& match,
                          const std::map<int, EvalModel>& models) {
  const std::vector<OverlayItem> items = OverlayItemsFor(sf, dets, match);
  auto img = DrawOverlay(sf.frame, items, models);
  if (!img.ok()) return img.status();
  std::string file = path;
  if (many || std::filesystem::is_directory(path)) {
    std::filesystem::create_directories(path);
    file = (std::filesystem::path(path) /
            (BopId(std::max(0, sf.scene_id)) + "_" + BopId(std::max(0, sf.im_id)) + ".png"))
               .string();
  }
  return WriteColorPng(file, *img);
}

// An --stream estimate call: the frames read before it opens, when each was written, and the
// thread writing them.
struct StreamedFrames {
  std::unique_ptr<Client::Stream> stream;
  std::thread writer;
  std::vector<SteadyTime> sent;
  std::vector<SourceFrame> frames;
};

// --stream: reads every frame of the source, then opens one StreamEstimate call and starts the
// thread that writes them as fast as flow control lets it; 2 when a frame cannot be read.
int StartStream(Client& client,
                const ClientOptions& c,
                const EstimateFlags& f,
                const FrameSource& source,
                StreamedFrames* s) {
  std::vector<v1::EstimateRequest> reqs(source.size());
  for (size_t i = 0; i < source.size(); ++i) {
    if (auto st = ReadRequest(source, i, f, &s->frames[i], &reqs[i]); !st.ok()) {
      std::fprintf(stderr, "%s\n", st.ToString().c_str());
      return 2;
    }
  }
  s->stream =
      client.OpenStream(c.deadline_ms * static_cast<int>(std::max<size_t>(1, source.size())));
  // `s` outlives the thread: RunEstimate joins it before `s` goes.
  s->writer = std::thread([s, reqs = std::move(reqs)] {
    for (size_t i = 0; i < reqs.size(); ++i) {
      s->sent[i] = Now();
      if (!s->stream->Write(reqs[i])) break;
    }
    s->stream->WritesDone();
  });
  return 0;
}

// What an estimate run gathers over its answers: the CSV rows, the latencies and the match
// counts against the ground truth.
struct EstimateTally {
  std::vector<BopResult> csv_rows;
  std::vector<double> latencies;
  PrecisionRecall pr;
  bool evaluated = false;
};

// One OK answer: counted in the tally (matched when there is ground truth), then printed as
// JSON, drawn as an overlay and written to the table as the flags ask.
void TakeAnswer(const EstimateFlags& f,
                bool many,
                const SourceFrame& sf,
                const v1::EstimateResponse& resp,
                double ms,
                const std::map<int, EvalModel>& eval_models,
                const std::map<int, std::vector<Vec3f>>& eval_points,
                FILE* table,
                EstimateTally* t) {
  t->latencies.push_back(ms);
  std::vector<Detection> dets;
  for (const auto& d : resp.detections()) dets.push_back(DetectionFromProto(d));
  std::optional<FrameMatch> match;
  if (sf.has_gt && !eval_points.empty()) {
    match = MatchFrame(dets, sf.gt, eval_points);
    t->pr.Add(*match);
    t->evaluated = true;
  }
  if (f.json) std::printf("%s\n", FrameJson(sf, resp, ms, match).dump().c_str());
  if (!f.overlay.empty()) {
    if (auto s = WriteOverlay(f.overlay, many, sf, dets, match, eval_models); !s.ok()) {
      std::fprintf(stderr, "overlay: %s\n", s.ToString().c_str());
    }
  }
  PrintFrameTable(table, sf, resp, ms, dets, match, eval_models);
  for (const auto& d : dets)
    t->csv_rows.push_back({sf.scene_id, sf.im_id, d.object_id, d.score, d.pose, ms / 1e3});
}

// Writes --csv and prints the summary line of an estimate run; 2 when the CSV cannot be
// written.
int FinishEstimate(const EstimateFlags& f, EstimateTally* t, FILE* table) {
  if (!f.csv.empty()) {
    if (auto s = WriteBopResultsCsv(f.csv, t->csv_rows); !s.ok()) {
      std::fprintf(stderr, "%s\n", s.ToString().c_str());
      return 2;
    }
  }
  std::vector<double>& latencies = t->latencies;
  std::sort(latencies.begin(), latencies.end());
  const double median = latencies.empty() ? 0.0 : latencies[latencies.size() / 2];
  if (t->evaluated) {
    std::fprintf(table,
                 "%s: %d/%d poses correct, precision %.3f, recall %.3f, median %.0f ms/frame\n",
                 f.label.c_str(), t->pr.tp, t->pr.gt, t->pr.precision(), t->pr.recall(), median);
  } else {
    std::fprintf(table, "%s: %zu frames, median %.0f ms/frame (no ground truth)\n", f.label.c_str(),
                 latencies.size(), median);
  }
  return 0;
}

int RunEstimate(const ClientOptions& c, const EstimateFlags& f) {
  auto source = OpenSource(f);
  if (!source.ok()) {
    std::fprintf(stderr, "%s\n", source.status().ToString().c_str());
    return 2;
  }
  const std::map<int, EvalModel> eval_models = LoadOverlayModels(f, *source, "estimate");
  const std::map<int, std::vector<Vec3f>> eval_points = PointsOf(eval_models);
  if (f.track && !f.stream) {
    std::fprintf(
        stderr,
        "--track needs --stream (a tracking stream carries its tracks from frame to frame)\n");
    return 2;
  }
  if (f.fuse && !f.stream) {
    std::fprintf(stderr,
                 "--fuse needs --stream (a fusing stream builds one scene from its frames)\n");
    return 2;
  }
  auto client = ConnectOrExit(c);
  if (int rc = CheckWithServer(client.get(), f); rc != 0) return rc;
  // --stream: every frame on one StreamEstimate call, written by a second thread as fast as
  // flow control lets it; the answers come back in order.
  StreamedFrames streamed;
  streamed.sent.resize(source->size());
  streamed.frames.resize(source->size());
  if (f.stream) {
    if (int rc = StartStream(*client, c, f, *source, &streamed); rc != 0) return rc;
  }
  const std::unique_ptr<Client::Stream>& stream = streamed.stream;
  EstimateTally tally;
  FILE* table = f.json ? stderr : stdout;
  for (size_t i = 0; i < source->size(); ++i) {
    SourceFrame sf;
    v1::EstimateResponse resp;
    double ms = 0;
    if (stream) {
      if (!stream->Read(&resp)) break;
      ms = MsSince(streamed.sent[i]);
      sf = std::move(streamed.frames[i]);
      if (resp.frame_status() != v1::EstimateResponse::FRAME_STATUS_OK) {
        std::fprintf(table, "frame %s: %s%s%s\n", resp.frame_id().c_str(),
                     resp.frame_status() == v1::EstimateResponse::FRAME_STATUS_SKIPPED ? "skipped"
                                                                                       : "error ",
                     resp.error_code() ? CodeName(resp.error_code()) : "",
                     resp.error_message().empty() ? "" : (": " + resp.error_message()).c_str());
        continue;
      }
    } else {
      v1::EstimateRequest req;
      if (auto st = ReadRequest(*source, i, f, &sf, &req); !st.ok()) {
        std::fprintf(stderr, "%s\n", st.ToString().c_str());
        return 2;
      }
      const SteadyTime t0 = Now();
      const grpc::Status s = client->Estimate(req, &resp);
      ms = MsSince(t0);
      if (!s.ok()) return Fail(s, "Estimate");
    }
    TakeAnswer(f, source->size() > 1, sf, resp, ms, eval_models, eval_points, table, &tally);
  }
  if (stream) {
    streamed.writer.join();
    v1::EstimateResponse extra;
    while (stream->Read(&extra)) {
    }
    if (const grpc::Status s = stream->Finish(); !s.ok()) return Fail(s, "StreamEstimate");
  }
  return FinishEstimate(f, &tally, table);
}

struct LoadFlags {
  LoadOptions options;
  std::vector<int> sweep;
  std::string json, csv;
};

void PrintLoadLine(FILE* out, const LoadReport& r) {
  std::string errors, served;
  for (const auto& [name, n] : r.errors) errors += ", " + name + " " + std::to_string(n);
  if (r.served_by.size() > 1) {
    served = " (served by";
    for (const auto& [id, n] : r.served_by) served += " " + id + " " + std::to_string(n);
    served += ")";
  }
  char what[64];
  if (r.rate > 0) {
    std::snprintf(what, sizeof what, "rate %.1f/s", r.rate);
  } else {
    std::snprintf(what, sizeof what, "concurrency %d", r.concurrency);
  }
  std::fprintf(out,
               "%s: %ld requests, %ld OK%s%s in %.1f s, %.2f OK/s; latency ms p50 %.1f p90 %.1f "
               "p95 %.1f p99 %.1f "
               "max %.1f; server queue p50 %.1f p99 %.1f, compute p50 %.1f p99 %.1f\n",
               what, static_cast<long>(r.requests), static_cast<long>(r.ok), served.c_str(),
               errors.c_str(), r.duration_s, r.throughput_rps, r.latency_ms.p50, r.latency_ms.p90,
               r.latency_ms.p95, r.latency_ms.p99, r.latency_ms.max, r.server_queue_ms.p50,
               r.server_queue_ms.p99, r.server_compute_ms.p50, r.server_compute_ms.p99);
}

int RunLoadCommand(const ClientOptions& c, const EstimateFlags& f, LoadFlags lf) {
  lf.options.deadline_ms = c.deadline_ms;
  if (const std::string bad = lf.options.Validate(); !bad.empty()) {
    std::fprintf(stderr, "load: %s\n", bad.c_str());
    return 2;
  }
  for (int s : lf.sweep) {
    if (s < 1) {
      std::fprintf(stderr, "load: --sweep levels must be >= 1\n");
      return 2;
    }
  }
  auto source = OpenSource(f);
  if (!source.ok()) {
    std::fprintf(stderr, "%s\n", source.status().ToString().c_str());
    return 2;
  }
  // Every frame is decoded and encoded once, before anything is timed.
  std::vector<v1::EstimateRequest> requests;
  for (size_t i = 0; i < source->size(); ++i) {
    SourceFrame unused;
    requests.emplace_back();
    if (auto st = ReadRequest(*source, i, f, &unused, &requests.back()); !st.ok()) {
      std::fprintf(stderr, "%s\n", st.ToString().c_str());
      return 2;
    }
  }
  ClientOptions once = c;
  once.retries = 0;  // a load test counts UNAVAILABLE instead of hiding it
  auto client = ConnectOrExit(once);
  if (int rc = CheckWithServer(client.get(), f); rc != 0) return rc;
  std::vector<LoadReport> reports;
  std::vector<int> levels = lf.sweep;
  if (levels.empty()) levels.push_back(lf.options.concurrency);
  for (int level : levels) {
    LoadOptions o = lf.options;
    if (!lf.sweep.empty()) o.concurrency = level, o.rate = 0;
    reports.push_back(RunLoad(*client, requests, o));
    PrintLoadLine(stdout, reports.back());
    std::fflush(stdout);
  }
  if (!lf.json.empty()) {
    std::ofstream out(lf.json);
    if (reports.size() == 1) {
      out << reports[0].ToJson() << "\n";
    } else {
      json sweep = json::array();
      for (const auto& r : reports) sweep.push_back(json::parse(r.ToJson()));
      out << json{{"sweep", sweep}}.dump(2) << "\n";
    }
    if (!out) {
      std::fprintf(stderr, "cannot write %s\n", lf.json.c_str());
      return 2;
    }
  }
  if (!lf.csv.empty()) {
    std::ofstream out(lf.csv);
    out << "concurrency,rate,requests,ok,errors,duration_s,throughput_rps,latency_p50_ms,latency_"
           "p90_ms,"
           "latency_p95_ms,latency_p99_ms,latency_max_ms,queue_p50_ms,queue_p99_ms,compute_p50_ms,"
           "compute_p99_ms\n";
    for (const auto& r : reports) {
      out << r.concurrency << "," << r.rate << "," << r.requests << "," << r.ok << ","
          << (r.requests - r.ok) << "," << r.duration_s << "," << r.throughput_rps << ","
          << r.latency_ms.p50 << "," << r.latency_ms.p90 << "," << r.latency_ms.p95 << ","
          << r.latency_ms.p99 << "," << r.latency_ms.max << "," << r.server_queue_ms.p50 << ","
          << r.server_queue_ms.p99 << "," << r.server_compute_ms.p50 << ","
          << r.server_compute_ms.p99 << "\n";
    }
    if (!out) {
      std::fprintf(stderr, "cannot write %s\n", lf.csv.c_str());
      return 2;
    }
  }
  return 0;
}

// Every flag of the client: the connection's, and each subcommand's (with the subcommands
// and the option main needs after parsing).
struct ClientFlags {
  ClientOptions c;
  std::string service;  // health
  bool wait = false;
  std::string reload_models;
  EstimateFlags f;   // estimate
  EstimateFlags vf;  // view
  ViewFlags vv;
  EstimateFlags lfr;  // load: frames and request options
  LoadFlags lf;
  CLI::App* health = nullptr;
  CLI::App* reload = nullptr;
  CLI::App* view = nullptr;
  CLI::App* load = nullptr;
  CLI::Option* duration = nullptr;
};

// Declares the flags of the connection every subcommand uses.
void AddConnectionFlags(CLI::App& app, ClientOptions* c) {
  app.add_option(
         "--server", c->server,
         "server HOST:PORT; several as HOST:PORT,HOST:PORT or dns:///NAME:PORT (round-robin)")
      ->capture_default_str();
  app.add_option("--deadline-ms", c->deadline_ms, "deadline of every call, milliseconds")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--max-message-mb", c->max_message_mb, "largest message, MiB")
      ->capture_default_str();
  app.add_option("--retries", c->retries, "retries of a call answered UNAVAILABLE (not for load)")
      ->check(CLI::Range(0, 20))
      ->capture_default_str();
  app.add_option("--tls-ca", c->tls_ca_file,
                 "TLS: CA certificate (PEM) of the server; without it, plaintext")
      ->check(CLI::ExistingFile);
  app.add_option("--tls-cert", c->tls_cert_file, "mutual TLS: this client's certificate (PEM)")
      ->check(CLI::ExistingFile);
  app.add_option("--tls-key", c->tls_key_file, "mutual TLS: this client's key (PEM)")
      ->check(CLI::ExistingFile);
  app.add_option("--tls-server-name", c->tls_server_name,
                 "name expected in the server's certificate");
  app.add_option("--token-file", c->token_file,
                 "bearer token file (sent as authorization: Bearer ...)")
      ->check(CLI::ExistingFile);
  app.add_option("--request-id", c->request_id, "x-request-id of the calls");
}

// Declares the health, objects, info and reload subcommands.
void AddServerCommands(CLI::App& app, ClientFlags* cf) {
  cf->health = app.add_subcommand("health", "grpc.health.v1 Check; exit 0 when SERVING");
  cf->health->add_option("--service", cf->service, "service name ('' = the whole server)");
  cf->health->add_flag("--wait", cf->wait, "poll until SERVING or the deadline passes");
  app.add_subcommand("objects", "list the bundle's objects");
  app.add_subcommand("info", "print GetServerInfo");
  cf->reload =
      app.add_subcommand("reload", "Admin.ReloadBundle: load the bundle again and swap it in");
  cf->reload->add_option("--models", cf->reload_models,
                         "another bundle folder on the server (default: its own)");
}

// Declares the estimate subcommand.
void AddEstimateCommand(CLI::App& app, EstimateFlags* f) {
  auto* est = app.add_subcommand("estimate", "send frames and print poses");
  AddFrameOptions(est, f);
  AddRequestOptions(est, f);
  est->add_option("--overlay", f->overlay, "write overlay PNGs: a FILE for one frame, else a DIR");
  est->add_option("--overlay-models", f->overlay_models,
                  "BOP models/ folder to draw (default: the dataset's)");
  est->add_flag("--labels", f->labels, "ask for the label image");
  est->add_flag("--stream", f->stream, "send every frame on one StreamEstimate call");
  est->add_flag("--newest-only", f->newest_only,
                "with --stream: the server may skip frames it cannot keep up with");
  est->add_flag(
      "--track", f->track,
      "with --stream: track (detections of one frame seed the next; each carries a track id)");
  est->add_flag(
      "--fuse", f->fuse,
      "with --stream: fuse the frames (each with its camera pose: a BOP dataset's or --frames "
      "folder's "
      "scene_camera.json cam_R_w2c / cam_t_w2c) into one scene of instances in the world frame");
  est->add_option("--track-full-every", f->track_full_every,
                  "with --track: a full detection every N frames (0: the server's default, 10)");
  est->add_option("--csv", f->csv, "write BOP results CSV here");
  est->add_flag("--json", f->json, "one JSON object per frame on stdout (table on stderr)");
  est->add_option("--summary-label", f->label, "first word of the summary line")
      ->capture_default_str();
}

// Declares the view subcommand.
void AddViewCommand(CLI::App& app, ClientFlags* cf) {
  EstimateFlags& vf = cf->vf;
  ViewFlags& vv = cf->vv;
  auto* view = cf->view = app.add_subcommand(
      "view", "stream frames to the server and show the answers live on a web page");
  AddFrameOptions(view, &vf);
  AddRequestOptions(view, &vf);
  view->add_option("--listen", vv.listen,
                   "HOST:PORT of the page (loopback unless you say otherwise)")
      ->capture_default_str();
  view->add_option("--fps", vv.fps,
                   "frames sent per second at most (0: as fast as they are answered)")
      ->capture_default_str();
  view->add_flag("--once", vv.once,
                 "one pass over the frames, then keep showing the last (default: loop)");
  view->add_flag("--track", vf.track, "a tracking stream (each detection carries a track id)");
  view->add_flag("--fuse", vf.fuse,
                 "a fusing stream (frames with camera poses): the scene's instances are listed and "
                 "drawn on each frame");
  view->add_option("--track-full-every", vf.track_full_every,
                   "with --track: a full detection every N frames (0: the server's default, 10)");
  view->add_option("--overlay-models", vf.overlay_models,
                   "BOP models/ folder to draw (default: the dataset's)");
  view->add_option("--jpeg-quality", vv.jpeg_quality, "of the frames on the page, 1..100")
      ->capture_default_str();
}

// Declares the load subcommand.
void AddLoadCommand(CLI::App& app, ClientFlags* cf) {
  EstimateFlags& lfr = cf->lfr;
  LoadFlags& lf = cf->lf;
  auto* load = cf->load =
      app.add_subcommand("load",
                         "load test: closed loop (--concurrency) or open loop (--rate), "
                         "throughput, latency quantiles, status counts");
  load->add_option("--dataset", lfr.dataset,
                   "BOP root or split folder; its frames are sent round-robin")
      ->required();
  load->add_option("--split", lfr.split, "split of a BOP root");
  load->add_option("--scene", lfr.scene, "only this scene id");
  load->add_option("--pipeline", lfr.pipeline, "pipeline (default: the server's)");
  load->add_option("--registration", lfr.registration,
                   "one of the pipeline's registrations (scenepose-client info lists them; "
                   "default: the pipeline's)");
  load->add_option("--color-encoding", lfr.color_encoding, "png | jpeg | raw | none")
      ->check(CLI::IsMember({"png", "jpeg", "raw", "none"}))
      ->capture_default_str();
  load->add_option("--concurrency", lf.options.concurrency, "closed loop: requests in flight")
      ->capture_default_str();
  load->add_option("--rate", lf.options.rate,
                   "open loop: requests per second (instead of --concurrency)");
  load->add_flag("--poisson", lf.options.poisson, "open loop: Poisson arrivals");
  cf->duration = load->add_option("--duration", lf.options.duration_s,
                                  "timed phase, seconds (with --requests: a bound only when given)")
                     ->capture_default_str();
  load->add_option("--requests", lf.options.requests,
                   "stop after this many counted requests (0: by --duration)");
  load->add_option("--warmup", lf.options.warmup_s, "seconds sent but not counted")
      ->capture_default_str();
  load->add_option("--sweep", lf.sweep,
                   "closed-loop phases at these concurrency levels, e.g. 1,2,4,8")
      ->delimiter(',');
  load->add_option("--seed", lf.options.seed, "seed of Poisson arrivals")->capture_default_str();
  load->add_flag("--stream", lf.options.stream,
                 "StreamEstimate: --concurrency streams with a frame in flight each, or with "
                 "--rate one stream "
                 "written on the schedule");
  load->add_flag("--newest-only", lf.options.newest_only,
                 "with --stream: frames the server may skip (counted SKIPPED)");
  load->add_flag("--track", lf.options.track,
                 "with --stream: tracking streams (EstimateRequest.track)");
  load->add_option("--track-full-every", lf.options.track_full_every,
                   "with --track: a full detection every N frames (0: the server's default, 10)");
  load->add_option("--json", lf.json, "write the report (with --sweep: {\"sweep\": [...]}) here");
  load->add_option("--csv", lf.csv, "one row per phase here");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"scenepose-client: talk to a scenepose server"};
  ClientFlags cf;
  const ClientOptions& c = cf.c;
  AddConnectionFlags(app, &cf.c);
  app.require_subcommand(1);
  AddServerCommands(app, &cf);
  AddEstimateCommand(app, &cf.f);
  AddViewCommand(app, &cf);
  AddLoadCommand(app, &cf);
  CLI11_PARSE(app, argc, argv);

  if (*cf.health) return RunHealth(c, cf.service, cf.wait);
  // --requests N alone runs until N are counted, however long they take; the default
  // duration bounds it only when --duration is given too.
  if (cf.lf.options.requests > 0 && cf.duration->count() == 0) cf.lf.options.duration_s = 0;
  if (*cf.load) return RunLoadCommand(c, cf.lfr, cf.lf);
  if (*cf.view) return RunView(c, cf.vf, cf.vv);
  if (app.got_subcommand("objects")) return RunObjects(c);
  if (app.got_subcommand("info")) return RunInfo(c);
  if (*cf.reload) return RunReload(c, cf.reload_models);
  return RunEstimate(c, cf.f);
}
