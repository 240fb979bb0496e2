// Weights for predictor tests: the small reference DiT plus a ResNet18-GN encoder with the deterministic
// generated weights of tools/t2a_reference_model.py, written once per test binary to a temporary file.
#pragma once

#include <gtest/gtest.h>

#include <unistd.h>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <system_error>

#include <track2act/io/image.hpp>
#include <track2act/io/safetensors.hpp>
#include "../nn/nn_test_util.hpp"

namespace t2a_test {

// A temporary folder for this process, removed with everything in it when the process ends.
inline std::string temp_dir() {
  struct Dir {
    std::string path;
    Dir() {
      const char* base = std::getenv("TMPDIR");
      std::string tmpl = std::string(base && *base ? base : "/tmp") + "/t2a_predict_XXXXXX";
      if (!mkdtemp(tmpl.data())) throw std::runtime_error("mkdtemp failed");
      path = tmpl;
    }
    ~Dir() {
      std::error_code ec;
      std::filesystem::remove_all(path, ec);
    }
  };
  static const Dir dir;
  return dir.path;
}

// The predictor test weights with some metadata entries added or replaced, written to temp_dir()/name.
inline std::string predictor_weights_with(const std::map<std::string, std::string>& metadata, const std::string& name);

inline std::string predictor_weights() {
  static const std::string path = [] {
    const std::string data = std::string(T2A_TEST_DATA_DIR);
    const auto dit = t2a::io::SafeTensors::open(data + "/nn/dit_small.safetensors");
    const auto resnet = t2a::io::SafeTensors::open(data + "/nn/resnet_ref.safetensors");
    t2a::io::SafeTensorsWriter w;
    for (const auto& t : dit.tensors()) {
      const auto v = dit.to_float(t.name);
      w.add_f32(t.name, t.shape, v.data());
    }
    add_generated_weights(resnet, w, "vision_encoder.");
    for (const auto& [k, v] : dit.metadata()) w.set_metadata(k, v);
    const std::string p = temp_dir() + "/predictor_small.safetensors";
    w.write(p);
    return p;
  }();
  return path;
}

inline std::string predictor_weights_with(const std::map<std::string, std::string>& metadata, const std::string& name) {
  const auto base = t2a::io::SafeTensors::open(predictor_weights());
  t2a::io::SafeTensorsWriter w;
  for (const auto& t : base.tensors()) {
    const auto v = base.to_float(t.name);
    w.add_f32(t.name, t.shape, v.data());
  }
  for (const auto& [k, v] : base.metadata()) w.set_metadata(k, v);
  for (const auto& [k, v] : metadata) w.set_metadata(k, v);
  const std::string p = temp_dir() + "/" + name;
  w.write(p);
  return p;
}

// A smooth synthetic RGB test picture with a bright square at (cx, cy).
inline t2a::io::Image test_image(int w, int h, int cx, int cy) {
  t2a::io::Image im(w, h, 3);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const bool in = std::abs(x - cx) < w / 8 && std::abs(y - cy) < h / 8;
      im.at(x, y, 0) = static_cast<std::uint8_t>(in ? 250 : (x * 255) / w);
      im.at(x, y, 1) = static_cast<std::uint8_t>(in ? 30 : (y * 255) / h);
      im.at(x, y, 2) = static_cast<std::uint8_t>(in ? 30 : 128);
    }
  }
  return im;
}

}  // namespace t2a_test
