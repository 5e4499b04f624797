// Settings structs <-> JSON, each struct described once by a visitor used in both directions:
//
//   template <class V> void Visit(MyOptions& o, V&& v) { v("radius_m", o.radius_m); v.Object("svm",
//   o.svm); }
//
// declared in the namespace of the struct (found by argument-dependent lookup). Reading keeps
// the defaults of missing keys and refuses unknown keys (typos stay visible), naming the path.
// Header-only; include it from .cc files only (it pulls in nlohmann/json.hpp).
#pragma once

#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "absl/status/statusor.h"

namespace scenepose::settings_json {

struct Writer {
  nlohmann::json& j;
  template <class T>
  void operator()(const char* key, T& value) {
    j[key] = value;
  }
  template <class T>
  void Object(const char* key, T& value) {
    nlohmann::json sub = nlohmann::json::object();
    Visit(value, Writer{sub});
    j[key] = sub;
  }
  /// A typed choice, stored as its name.
  template <class E, class ParseFn, class NameFn>
  void Enum(const char* key, E& value, ParseFn&&, NameFn&& name) {
    j[key] = name(value);
  }
};

struct Reader {
  const nlohmann::json& j;
  std::string path;
  absl::Status* status;
  std::set<std::string> known;  // every key the visitor names, present or not
  template <class T>
  void operator()(const char* key, T& value) {
    known.insert(key);
    if (!status->ok() || !j.contains(key)) return;
    try {
      value = j.at(key).get<T>();
    } catch (const std::exception& e) {
      *status = absl::InvalidArgumentError(path + key + ": " + e.what());
    }
  }
  template <class T>
  void Object(const char* key, T& value) {
    known.insert(key);
    if (!status->ok() || !j.contains(key)) return;
    Read(j.at(key), path + key + ".", value, status);
  }
  /// A typed choice, read back through its Parse (absl::StatusOr<E>(const std::string&)).
  template <class E, class ParseFn, class NameFn>
  void Enum(const char* key, E& value, ParseFn&& parse, NameFn&&) {
    std::string name;
    (*this)(key, name);
    if (!status->ok() || !j.contains(key)) return;
    auto e = parse(name);
    if (!e.ok()) {
      *status = absl::InvalidArgumentError(path + key + ": " + std::string(e.status().message()));
      return;
    }
    value = *e;
  }
  template <class T>
  static void Read(const nlohmann::json& j,
                   const std::string& path,
                   T& value,
                   absl::Status* status) {
    if (!j.is_object()) {
      *status = absl::InvalidArgumentError((path.empty() ? std::string("settings") : path) +
                                           ": expected an object");
      return;
    }
    Reader r{j, path, status, {}};
    Visit(value, r);
    if (!status->ok()) return;
    for (const auto& [k, unused] : j.items()) {
      if (!r.known.count(k)) {
        *status = absl::InvalidArgumentError("unknown setting " + path + k);
        return;
      }
    }
  }
};

template <class T>
nlohmann::json ToJson(const T& s) {
  nlohmann::json j = nlohmann::json::object();
  T copy = s;
  Visit(copy, Writer{j});
  return j;
}

/// Defaults of T overwritten by the keys of `j`; INVALID_ARGUMENT names the first bad key.
template <class T>
absl::StatusOr<T> FromJson(const nlohmann::json& j) {
  T s;
  absl::Status status;
  Reader::Read(j, "", s, &status);
  if (!status.ok()) return status;
  return s;
}

template <class T>
absl::StatusOr<T> FromJsonText(const std::string& text, const char* what) {
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded()) return absl::InvalidArgumentError(std::string(what) + ": not valid JSON");
  return FromJson<T>(j);
}

}  // namespace scenepose::settings_json
