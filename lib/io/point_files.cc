#include "io/point_files.h"

#include <lzf.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "point records are kept little endian, as the host's");

namespace scenepose {
namespace {

constexpr size_t kMaxHeaderBytes = 1 << 16;
constexpr uint64_t kMaxPoints = 1ull << 31;

std::vector<std::string> Words(const std::string& line) {
  std::istringstream is(line);
  std::vector<std::string> w;
  for (std::string s; is >> s;) w.push_back(s);
  return w;
}

bool ToInt(const std::string& s, long long* v) { return absl::SimpleAtoi(s, v); }

absl::Status Bad(const std::string& path, const std::string& why) {
  return absl::InvalidArgumentError(path + ": " + why);
}

absl::StatusOr<std::string> ReadAll(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    return absl::NotFoundError("file not found: " + path);
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError("cannot open " + path);
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) return absl::NotFoundError("cannot read the size of " + path);
  std::string bytes(static_cast<size_t>(size), '\0');
  if (!in.read(bytes.data(), static_cast<std::streamsize>(size)))
    return absl::InvalidArgumentError(path + ": read failed");
  return bytes;
}

/// Splits the header lines off `bytes` up to and including the line whose first word is
/// `last` ("DATA" / "end_header"); `*body` is the offset after it.
absl::StatusOr<std::vector<std::string>> HeaderLines(const std::string& bytes,
                                                     const std::string& last,
                                                     const std::string& path,
                                                     size_t* body) {
  std::vector<std::string> lines;
  size_t pos = 0;
  while (pos < bytes.size() && pos < kMaxHeaderBytes) {
    size_t end = bytes.find('\n', pos);
    if (end == std::string::npos) end = bytes.size();
    std::string line = bytes.substr(pos, end - pos);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    pos = end + 1;
    lines.push_back(line);
    const std::vector<std::string> w = Words(line);
    if (!w.empty() && w[0] == last) {
      *body = std::min(pos, bytes.size());
      return lines;
    }
  }
  return Bad(path, "header too long or without its " + last + " line");
}

void StoreValue(uint8_t* dst, char type, int size, double v) {
  switch (type) {
    case 'F':
      if (size == 4) {
        const float x = static_cast<float>(v);
        std::memcpy(dst, &x, 4);
      } else {
        std::memcpy(dst, &v, 8);
      }
      return;
    case 'I': {
      // Clamped first: an ASCII value beyond int64 made the cast undefined (model_fuzz).
      const int64_t x = std::isfinite(v) ? static_cast<int64_t>(std::clamp(v, -9.2e18, 9.2e18)) : 0;
      std::memcpy(dst, &x, size);  // little endian: the low bytes
      return;
    }
    default: {
      const uint64_t x = std::isfinite(v) && v > 0 ? static_cast<uint64_t>(std::min(v, 1.8e19)) : 0;
      std::memcpy(dst, &x, size);
      return;
    }
  }
}

double ScalarValue(char type, int size, const uint8_t* p) {
  switch (type) {
    case 'F':
      if (size == 4) {
        float v;
        std::memcpy(&v, p, 4);
        return v;
      } else {
        double v;
        std::memcpy(&v, p, 8);
        return v;
      }
    case 'I': {
      int64_t v = 0;
      std::memcpy(&v, p, size);
      const int shift = 64 - 8 * size;  // sign-extend the low bytes
      return static_cast<double>(
          shift > 0 ? static_cast<int64_t>(static_cast<uint64_t>(v) << shift) >> shift : v);
    }
    default: {
      uint64_t v = 0;
      std::memcpy(&v, p, size);
      return static_cast<double>(v);
    }
  }
}

bool IsPackedColour(const PointField& f) {
  return (f.name == "rgb" || f.name == "rgba") && f.size == 4;
}

}  // namespace

const PointField* PointTable::Find(const std::string& name) const {
  for (const auto& f : fields)
    if (f.name == name) return &f;
  return nullptr;
}

double PointTable::Get(const PointField& f, size_t i, int k) const {
  return ScalarValue(f.type, f.size,
                     data.data() + i * point_step + f.offset + static_cast<size_t>(k) * f.size);
}

uint32_t PointTable::Bits32(const PointField& f, size_t i) const {
  uint32_t v = 0;
  std::memcpy(&v, data.data() + i * point_step + f.offset, std::min(f.size, 4));
  return v;
}

const PointField* PointTable::PackedColour() const {
  for (const char* name : {"rgb", "rgba"}) {
    const PointField* f = Find(name);
    if (f != nullptr && f->size == 4) return f;
  }
  return nullptr;
}

Rgb8 PointTable::Colour(const PointField& f, size_t i) const {
  const uint32_t c = Bits32(f, i);
  return Rgb8{static_cast<uint8_t>(c >> 16), static_cast<uint8_t>(c >> 8), static_cast<uint8_t>(c)};
}

void PointTable::AddField(const std::string& name, char type, int size, int count) {
  fields.push_back({name, type, size, count, point_step});
  point_step += static_cast<size_t>(size) * count;
}

// --- PCD -------------------------------------------------------------------------------------

namespace {

using PcdHeader = std::map<std::string, std::vector<std::string>>;

// The PCD header lines as keyword -> values, with the required keywords checked.
absl::StatusOr<PcdHeader> ParsePcdHeader(const std::vector<std::string>& lines,
                                         const std::string& path) {
  PcdHeader h;
  for (const std::string& line : lines) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> w = Words(line);
    if (w.empty()) continue;
    const std::string key = w[0];
    w.erase(w.begin());
    h[key] = w;
  }
  for (const char* key : {"FIELDS", "SIZE", "TYPE", "WIDTH", "DATA"}) {
    if (!h.count(key) || h[key].empty())
      return Bad(path, absl::StrCat("PCD header has no ", key, " line"));
  }
  const size_t nf = h["FIELDS"].size();
  if (h["SIZE"].size() != nf || h["TYPE"].size() != nf ||
      (h.count("COUNT") && h["COUNT"].size() != nf)) {
    return Bad(path, "PCD header: FIELDS, SIZE, TYPE and COUNT disagree in length");
  }
  return h;
}

// Adds the fields the PCD header declares (FIELDS, SIZE, TYPE, COUNT) to `t`.
absl::Status AddPcdFields(const PcdHeader& h, const std::string& path, PointTable* t) {
  const size_t nf = h.at("FIELDS").size();
  for (size_t i = 0; i < nf; ++i) {
    long long size = 0, count = 1;
    if (!ToInt(h.at("SIZE")[i], &size) || (size != 1 && size != 2 && size != 4 && size != 8)) {
      return Bad(path, "PCD header: SIZE must be 1, 2, 4 or 8");
    }
    const std::string& type = h.at("TYPE")[i];
    if (type != "F" && type != "I" && type != "U")
      return Bad(path, "PCD header: TYPE must be F, I or U");
    if (type == "F" && size != 4 && size != 8)
      return Bad(path, "PCD header: a float field must have SIZE 4 or 8");
    if (h.count("COUNT") && (!ToInt(h.at("COUNT")[i], &count) || count < 1 || count > 1 << 20)) {
      return Bad(path, "PCD header: COUNT must be >= 1");
    }
    t->AddField(h.at("FIELDS")[i], type[0], static_cast<int>(size), static_cast<int>(count));
  }
  return absl::OkStatus();
}

// The first value of a header line; "" when the line has none ("POINTS" alone, found by
// model_fuzz: indexing its empty list was undefined behaviour).
const std::string& FirstValue(const PcdHeader& h, const char* key) {
  static const std::string none;
  const auto it = h.find(key);
  return it == h.end() || it->second.empty() ? none : it->second[0];
}

// Sets `t`'s width, height and viewpoint from the PCD header; the number of points.
absl::StatusOr<uint64_t> PcdPoints(const PcdHeader& h, const std::string& path, PointTable* t) {
  long long width = 0, height = 1;
  if (!ToInt(FirstValue(h, "WIDTH"), &width) || width < 0)
    return Bad(path, "PCD header: bad WIDTH");
  if (h.count("HEIGHT") && (!ToInt(FirstValue(h, "HEIGHT"), &height) || height < 1))
    return Bad(path, "PCD header: bad HEIGHT");
  if (static_cast<uint64_t>(width) > kMaxPoints / static_cast<uint64_t>(height)) {
    return Bad(path, "PCD header: WIDTH x HEIGHT too large");
  }
  const uint64_t n = static_cast<uint64_t>(width) * height;
  if (h.count("POINTS")) {
    long long stated = 0;
    if (!ToInt(FirstValue(h, "POINTS"), &stated) || static_cast<uint64_t>(stated) != n) {
      return Bad(path, "PCD header: POINTS differs from WIDTH x HEIGHT");
    }
  }
  if (n == 0) return Bad(path, "PCD file has no points");
  t->width = static_cast<uint32_t>(width);
  t->height = static_cast<uint32_t>(height);
  if (h.count("VIEWPOINT")) {
    const auto& v = h.at("VIEWPOINT");
    double x[3] = {0, 0, 0};
    if (v.size() != 7 || !absl::SimpleAtod(v[0], &x[0]) || !absl::SimpleAtod(v[1], &x[1]) ||
        !absl::SimpleAtod(v[2], &x[2])) {
      return Bad(path, "PCD header: VIEWPOINT must be 7 numbers");
    }
    t->viewpoint =
        Vec3f(static_cast<float>(x[0]), static_cast<float>(x[1]), static_cast<float>(x[2]));
  }
  return n;
}

// Decodes a binary_compressed PCD body (LZF, field by field) into `t`'s records.
absl::Status DecodePcdCompressed(const std::string& bytes,
                                 size_t body,
                                 uint64_t n,
                                 uint64_t total,
                                 const std::string& path,
                                 PointTable* t) {
  const size_t remaining = bytes.size() - body;
  uint32_t sizes[2] = {0, 0};  // compressed, uncompressed
  if (remaining < sizeof sizes) return Bad(path, "PCD compressed data truncated");
  std::memcpy(sizes, bytes.data() + body, sizeof sizes);
  if (sizes[1] != total)
    return Bad(path, "PCD compressed data: uncompressed size disagrees with the header");
  if (remaining - sizeof sizes < sizes[0]) return Bad(path, "PCD compressed data truncated");
  // LZF expands at most ~ 90x; a larger claim is a corrupt header, not a reason to allocate.
  if (total > 100ull * sizes[0] + 4096)
    return Bad(path, "PCD compressed data: implausible uncompressed size");
  std::vector<uint8_t> soa(total);
  const unsigned got =
      lzf_decompress(bytes.data() + body + sizeof sizes, sizes[0], soa.data(), sizes[1]);
  if (got != sizes[1])
    return Bad(path, "PCD compressed data does not decompress (corrupt LZF stream)");
  // Stored field by field (all x, then all y, ...): back to one record per point.
  t->data.resize(total);
  size_t src = 0;
  for (const PointField& f : t->fields) {
    const size_t w = static_cast<size_t>(f.size) * f.count;
    for (size_t i = 0; i < n; ++i, src += w)
      std::memcpy(t->data.data() + i * t->point_step + f.offset, soa.data() + src, w);
  }
  return absl::OkStatus();
}

// Decodes an ascii PCD body (whitespace-separated values, point by point) into `t`'s records.
absl::Status DecodePcdAscii(const std::string& bytes,
                            size_t body,
                            uint64_t n,
                            uint64_t total,
                            const std::string& path,
                            PointTable* t) {
  t->data.assign(total, 0);
  const char* p = bytes.data() + body;
  const char* end = bytes.data() + bytes.size();
  auto next_token = [&](std::string* tok) {
    while (p < end && std::isspace(static_cast<unsigned char>(*p))) ++p;
    const char* s = p;
    while (p < end && !std::isspace(static_cast<unsigned char>(*p))) ++p;
    tok->assign(s, p);
    return !tok->empty();
  };
  std::string tok;
  for (size_t i = 0; i < n; ++i) {
    for (const PointField& f : t->fields) {
      for (int k = 0; k < f.count; ++k) {
        if (!next_token(&tok))
          return Bad(path, absl::StrCat("PCD ascii data truncated at point ", i, " of ", n));
        double v = 0;
        uint8_t* dst =
            t->data.data() + i * t->point_step + f.offset + static_cast<size_t>(k) * f.size;
        // PCL writes a packed colour as the integer of its bits: keep those bits.
        uint32_t bits = 0;
        if (IsPackedColour(f) && absl::SimpleAtoi(tok, &bits)) {
          std::memcpy(dst, &bits, 4);
          continue;
        }
        if (tok == "nan" || tok == "NaN" || tok == "-nan") {
          v = std::numeric_limits<double>::quiet_NaN();
        } else if (!absl::SimpleAtod(tok, &v)) {
          return Bad(path,
                     absl::StrCat("PCD ascii data: '", tok, "' is not a number (point ", i, ")"));
        }
        StoreValue(dst, f.type, f.size, v);
      }
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<PointTable> ReadPcd(const std::string& path) {
  auto bytes_or = ReadAll(path);
  if (!bytes_or.ok()) return bytes_or.status();
  const std::string& bytes = *bytes_or;
  size_t body = 0;
  auto lines = HeaderLines(bytes, "DATA", path, &body);
  if (!lines.ok()) return lines.status();
  auto h = ParsePcdHeader(*lines, path);
  if (!h.ok()) return h.status();
  PointTable t;
  if (absl::Status s = AddPcdFields(*h, path, &t); !s.ok()) return s;
  auto n_or = PcdPoints(*h, path, &t);
  if (!n_or.ok()) return n_or.status();
  const uint64_t n = *n_or;
  const uint64_t total = n * t.point_step;
  const std::string data = h->at("DATA")[0];
  const size_t remaining = bytes.size() - body;
  if (data == "binary") {
    if (remaining < total) {
      return Bad(path, absl::StrCat("PCD binary data truncated: ", remaining, " bytes for ", n,
                                    " points of ", t.point_step, " bytes"));
    }
    t.data.assign(bytes.begin() + body, bytes.begin() + body + total);
    return t;
  }
  if (data == "binary_compressed") {
    if (absl::Status s = DecodePcdCompressed(bytes, body, n, total, path, &t); !s.ok()) return s;
    return t;
  }
  if (data != "ascii")
    return Bad(path, "PCD header: DATA must be ascii, binary or binary_compressed");
  if (absl::Status s = DecodePcdAscii(bytes, body, n, total, path, &t); !s.ok()) return s;
  return t;
}

absl::Status WritePcdBinary(const std::string& path, const PointTable& t) {
  if (t.data.size() != t.size() * t.point_step)
    return absl::InvalidArgumentError("WritePcdBinary: data size disagrees with the table");
  std::vector<std::string> names, sizes, types, counts;
  for (const PointField& f : t.fields) {
    names.push_back(f.name);
    sizes.push_back(std::to_string(f.size));
    types.push_back(std::string(1, f.type));
    counts.push_back(std::to_string(f.count));
  }
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return absl::InternalError("could not write " + path);
  out << "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS "
      << absl::StrJoin(names, " ") << "\nSIZE " << absl::StrJoin(sizes, " ") << "\nTYPE "
      << absl::StrJoin(types, " ") << "\nCOUNT " << absl::StrJoin(counts, " ") << "\nWIDTH "
      << t.width << "\nHEIGHT " << t.height << "\nVIEWPOINT " << t.viewpoint.x() << " "
      << t.viewpoint.y() << " " << t.viewpoint.z() << " 1 0 0 0\nPOINTS " << t.size()
      << "\nDATA binary\n";
  out.write(reinterpret_cast<const char*>(t.data.data()),
            static_cast<std::streamsize>(t.data.size()));
  if (!out) return absl::InternalError("could not write " + path);
  return absl::OkStatus();
}

// --- PLY -------------------------------------------------------------------------------------

namespace {

struct PlyProperty {
  std::string name;
  bool list = false;
  char type = 'F';  // the value's (for lists: the items')
  int size = 4;
  char count_type = 'U';
  int count_size = 1;
};
struct PlyElement {
  std::string name;
  uint64_t count = 0;
  std::vector<PlyProperty> properties;
};

bool PlyType(const std::string& s, char* type, int* size) {
  static const std::map<std::string, std::pair<char, int>> kTypes = {
      {"char", {'I', 1}},  {"int8", {'I', 1}},    {"uchar", {'U', 1}},  {"uint8", {'U', 1}},
      {"short", {'I', 2}}, {"int16", {'I', 2}},   {"ushort", {'U', 2}}, {"uint16", {'U', 2}},
      {"int", {'I', 4}},   {"int32", {'I', 4}},   {"uint", {'U', 4}},   {"uint32", {'U', 4}},
      {"float", {'F', 4}}, {"float32", {'F', 4}}, {"double", {'F', 8}}, {"float64", {'F', 8}}};
  auto it = kTypes.find(s);
  if (it == kTypes.end()) return false;
  *type = it->second.first;
  *size = it->second.second;
  return true;
}

/// Reads PLY scalars from a binary body (either endianness) or from ascii tokens.
class PlyReader {
 public:
  PlyReader(const std::string& bytes, size_t pos, int format)
      : bytes_(bytes), pos_(pos), format_(format) {}
  /// One value of the given type into `raw` (little endian, `size` bytes) and as a double.
  bool Read(char type, int size, uint8_t* raw, double* value) {
    if (format_ == 0) {
      std::string tok;
      while (pos_ < bytes_.size() && std::isspace(static_cast<unsigned char>(bytes_[pos_]))) ++pos_;
      const size_t s = pos_;
      while (pos_ < bytes_.size() && !std::isspace(static_cast<unsigned char>(bytes_[pos_])))
        ++pos_;
      if (s == pos_) return false;
      tok = bytes_.substr(s, pos_ - s);
      double v = 0;
      if (tok == "nan" || tok == "-nan")
        v = std::numeric_limits<double>::quiet_NaN();
      else if (!absl::SimpleAtod(tok, &v))
        return false;
      *value = v;
      StoreValue(raw, type, size, v);
      return true;
    }
    if (pos_ > bytes_.size() || bytes_.size() - pos_ < static_cast<size_t>(size)) return false;
    std::memcpy(raw, bytes_.data() + pos_, size);
    if (format_ == 2) std::reverse(raw, raw + size);
    pos_ += size;
    *value = ScalarValue(type, size, raw);
    return true;
  }

 private:
  const std::string& bytes_;
  size_t pos_;
  int format_;  // 0 ascii, 1 binary little endian, 2 binary big endian
};

// Reads the PLY header's format (0 ascii, 1 little, 2 big endian) and its elements.
absl::StatusOr<std::vector<PlyElement>> ParsePlyHeader(const std::vector<std::string>& lines,
                                                       const std::string& path,
                                                       int* format,
                                                       std::vector<std::string>* comments) {
  *format = -1;
  std::vector<PlyElement> elements;
  for (size_t li = 1; li < lines.size(); ++li) {
    const std::vector<std::string> w = Words(lines[li]);
    if (!w.empty() && w[0] == "comment") {
      const size_t at = lines[li].find("comment") + 7;
      const size_t text = lines[li].find_first_not_of(" \t", at);
      const size_t end = lines[li].find_last_not_of(" \t\r");
      comments->push_back(
          text == std::string::npos || end < text ? "" : lines[li].substr(text, end - text + 1));
      continue;
    }
    if (w.empty() || w[0] == "obj_info" || w[0] == "end_header") continue;
    if (w[0] == "format") {
      if (w.size() < 2) return Bad(path, "PLY format line without a format");
      if (w[1] == "ascii")
        *format = 0;
      else if (w[1] == "binary_little_endian")
        *format = 1;
      else if (w[1] == "binary_big_endian")
        *format = 2;
      else
        return Bad(path, "PLY format must be ascii, binary_little_endian or binary_big_endian");
    } else if (w[0] == "element") {
      long long count = 0;
      if (w.size() != 3 || !ToInt(w[2], &count) || count < 0 ||
          static_cast<uint64_t>(count) > kMaxPoints) {
        return Bad(path, "PLY element line must be 'element NAME COUNT'");
      }
      elements.push_back({w[1], static_cast<uint64_t>(count), {}});
    } else if (w[0] == "property") {
      if (elements.empty()) return Bad(path, "PLY property before any element");
      PlyProperty p;
      if (w.size() == 5 && w[1] == "list") {
        p.list = true;
        p.name = w[4];
        if (!PlyType(w[2], &p.count_type, &p.count_size) || p.count_type == 'F' ||
            !PlyType(w[3], &p.type, &p.size)) {
          return Bad(path, "PLY list property has an unknown or non-integer count type");
        }
      } else if (w.size() == 3) {
        p.name = w[2];
        if (!PlyType(w[1], &p.type, &p.size))
          return Bad(path, "PLY property type '" + w[1] + "' is unknown");
      } else {
        return Bad(path, "PLY property line is malformed: " + lines[li]);
      }
      elements.back().properties.push_back(p);
    } else {
      return Bad(path, "PLY header line not understood: " + lines[li]);
    }
  }
  if (*format < 0) return Bad(path, "PLY header has no format line");
  return elements;
}

}  // namespace

absl::StatusOr<PlyData> ReadPly(const std::string& path) {
  auto bytes_or = ReadAll(path);
  if (!bytes_or.ok()) return bytes_or.status();
  const std::string& bytes = *bytes_or;
  if (bytes.compare(0, 3, "ply") != 0) return Bad(path, "not a PLY file (no 'ply' magic)");
  size_t body = 0;
  auto lines = HeaderLines(bytes, "end_header", path, &body);
  if (!lines.ok()) return lines.status();
  int format = -1;
  PlyData out;
  auto elements_or = ParsePlyHeader(*lines, path, &format, &out.comments);
  if (!elements_or.ok()) return elements_or.status();
  const std::vector<PlyElement>& elements = *elements_or;
  PointTable& v = out.vertices;
  bool have_vertices = false;
  PlyReader r(bytes, body, format);
  uint8_t raw[8];
  double value = 0;
  for (const PlyElement& e : elements) {
    const bool is_vertex = e.name == "vertex" && !have_vertices;
    const bool is_face = e.name == "face";
    if (is_vertex) {
      have_vertices = true;
      for (const PlyProperty& p : e.properties)
        if (!p.list) v.AddField(p.name, p.type, p.size);
      v.width = static_cast<uint32_t>(e.count);
      v.height = 1;
      // Bounded by the body: every vertex takes at least one byte (a value) to state.
      if (e.count > bytes.size()) return Bad(path, "PLY vertex count exceeds the file");
      v.data.assign(e.count * v.point_step, 0);
    }
    for (uint64_t i = 0; i < e.count; ++i) {
      size_t field = 0;
      for (const PlyProperty& p : e.properties) {
        if (!p.list) {
          if (!r.Read(p.type, p.size, raw, &value))
            return Bad(path, absl::StrCat("PLY data truncated in ", e.name, " ", i));
          if (is_vertex)
            std::memcpy(v.data.data() + i * v.point_step + v.fields[field++].offset, raw, p.size);
          continue;
        }
        if (!r.Read(p.count_type, p.count_size, raw, &value) || value < 0 || value > 1 << 16) {
          return Bad(path, absl::StrCat("PLY list length unreadable in ", e.name, " ", i));
        }
        const int items = static_cast<int>(value);
        const bool indices = is_face && (p.name == "vertex_indices" || p.name == "vertex_index");
        std::vector<int32_t> face;
        for (int k = 0; k < items; ++k) {
          if (!r.Read(p.type, p.size, raw, &value))
            return Bad(path, absl::StrCat("PLY data truncated in ", e.name, " ", i));
          if (indices) {
            if (!(value >= 0) || value >= static_cast<double>(v.size())) {
              return Bad(path, absl::StrCat("PLY face ", i, " index ", value, " beyond ", v.size(),
                                            " vertices"));
            }
            face.push_back(static_cast<int32_t>(value));
          }
        }
        if (indices) out.faces.push_back(std::move(face));
      }
    }
  }
  if (!have_vertices) return Bad(path, "PLY file has no vertex element");
  return out;
}

absl::Status WritePlyBinary(const std::string& path, const PlyData& ply) {
  const PointTable& t = ply.vertices;
  if (t.data.size() != t.size() * t.point_step)
    return absl::InvalidArgumentError("WritePlyBinary: data size disagrees with the table");
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return absl::InternalError("could not write " + path);
  out << "ply\nformat binary_little_endian 1.0\ncomment scenepose\n";
  for (const std::string& c : ply.comments) {
    if (c.find_first_of("\r\n") != std::string::npos)
      return absl::InvalidArgumentError("WritePlyBinary: a comment spans lines");
    out << "comment " << c << "\n";
  }
  out << "element vertex " << t.size() << "\n";
  for (const PointField& f : t.fields) {
    if (f.count != 1)
      return absl::InvalidArgumentError("WritePlyBinary: field " + f.name + " has COUNT > 1");
    const char* type = f.type == 'F'   ? (f.size == 4 ? "float" : "double")
                       : f.type == 'I' ? (f.size == 1   ? "char"
                                          : f.size == 2 ? "short"
                                                        : "int")
                                       : (f.size == 1   ? "uchar"
                                          : f.size == 2 ? "ushort"
                                                        : "uint");
    if (f.type != 'F' && f.size == 8)
      return absl::InvalidArgumentError("WritePlyBinary: PLY has no 64-bit integers");
    out << "property " << type << " " << f.name << "\n";
  }
  out << "element face " << ply.faces.size()
      << "\nproperty list uchar int vertex_indices\nend_header\n";
  out.write(reinterpret_cast<const char*>(t.data.data()),
            static_cast<std::streamsize>(t.data.size()));
  for (const auto& face : ply.faces) {
    if (face.size() > 255)
      return absl::InvalidArgumentError("WritePlyBinary: a face of over 255 vertices");
    const uint8_t k = static_cast<uint8_t>(face.size());
    out.write(reinterpret_cast<const char*>(&k), 1);
    out.write(reinterpret_cast<const char*>(face.data()),
              static_cast<std::streamsize>(face.size() * sizeof(int32_t)));
  }
  if (!out) return absl::InternalError("could not write " + path);
  return absl::OkStatus();
}

}  // namespace scenepose
