// Helpers shared by the network tests: the deterministic weight generator of tools/t2a_reference_model.py
// (generated_tensor) and relative-error comparison.
#pragma once

#include <track2act/core/random.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <track2act/io/safetensors.hpp>

namespace t2a_test {

inline std::string nn_data(const std::string& name) { return std::string(T2A_TEST_DATA_DIR) + "/nn/" + name; }

inline std::uint64_t fnv1a64(const std::string& s) {
  std::uint64_t h = 0xCBF29CE484222325ull;
  for (unsigned char c : s) {
    h ^= c;
    h *= 0x100000001B3ull;
  }
  return h;
}

// value_i = float(u_i * s), u_i = (splitmix64(fnv1a64(name) + (i + 1) G) >> 40) 2^-23 - 1 (see the Python side).
inline std::vector<float> generated_tensor(const std::string& name, const std::vector<std::int64_t>& shape) {
  std::size_t count = 1;
  for (auto d : shape) count *= static_cast<std::size_t>(d);
  std::size_t fan_in = 1;
  for (std::size_t i = 1; i < shape.size(); ++i) fan_in *= static_cast<std::size_t>(shape[i]);
  const auto ends_with = [&](const char* suffix) {
    const std::string s(suffix);
    return name.size() >= s.size() && name.compare(name.size() - s.size(), s.size(), s) == 0;
  };
  const std::uint64_t seed = fnv1a64(name);
  std::vector<float> out(count);
  const double scale = 1.0 / std::sqrt(static_cast<double>(fan_in));
  for (std::size_t i = 0; i < count; ++i) {
    const std::uint64_t z = t2a::splitmix64(seed + static_cast<std::uint64_t>(i) * 0x9E3779B97F4A7C15ull);
    const double u = static_cast<double>(z >> 40) * (1.0 / 8388608.0) - 1.0;
    double v = u;
    if (shape.size() >= 2) {
      v = u * scale;
    } else if (ends_with(".bias")) {
      v = u * 0.1;
    } else if (ends_with(".weight")) {
      v = 1.0 + 0.25 * u;
    }
    out[i] = static_cast<float>(v);
  }
  return out;
}

// Adds generated tensors for the [[name, shape], ...] list in metadata 'weights' of `ref` to `writer`; a weight
// that `ref` holds as tensor 'weight.NAME' is taken from there instead.
inline void add_generated_weights(const t2a::io::SafeTensors& ref, t2a::io::SafeTensorsWriter& writer,
                                  const std::string& prefix = "") {
  const auto list = nlohmann::json::parse(ref.metadata_or("weights", "[]"));
  for (const auto& entry : list) {
    const std::string name = entry.at(0).get<std::string>();
    const auto shape = entry.at(1).get<std::vector<std::int64_t>>();
    const auto values = ref.contains("weight." + name) ? ref.to_float("weight." + name) : generated_tensor(name, shape);
    writer.add_f32(prefix + name, shape, values.data());
  }
}

// Sets the metadata 'model_metadata' (a JSON object of strings) of `ref` on `writer`, with `changes` applied: a
// value replaces an entry, "" removes it.
inline void add_model_metadata(const t2a::io::SafeTensors& ref, t2a::io::SafeTensorsWriter& writer,
                               const std::map<std::string, std::string>& changes = {}) {
  auto meta = nlohmann::json::parse(ref.metadata_or("model_metadata", "{}")).get<std::map<std::string, std::string>>();
  for (const auto& [k, v] : changes) {
    if (v.empty()) {
      meta.erase(k);
    } else {
      meta[k] = v;
    }
  }
  for (const auto& [k, v] : meta) writer.set_metadata(k, v);
}

inline t2a::io::SafeTensors to_file(const t2a::io::SafeTensorsWriter& writer, const std::string& source) {
  return t2a::io::SafeTensors::from_bytes(writer.serialize(), source);
}

// max |a - b| / max |b|: the error relative to the scale of the reference tensor.
inline double relative_error(const float* actual, const std::vector<float>& expected) {
  double diff = 0.0;
  double scale = 0.0;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    const double e = expected[i];
    const double a = actual[i];
    if (!std::isfinite(a)) return INFINITY;
    diff = std::max(diff, std::abs(a - e));
    scale = std::max(scale, std::abs(e));
  }
  return scale > 0 ? diff / scale : diff;
}

// Checks a tensor against the reference (within 1e-4 relative) and prints the error for the record.
inline void expect_parity(const std::string& what, const float* actual, const std::vector<float>& expected,
                          double tolerance = 1e-4) {
  const double err = relative_error(actual, expected);
  std::printf("[parity] %-28s max rel err %.3e (%zu values)\n", what.c_str(), err, expected.size());
  EXPECT_LT(err, tolerance) << what;
}

}  // namespace t2a_test
