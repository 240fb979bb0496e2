// Reading a whole JSON file: IoError when it cannot be opened, FormatError (naming the file) when it
// is not JSON. Shared by every loader of JSON inputs (tracks, task files, points).
#pragma once

#include <track2act/core/error.hpp>

#include <nlohmann/json.hpp>

#include <fstream>
#include <string>

namespace t2a::io {

inline nlohmann::json read_json_file(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw IoError(path + ": cannot open");
  try {
    return nlohmann::json::parse(f);
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(path + ": not valid JSON: " + e.what());
  }
}

}  // namespace t2a::io
