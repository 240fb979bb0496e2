// One control step of the residual policy at the paper's size (random weights made in memory, no file needed):
//   BM_PolicyBlocks   embeddings + 12 blocks (hidden 512, 8 heads) over 400 track + 4 plan tokens + output MLP
//   BM_PolicyStep     the same plus the ResNet18-GN encoder on the current 128x128 image (the goal is encoded
//                     once per episode, outside the step) — the 5 Hz budget is 200 ms, the target 150 ms at 2 threads
// Arguments: the thread count and bf16 (1: the bf16 path, skipped without AVX512_BF16). Counter: GFLOP/s
// (multiply-adds count 2; the encoder's FLOPs not counted).
// benchmarks/compare_policy.py runs this binary next to the same network in PyTorch.
#include <benchmark/benchmark.h>

#include "bench_precision.hpp"

#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <track2act/core/thread_pool.hpp>
#include <track2act/io/safetensors.hpp>
#include <track2act/nn/resnet.hpp>
#include <track2act/policy/residual_policy.hpp>

namespace {

constexpr int kTracks = 400;

std::vector<float> uniform(std::size_t n, float scale, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(-scale, scale);
  std::vector<float> v(n);
  for (auto& x : v) x = u(rng);
  return v;
}

// The paper's policy with random weights, and the encoder (random too) on the same pool.
struct Fixture {
  t2a::policy::ResidualPolicy policy;
  t2a::nn::ResNet18GN encoder;
  std::vector<float> tracks, plan, z_cur, z_goal, image, out;

  Fixture(int threads, t2a::nn::Precision precision) {
    std::mt19937 rng(5);
    const t2a::policy::ResidualPolicyConfig config;
    t2a::io::SafeTensorsWriter w;
    for (const auto& [name, shape] : t2a::policy::ResidualPolicy::tensor_shapes(config)) {
      std::size_t n = 1;
      for (auto d : shape) n *= static_cast<std::size_t>(d);
      const float scale = shape.size() >= 2 ? 1.f / std::sqrt(static_cast<float>(shape.back())) : 0.1f;
      const auto v = uniform(n, scale, rng);
      w.add_f32(name, shape, v.data());
    }
    w.set_metadata("num_heads", std::to_string(config.heads));
    t2a::policy::ResidualPolicyOptions o;
    o.pool = std::make_shared<t2a::ThreadPool>(threads);
    o.precision = precision;
    policy = t2a::policy::ResidualPolicy::load(t2a::io::SafeTensors::from_bytes(w.serialize(), "random policy"), o);

    t2a::io::SafeTensorsWriter e;
    for (const auto& [name, shape] : t2a::nn::ResNet18GN::tensor_shapes()) {
      std::size_t n = 1;
      for (auto d : shape) n *= static_cast<std::size_t>(d);
      std::size_t fan_in = 1;
      for (std::size_t i = 1; i < shape.size(); ++i) fan_in *= static_cast<std::size_t>(shape[i]);
      const auto v = uniform(n, shape.size() >= 2 ? 1.f / std::sqrt(static_cast<float>(fan_in)) : 0.1f, rng);
      e.add_f32(name, shape, v.data());
    }
    encoder = t2a::nn::ResNet18GN::load(t2a::io::SafeTensors::from_bytes(e.serialize(), "random encoder"));
    encoder.set_thread_pool(o.pool);
    encoder.set_precision(precision);

    tracks = uniform(static_cast<std::size_t>(2 * config.horizon * kTracks), 1.f, rng);
    plan = uniform(static_cast<std::size_t>(10 * config.plan_horizon), 1.f, rng);
    z_cur = uniform(512, 1.f, rng);
    z_goal = uniform(512, 1.f, rng);
    image = uniform(3 * 128 * 128, 127.f, rng);
    for (auto& x : image) x += 128.f;
    out.resize(static_cast<std::size_t>(7 * config.plan_horizon));
  }

  void step(bool with_encoder) {
    if (with_encoder) encoder.forward(image.data(), 128, 128, z_cur.data());
    policy.forward(tracks.data(), kTracks, plan.data(), 7.f, z_cur.data(), z_goal.data(), out.data());
  }
};

void run(benchmark::State& state, bool with_encoder) {
  t2a::nn::Precision precision;
  if (!t2a_bench::precision_arg(state, 1, &precision)) return;
  Fixture f(static_cast<int>(state.range(0)), precision);
  f.step(with_encoder);  // sizes the workspace
  for (auto _ : state) {
    f.step(with_encoder);
    benchmark::DoNotOptimize(f.out.data());
  }
  state.counters["GFLOP/s"] =
      benchmark::Counter(f.policy.flops(kTracks) * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}

void BM_PolicyBlocks(benchmark::State& state) { run(state, false); }
void BM_PolicyStep(benchmark::State& state) { run(state, true); }

BENCHMARK(BM_PolicyBlocks)
    ->ArgNames({"threads", "bf16"})
    ->ArgsProduct({{1, 2}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_PolicyStep)
    ->ArgNames({"threads", "bf16"})
    ->ArgsProduct({{1, 2}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
