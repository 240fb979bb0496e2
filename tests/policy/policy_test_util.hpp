// A small residual policy built in memory (seeded random weights, optional zero output layer) for policy tests.
#pragma once

#include <track2act/io/safetensors.hpp>
#include <track2act/policy/residual_policy.hpp>

#include <cmath>
#include <cstdint>
#include <random>
#include <set>
#include <string>
#include <vector>

namespace t2a_test {

struct TinyPolicyConfig {
  int hidden = 32;
  int depth = 2;
  int heads = 4;
  int horizon = 8;            // H
  int plan_horizon = 4;       // h
  bool zero_output = false;   // fc2 (weight and bias) zero: an untrained policy
  bool with_encoder = false;  // random vision_encoder.* tensors too
  int encoder_width = 64;
  std::string mode = "residual";
  std::string tool_frame;      // metadata tool_frame; empty: none (the simulated gripper's)
  std::string camera;          // metadata camera; empty: none (a fixed camera)
  std::set<std::string> skip;  // tensors to leave out (for load-error tests)
  std::vector<std::pair<std::string, std::vector<std::int64_t>>> extra;  // tensors to add
};

inline t2a::io::SafeTensors tiny_policy_file(const TinyPolicyConfig& c, std::uint32_t seed = 1) {
  std::mt19937 rng(seed);
  t2a::io::SafeTensorsWriter w;
  auto all = t2a::policy::ResidualPolicy::tensor_shapes(
      {c.hidden, c.depth, c.heads, c.horizon, c.plan_horizon, c.encoder_width, c.with_encoder, {}});
  all.insert(all.end(), c.extra.begin(), c.extra.end());
  for (const auto& [name, shape] : all) {
    if (c.skip.count(name)) continue;
    std::size_t n = 1;
    for (auto d : shape) n *= static_cast<std::size_t>(d);
    double fan_in = 1.0;
    for (std::size_t i = 1; i < shape.size(); ++i) fan_in *= static_cast<double>(shape[i]);
    std::uniform_real_distribution<float> u(-1.f, 1.f);
    std::vector<float> v(n);
    const bool zero = c.zero_output && name.rfind("final_layer.fc2.", 0) == 0;
    for (auto& x : v) x = zero ? 0.f : u(rng) / static_cast<float>(std::sqrt(fan_in));
    w.add_f32(name, shape, v.data());
  }
  w.set_metadata("architecture", "track2act-residual-policy");
  w.set_metadata("num_heads", std::to_string(c.heads));
  w.set_metadata("mode", c.mode);
  if (!c.tool_frame.empty()) w.set_metadata("tool_frame", c.tool_frame);
  if (!c.camera.empty()) w.set_metadata("camera", c.camera);
  return t2a::io::SafeTensors::from_bytes(w.serialize(), "tiny_policy");
}

}  // namespace t2a_test
