#include "io/pcd_check.h"

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <vector>

#include "absl/strings/str_cat.h"

namespace scenepose {
namespace {

constexpr size_t kMaxHeaderBytes = 1 << 16;

std::vector<std::string> Words(const std::string& line) {
  std::istringstream is(line);
  std::vector<std::string> w;
  for (std::string s; is >> s;) w.push_back(s);
  return w;
}

bool ToInt(const std::string& s, long long* v) {
  char* end = nullptr;
  *v = std::strtoll(s.c_str(), &end, 10);
  return end != s.c_str() && *end == '\0';
}

}  // namespace

absl::Status CheckPcdFile(const std::string& path) {
  auto bad = [&](const std::string& why) { return absl::InvalidArgumentError(path + ": " + why); };
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError("cannot open " + path);
  std::map<std::string, std::vector<std::string>> h;
  std::string line;
  size_t header_bytes = 0;
  while (std::getline(in, line)) {
    header_bytes += line.size() + 1;
    if (header_bytes > kMaxHeaderBytes) return bad("PCD header too long or missing DATA line");
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> w = Words(line);
    if (w.empty()) continue;
    const std::string key = w[0];
    w.erase(w.begin());
    h[key] = w;
    if (key == "DATA") break;
  }
  for (const char* key : {"FIELDS", "SIZE", "TYPE", "WIDTH", "DATA"}) {
    if (!h.count(key) || h[key].empty()) return bad(absl::StrCat("PCD header has no ", key, " line"));
  }
  const size_t n = h["FIELDS"].size();
  if (h["SIZE"].size() != n || h["TYPE"].size() != n || (h.count("COUNT") && h["COUNT"].size() != n)) {
    return bad("PCD header: FIELDS, SIZE, TYPE and COUNT disagree in length");
  }
  long long point_step = 0;
  for (size_t i = 0; i < n; ++i) {
    long long size = 0, count = 1;
    if (!ToInt(h["SIZE"][i], &size) || (size != 1 && size != 2 && size != 4 && size != 8)) {
      return bad("PCD header: SIZE must be 1, 2, 4 or 8");
    }
    const std::string& type = h["TYPE"][i];
    if (type != "F" && type != "I" && type != "U") return bad("PCD header: TYPE must be F, I or U");
    if (h.count("COUNT") && (!ToInt(h["COUNT"][i], &count) || count < 1 || count > 1 << 20)) {
      return bad("PCD header: COUNT must be >= 1");
    }
    point_step += size * count;
  }
  long long width = 0, height = 1, points = 0;
  if (!ToInt(h["WIDTH"][0], &width) || width < 0) return bad("PCD header: bad WIDTH");
  if (h.count("HEIGHT") && (!ToInt(h["HEIGHT"][0], &height) || height < 1)) return bad("PCD header: bad HEIGHT");
  if (width > (1ll << 31) / height) return bad("PCD header: WIDTH x HEIGHT too large");
  points = width * height;
  if (h.count("POINTS")) {
    long long stated = 0;
    if (!ToInt(h["POINTS"][0], &stated) || stated != points) {
      return bad("PCD header: POINTS differs from WIDTH x HEIGHT");
    }
  }
  if (points == 0) return bad("PCD file has no points");
  const std::string data = h["DATA"][0];
  std::error_code ec;
  const auto file_size = static_cast<long long>(std::filesystem::file_size(path, ec));
  if (ec) return bad("cannot stat the file");
  if (data == "ascii") return absl::OkStatus();
  if (data == "binary") {
    if (file_size < static_cast<long long>(header_bytes) + points * point_step) {
      return bad(absl::StrCat("PCD binary data truncated: ", file_size - header_bytes, " bytes for ",
                              points, " points of ", point_step, " bytes"));
    }
    return absl::OkStatus();
  }
  if (data == "binary_compressed") {
    uint32_t sizes[2] = {0, 0};
    if (!in.read(reinterpret_cast<char*>(sizes), sizeof sizes)) return bad("PCD compressed data truncated");
    if (sizes[1] != static_cast<uint64_t>(points * point_step)) {
      return bad("PCD compressed data: uncompressed size disagrees with the header");
    }
    if (file_size < static_cast<long long>(header_bytes) + 8 + sizes[0]) {
      return bad("PCD compressed data truncated");
    }
    return absl::OkStatus();
  }
  return bad("PCD header: DATA must be ascii, binary or binary_compressed");
}

}  // namespace scenepose
