// scenepose-server as a process: refuses a broken bundle at start-up naming the file, and on
// SIGTERM finishes the request in flight and exits 0.
#include <fcntl.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <condition_variable>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <mutex>
#include <thread>

#include "grpc/health/v1/health.grpc.pb.h"
#include "scenepose/v1/perception.grpc.pb.h"
#include "server_test_support.h"
#include "time_scale.h"

namespace scenepose {
namespace {
namespace fs = std::filesystem;
namespace v1 = ::scenepose::v1;

struct Child {
  pid_t pid = -1;
  fs::path log;
};

Child Spawn(const std::vector<std::string>& args, const fs::path& log) {
  Child c;
  c.log = log;
  c.pid = fork();
  if (c.pid == 0) {
    const int fd = ::open(log.c_str(), O_CREAT | O_WRONLY | O_TRUNC, 0644);
    dup2(fd, 1);
    dup2(fd, 2);
    std::vector<char*> argv;
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  return c;
}

int Wait(pid_t pid, int timeout_s) {
  for (int i = 0; i < timeout_s * 10; ++i) {
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid)
      return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  kill(pid, SIGKILL);
  waitpid(pid, nullptr, 0);
  return -1;
}

std::string Slurp(const fs::path& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// The port a server writes to its --port-file, once written (0 after 30 s without).
int WaitForPort(const fs::path& port_file) {
  int port = 0;
  for (int i = 0; i < testing::ScaledPolls(300) && port == 0; ++i) {
    std::ifstream(port_file) >> port;
    if (port == 0) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return port;
}

// The status of one callback-API call, once it has arrived.
struct PendingCall {
  std::function<void(grpc::Status)> Done() {
    return [this](grpc::Status s) {
      std::lock_guard<std::mutex> lock(mu);
      status = std::move(s);
      done = true;
      cv.notify_all();
    };
  }
  grpc::Status Wait() {
    std::unique_lock<std::mutex> lock(mu);
    cv.wait(lock, [this] { return done; });
    return status;
  }
  std::mutex mu;
  std::condition_variable cv;
  bool done = false;
  grpc::Status status;
};

class ServerProcessTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ =
        new fs::path(fs::temp_directory_path() / ("scenepose_proc_" + std::to_string(::getpid())));
    fs::remove_all(*root_);
    bundle_ = new std::string(testing::TrainProceduralBundle(*root_));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
    delete bundle_;
  }
  static std::string Binary() { return std::string(SCENEPOSE_BIN_DIR) + "/scenepose-server"; }
  static fs::path* root_;
  static std::string* bundle_;
};
fs::path* ServerProcessTest::root_ = nullptr;
std::string* ServerProcessTest::bundle_ = nullptr;

TEST_F(ServerProcessTest, RefusesABrokenBundleNamingTheFile) {
  const fs::path broken = *root_ / "broken";
  fs::copy(*bundle_, broken, fs::copy_options::recursive);
  fs::remove(broken / "models" / "obj_000002.ply");
  Child c = Spawn({Binary(), "--models", broken.string(), "--listen", "127.0.0.1:0"},
                  *root_ / "broken.log");
  EXPECT_EQ(Wait(c.pid, 60), 1);
  const std::string log = Slurp(c.log);
  EXPECT_NE(log.find("obj_000002.ply"), std::string::npos) << log;
}

TEST_F(ServerProcessTest, ReadsAConfigFileAndPrintsTheEffectiveConfiguration) {
  const fs::path config = *root_ / "server.toml";
  std::ofstream(config) << "workers = 3\nqueue = 5\nlisten = \"127.0.0.1:0\"\n";
  const fs::path port_file = *root_ / "config_port";
  // The command line overrides the file (queue 7, not 5).
  Child c = Spawn({Binary(), "--config", config.string(), "--models", *bundle_, "--queue", "7",
                   "--port-file", port_file.string(), "--summary-seconds", "0.5"},
                  *root_ / "config.log");
  std::string log;
  for (int i = 0; i < testing::ScaledPolls(300) && log.find("Estimate calls") == std::string::npos;
       ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    log = Slurp(c.log);
  }
  kill(c.pid, SIGTERM);
  EXPECT_EQ(Wait(c.pid, 60), 0);
  log = Slurp(c.log);
  EXPECT_NE(log.find("configuration: "), std::string::npos) << log;
  EXPECT_NE(log.find("workers=3"), std::string::npos) << log;
  EXPECT_NE(log.find("queue=7"), std::string::npos) << log;
  EXPECT_NE(log.find("SERVING: 3 workers"), std::string::npos) << log;
  EXPECT_NE(log.find("queue 7"), std::string::npos) << log;
  // The periodic summary line (no calls in this period).
  EXPECT_NE(
      log.find(
          "last 0.5 s: 0 Estimate calls / stream frames; compute p50 0 ms, p99 0 ms; queue 0 / 7"),
      std::string::npos)
      << log;
  // An unknown key in the file is refused.
  std::ofstream(config) << "wrokers = 3\n";
  Child bad = Spawn({Binary(), "--config", config.string(), "--models", *bundle_},
                    *root_ / "bad_config.log");
  EXPECT_NE(Wait(bad.pid, 60), 0);
  EXPECT_NE(Slurp(bad.log).find("wrokers"), std::string::npos) << Slurp(bad.log);
}

// Runs a command line, returns its exit code and (in *out) what it printed.
int RunCommand(const std::string& cmd, std::string* out) {
  const fs::path capture =
      fs::temp_directory_path() / ("scenepose_cmd_" + std::to_string(::getpid()));
  const int rc = std::system((cmd + " > '" + capture.string() + "' 2>&1").c_str());
  *out = Slurp(capture);
  fs::remove(capture);
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

TEST_F(ServerProcessTest, TlsTokenAndMetricsFlagsWorkThroughBothCommandLines) {
  const fs::path certs = *root_ / "certs";
  testing::MakeCertificates(certs);
  const fs::path token = *root_ / "token";
  std::ofstream(token) << "tok-5ecret-value\n";
  const fs::path port_file = *root_ / "tls_port", metrics_file = *root_ / "tls_metrics_port";
  Child c = Spawn({Binary(), "--models", *bundle_, "--listen", "127.0.0.1:0", "--port-file",
                   port_file.string(), "--tls-cert", (certs / "server.crt").string(), "--tls-key",
                   (certs / "server.key").string(), "--auth-token-file", token.string(),
                   "--metrics-listen", "127.0.0.1:0", "--metrics-port-file", metrics_file.string()},
                  *root_ / "tls.log");
  for (int i = 0;
       i < testing::ScaledPolls(300) && !(fs::exists(port_file) && fs::file_size(port_file) > 0);
       ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const std::string port = std::to_string(std::stoi(Slurp(port_file)));
  const std::string client = std::string(SCENEPOSE_BIN_DIR) +
                             "/scenepose-client --server localhost:" + port + " --tls-ca " +
                             (certs / "ca.crt").string();
  std::string out;
  ASSERT_EQ(RunCommand(client + " --deadline-ms 30000 health --wait", &out), 0) << out;
  EXPECT_EQ(RunCommand(client + " --token-file " + token.string() + " info", &out), 0) << out;
  EXPECT_NE(out.find("bundle_id: \"itest\""), std::string::npos) << out;
  EXPECT_EQ(RunCommand(client + " info", &out), 1) << out;
  EXPECT_NE(out.find("UNAUTHENTICATED"), std::string::npos) << out;
  EXPECT_NE(out.find("reason MISSING_TOKEN"), std::string::npos) << out;
  // Plaintext against the TLS port fails.
  EXPECT_EQ(RunCommand(std::string(SCENEPOSE_BIN_DIR) + "/scenepose-client --server 127.0.0.1:" +
                           port + " --retries 0 --deadline-ms 3000 info",
                       &out),
            1)
      << out;
  const std::string page = testing::HttpGet(std::stoi(Slurp(metrics_file)), "/metrics");
  EXPECT_NE(page.find("scenepose_requests_total{code=\"OK\",method=\"GetServerInfo\"} 1"),
            std::string::npos)
      << page;
  EXPECT_NE(
      page.find("scenepose_requests_total{code=\"UNAUTHENTICATED\",method=\"GetServerInfo\"} 1"),
      std::string::npos)
      << page;
  kill(c.pid, SIGTERM);
  EXPECT_EQ(Wait(c.pid, 60), 0);
  const std::string log = Slurp(c.log);
  EXPECT_NE(log.find("TLS, bearer token"), std::string::npos) << log;
  EXPECT_EQ(log.find("tok-5ecret-value"), std::string::npos) << "the token must never be logged";
  // Half a key pair is refused before anything starts.
  Child half =
      Spawn({Binary(), "--models", *bundle_, "--tls-cert", (certs / "server.crt").string()},
            *root_ / "half.log");
  EXPECT_EQ(Wait(half.pid, 60), 2);
  EXPECT_NE(Slurp(half.log).find("--tls-cert and --tls-key go together"), std::string::npos)
      << Slurp(half.log);
}

TEST_F(ServerProcessTest, SighupReloadsTheBundleAndKeepsTheOldOneWhenTheNewOneIsBroken) {
  const fs::path copy = *root_ / "reload_bundle";
  fs::remove_all(copy);
  fs::copy(*bundle_, copy, fs::copy_options::recursive);
  const fs::path port_file = *root_ / "reload_port";
  Child c = Spawn({Binary(), "--models", copy.string(), "--listen", "127.0.0.1:0", "--port-file",
                   port_file.string()},
                  *root_ / "reload.log");
  const int port = WaitForPort(port_file);
  ASSERT_GT(port, 0) << Slurp(c.log);
  auto stub = v1::Perception::NewStub(
      grpc::CreateChannel("127.0.0.1:" + std::to_string(port), grpc::InsecureChannelCredentials()));
  auto version = [&]() {
    grpc::ClientContext ctx;
    ctx.set_deadline(testing::DeadlineIn(std::chrono::seconds(2)));
    v1::ServerInfo info;
    return stub->GetServerInfo(&ctx, {}, &info).ok() ? info.bundle_version() : std::string();
  };
  auto wait_for = [&](const std::string& want) {
    for (int i = 0; i < testing::ScaledPolls(300); ++i) {
      if (version() == want) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    return false;
  };
  auto set_manifest = [&](const std::string& from, const std::string& to) {
    std::ifstream in(copy / "manifest.json");
    std::string text((std::istreambuf_iterator<char>(in)), {});
    const auto at = text.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    text.replace(at, from.size(), to);
    std::ofstream(copy / "manifest.json") << text;
  };
  std::string v1_version;
  for (int i = 0; i < testing::ScaledPolls(300) && v1_version.empty(); ++i) {
    v1_version = version();
    if (v1_version.empty()) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_FALSE(v1_version.empty()) << Slurp(c.log);
  set_manifest("\"version\": \"" + v1_version + "\"", "\"version\": \"reloaded-2\"");
  kill(c.pid, SIGHUP);
  EXPECT_TRUE(wait_for("reloaded-2")) << Slurp(c.log);
  // A broken bundle is refused and the one serving stays.
  set_manifest("\"objects\"", "\"objcets\"");
  kill(c.pid, SIGHUP);
  std::string log;
  for (int i = 0; i < testing::ScaledPolls(300) && log.find("reload refused") == std::string::npos;
       ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    log = Slurp(c.log);
  }
  EXPECT_NE(log.find("reload refused, still serving the previous bundle"), std::string::npos)
      << log;
  EXPECT_EQ(version(), "reloaded-2");
  kill(c.pid, SIGTERM);
  EXPECT_EQ(Wait(c.pid, 60), 0);
}

TEST_F(ServerProcessTest, SigtermDrainsTheRequestInFlightAndExitsZero) {
  const fs::path port_file = *root_ / "port";
  Child c = Spawn({Binary(), "--models", *bundle_, "--listen", "127.0.0.1:0", "--port-file",
                   port_file.string(), "--workers", "1"},
                  *root_ / "server.log");
  const int port = WaitForPort(port_file);
  ASSERT_GT(port, 0) << Slurp(c.log);
  auto channel =
      grpc::CreateChannel("127.0.0.1:" + std::to_string(port), grpc::InsecureChannelCredentials());
  auto health = grpc::health::v1::Health::NewStub(channel);
  bool serving = false;
  for (int i = 0; i < testing::ScaledPolls(300) && !serving; ++i) {
    grpc::ClientContext ctx;
    ctx.set_deadline(testing::DeadlineIn(std::chrono::seconds(2)));
    grpc::health::v1::HealthCheckResponse r;
    serving = health->Check(&ctx, {}, &r).ok() &&
              r.status() == grpc::health::v1::HealthCheckResponse::SERVING;
    if (!serving) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_TRUE(serving) << Slurp(c.log);

  const auto objects = testing::ProceduralSynthObjects();
  const v1::EstimateRequest req =
      testing::RequestFor(testing::RenderScene(objects, 8).frame, "last");
  auto stub = v1::Perception::NewStub(channel);
  grpc::ClientContext ctx;
  ctx.set_deadline(testing::DeadlineIn(std::chrono::seconds(60)));
  v1::EstimateResponse resp;
  PendingCall call;
  stub->async()->Estimate(&ctx, &req, &resp, call.Done());
  std::this_thread::sleep_for(std::chrono::milliseconds(50));  // let it reach the worker
  ASSERT_EQ(kill(c.pid, SIGTERM), 0);
  const grpc::Status status = call.Wait();
  EXPECT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(resp.frame_id(), "last");
  EXPECT_EQ(Wait(c.pid, 60), 0) << Slurp(c.log);
  EXPECT_NE(Slurp(c.log).find("stopped"), std::string::npos);
}

// A reload that never finishes (its manifest is a FIFO nobody writes) must not hold up SIGTERM:
// the Admin call is answered UNAVAILABLE and the process exits 0 at once. (Before issue 13 the
// reload was awaited, and the process did not exit.)
TEST_F(ServerProcessTest, SigtermDuringAReloadThatNeverEndsExitsPromptly) {
  const fs::path stuck = *root_ / "stuck_bundle";
  fs::remove_all(stuck);
  fs::create_directories(stuck);
  ASSERT_EQ(mkfifo((stuck / "manifest.json").c_str(), 0644), 0);
  const fs::path port_file = *root_ / "stuck_port";
  Child c = Spawn({Binary(), "--models", *bundle_, "--listen", "127.0.0.1:0", "--port-file",
                   port_file.string(), "--admin-insecure-loopback", "--drain-seconds", "30"},
                  *root_ / "stuck.log");
  const int port = WaitForPort(port_file);
  ASSERT_GT(port, 0) << Slurp(c.log);
  auto channel =
      grpc::CreateChannel("127.0.0.1:" + std::to_string(port), grpc::InsecureChannelCredentials());
  auto info = v1::Perception::NewStub(channel);
  bool serving = false;
  for (int i = 0; i < testing::ScaledPolls(300) && !serving; ++i) {
    grpc::ClientContext ctx;
    ctx.set_deadline(testing::DeadlineIn(std::chrono::seconds(2)));
    v1::ServerInfo si;
    serving = info->GetServerInfo(&ctx, {}, &si).ok() && si.bundle_generation() == 1;
    if (!serving) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_TRUE(serving) << Slurp(c.log);
  auto admin = v1::Admin::NewStub(channel);
  grpc::ClientContext ctx;
  ctx.set_deadline(testing::DeadlineIn(std::chrono::seconds(120)));
  v1::ReloadBundleRequest req;
  req.set_models_dir(stuck.string());
  v1::ReloadBundleResponse resp;
  PendingCall call;
  admin->async()->ReloadBundle(&ctx, &req, &resp, call.Done());
  std::string log;
  for (int i = 0; i < testing::ScaledPolls(100) &&
                  log.find("Admin.ReloadBundle: loading") == std::string::npos;
       ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    log = Slurp(c.log);
  }
  ASSERT_NE(log.find("Admin.ReloadBundle: loading"), std::string::npos) << log;
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(kill(c.pid, SIGTERM), 0);
  EXPECT_EQ(Wait(c.pid, 10), 0) << Slurp(c.log);
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const grpc::Status status = call.Wait();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE) << status.error_message();
  EXPECT_NE(Slurp(c.log).find("abandoned"), std::string::npos) << Slurp(c.log);
  std::printf("exit %.2f s after SIGTERM\n", took);
  fs::remove_all(stuck);
}

}  // namespace
}  // namespace scenepose
