// Shared set-up for the loopback integration tests: a trained bundle of the procedural
// objects and rendered frames, encoded as wire requests; throw-away TLS certificates; an HTTP
// GET for the metrics endpoint.
#pragma once

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include "test_support.h"
#include "wire/pipeline_codec.h"

namespace scenepose::testing {

inline RenderedFrame RenderScene(const std::vector<SynthObject>& objects, uint64_t seed) {
  SceneGeneratorOptions so;
  so.seed = seed;
  so.frames = 1;
  so.sensor.depth_noise_at_1m = 0.0015;
  auto s = GenerateScene(objects, so);
  EXPECT_TRUE(s.ok());
  auto f = RenderSceneFrame(objects, *s, 0, so);
  EXPECT_TRUE(f.ok());
  return *f;
}

// A CA, a server certificate for localhost / 127.0.0.1 and a client certificate, made by
// openssl in `dir`.
inline void MakeCertificates(const std::filesystem::path& dir) {
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "server.ext")
      << "subjectAltName=DNS:localhost,IP:127.0.0.1\nextendedKeyUsage=serverAuth\n";
  std::ofstream(dir / "client.ext") << "extendedKeyUsage=clientAuth\n";
  const std::string d = dir.string();
  const std::string key = " -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes ";
  const std::string cmd =
      "cd '" + d + "' && (openssl req -x509" + key +
      "-keyout ca.key -out ca.crt -days 2 -subj /CN=scenepose-test-ca" + " && openssl req" + key +
      "-keyout server.key -out server.csr -subj /CN=localhost" +
      " && openssl x509 -req -in server.csr -CA ca.crt -CAkey ca.key -CAcreateserial -days 2 "
      "-extfile server.ext" +
      " -out server.crt && openssl req" + key +
      "-keyout client.key -out client.csr -subj /CN=robot-1" +
      " && openssl x509 -req -in client.csr -CA ca.crt -CAkey ca.key -CAcreateserial -days 2 "
      "-extfile client.ext" +
      " -out client.crt && openssl req -x509" + key +
      "-keyout other.key -out other.crt -days 2 -subj /CN=stranger" + ") >/dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
}

// GET /metrics over a plain socket (HTTP/1.0, the whole answer).
inline std::string HttpGet(int port, const std::string& path) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    ::close(fd);
    return "";
  }
  const std::string req = "GET " + path + " HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n";
  if (::write(fd, req.data(), req.size()) != static_cast<ssize_t>(req.size())) {
    ::close(fd);
    return "";
  }
  std::string out;
  char buf[4096];
  for (ssize_t n; (n = ::read(fd, buf, sizeof buf)) > 0;) out.append(buf, static_cast<size_t>(n));
  ::close(fd);
  return out;
}

inline ::scenepose::v1::EstimateRequest RequestFor(const Frame& frame, const std::string& id) {
  ::scenepose::v1::EstimateRequest req;
  Frame f = frame;
  f.frame_id = id;
  f.timestamp_s = 1765000000.25;
  EXPECT_TRUE(FrameToProto(f, FrameEncoding{}, req.mutable_frame()).ok());
  return req;
}

}  // namespace scenepose::testing
