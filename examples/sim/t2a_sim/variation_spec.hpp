// The levels of scene and sensor variation (variation.hpp applies them): which factors, their units, their
// realistic levels and their limits, read from "light,noise=3" or a task file's "variation" object. Needs no
// simulator (the task-file fuzzer reads it).
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/io/json_fields.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace t2a::sim {

enum class Factor {
  kLight,
  kBackground,
  kTextures,
  kDistractors,
  kLookalikes,
  kCamera,
  kExposure,
  kNoise,
  kJpeg,
  kCameraMotion,
  kDepth,
};
constexpr int kFactorCount = 11;

struct FactorInfo {
  Factor factor;
  const char* name;
  const char* unit;  // what the level means
  double realistic;  // the level of a consumer RGB-D camera in an ordinary room (docs/results.md says why)
  double max;        // levels above are refused
  bool integer;
};

// Levels: light, background and textures are strengths in 0..1 (1: the full range below), distractors and
// lookalikes counts, camera cm, exposure a fraction of the gain, noise grey levels (sigma, 8 bits), jpeg a quality
// (the level 0 is off; 10..100), camera-motion cm and degrees, depth the scale of the sensor's noise.
inline const std::array<FactorInfo, kFactorCount>& factor_table() {
  static const std::array<FactorInfo, kFactorCount> table = {{
      {Factor::kLight, "light", "strength 0..1", 1.0, 1.0, false},
      {Factor::kBackground, "background", "strength 0..1", 1.0, 1.0, false},
      {Factor::kTextures, "textures", "fraction of objects 0..1", 1.0, 1.0, false},
      {Factor::kDistractors, "distractors", "objects", 3.0, 6.0, true},
      {Factor::kLookalikes, "lookalikes", "objects", 1.0, 3.0, true},
      {Factor::kCamera, "camera", "cm", 3.0, 10.0, false},
      {Factor::kExposure, "exposure", "fraction of the gain", 0.15, 0.5, false},
      {Factor::kNoise, "noise", "grey levels (sigma)", 2.0, 20.0, false},
      {Factor::kJpeg, "jpeg", "quality 10..100", 85.0, 100.0, true},
      {Factor::kCameraMotion, "camera-motion", "cm and degrees", 2.0, 5.0, false},
      {Factor::kDepth, "depth", "noise scale", 1.0, 5.0, false},
  }};
  return table;
}

inline const FactorInfo& factor_info(Factor f) { return factor_table()[static_cast<size_t>(f)]; }

// The level of every factor (0: off).
struct Variation {
  std::array<double, kFactorCount> level{};

  double operator[](Factor f) const { return level[static_cast<size_t>(f)]; }
  double& operator[](Factor f) { return level[static_cast<size_t>(f)]; }
  bool any() const {
    return std::any_of(level.begin(), level.end(), [](double v) { return v != 0.0; });
  }
  bool any_scene() const {
    for (Factor f : {Factor::kLight, Factor::kBackground, Factor::kTextures, Factor::kDistractors, Factor::kLookalikes,
                     Factor::kCamera})
      if ((*this)[f] != 0.0) return true;
    return false;
  }
  bool any_sensor() const {
    return (*this)[Factor::kNoise] != 0 || (*this)[Factor::kJpeg] != 0 || (*this)[Factor::kDepth] != 0;
  }

  // Every factor at its realistic level.
  static Variation realistic() {
    Variation v;
    for (const auto& f : factor_table()) v[f.factor] = f.realistic;
    return v;
  }
  // The factors `other` sets (non-zero) replace these.
  Variation overridden_by(const Variation& other) const {
    Variation v = *this;
    for (size_t i = 0; i < level.size(); ++i)
      if (other.level[i] != 0.0) v.level[i] = other.level[i];
    return v;
  }
};

// "light,noise=3,jpeg=80"; "realistic" (every factor at its realistic level) or "none". "realistic,noise=4": the
// preset with one factor changed. Errors name the factor and its range.
inline Variation parse_variation(const std::string& text, const std::string& what = "--vary") {
  Variation v;
  if (text.empty()) throw InvalidArgument(what + ": empty (give factors, e.g. light,noise=3, or realistic)");
  size_t begin = 0;
  while (begin <= text.size()) {
    const size_t end = std::min(text.find(',', begin), text.size());
    const std::string item = text.substr(begin, end - begin);
    begin = end + 1;
    if (item == "realistic") {
      v = Variation::realistic().overridden_by(v);
      continue;
    }
    if (item == "none") continue;
    const size_t eq = item.find('=');
    const std::string name = item.substr(0, eq);
    const FactorInfo* info = nullptr;
    for (const auto& f : factor_table())
      if (name == f.name) info = &f;
    if (info == nullptr) {
      std::string names;
      for (const auto& f : factor_table()) names += std::string(names.empty() ? "" : ", ") + f.name;
      throw InvalidArgument(what + ": unknown factor '" + name + "' (" + names + ", realistic, none)");
    }
    double level = info->realistic;
    if (eq != std::string::npos) {
      const std::string value = item.substr(eq + 1);
      char* stop = nullptr;
      level = std::strtod(value.c_str(), &stop);
      if (value.empty() || *stop != '\0' || !std::isfinite(level)) {
        throw InvalidArgument(what + ": " + name + " needs a number, got '" + value + "'");
      }
    }
    const bool integral = !info->integer || level == std::floor(level);
    const bool jpeg_ok = info->factor != Factor::kJpeg || level == 0 || level >= 10;
    if (!(level >= 0.0 && level <= info->max) || !integral || !jpeg_ok) {
      char range[96];
      std::snprintf(range, sizeof range, "%s%g (%s)", info->factor == Factor::kJpeg ? "0 or 10.." : "0..", info->max,
                    info->unit);
      throw InvalidArgument(what + ": " + name + " = " + item.substr(eq == std::string::npos ? item.size() : eq + 1) +
                            " outside " + range + (info->integer ? ", a whole number" : ""));
    }
    v[info->factor] = level;
  }
  return v;
}

// "light=1,noise=2" (the factors that are on), or "none".
inline std::string to_string(const Variation& v) {
  std::string s;
  for (const auto& f : factor_table()) {
    if (v[f.factor] == 0.0) continue;
    char buf[64];
    std::snprintf(buf, sizeof buf, "%s%s=%g", s.empty() ? "" : ",", f.name, v[f.factor]);
    s += buf;
  }
  return s.empty() ? "none" : s;
}

// A task file's "variation": {"light": 1, "noise": 3}, the same names and ranges as parse_variation.
inline Variation variation_from_json(const io::JsonField& j) {
  j.expect_object();
  std::string text;
  for (const auto& f : factor_table()) {
    if (!j.has(f.name)) continue;
    char buf[64];
    std::snprintf(buf, sizeof buf, "%s%s=%.17g", text.empty() ? "" : ",", f.name, j[f.name].number());
    text += buf;
  }
  for (const auto& [key, value] : j.json().items()) {
    (void)value;
    bool known = false;
    for (const auto& f : factor_table()) known = known || key == f.name;
    if (!known) j[key].fail("unknown variation factor (see t2a-eval --help: --vary)");
  }
  if (text.empty()) return Variation{};
  try {
    return parse_variation(text, j.where());
  } catch (const InvalidArgument& e) {
    throw FormatError(e.what());
  }
}

}  // namespace t2a::sim
