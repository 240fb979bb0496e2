// Whole predictions at the released size (DiT-L/2-NoPosEmb: depth 24, hidden 1024, 16 heads, H = 8, 400 points,
// plus the ResNet18-GN encoder), random weights made in memory:
//   BM_Step      one sampling step (condition + DiT forward) after the encoder, per thread count, with its
//                condition prepared (DiT::prepare_timesteps, as the predictor does) or not
//   BM_Predict   one prediction: two 256x192 images resized and encoded once, then N steps of the sampler
//                (DDPM-250, DDIM-50, DDIM-20, DPM-Solver++-20, DPM-Solver++-10), after a two-step warm-up
//                (counter GFLOP/s: the DiT forwards' work per second, for the fraction of BM_PeakBf16 in the same run)
//   BM_PredictShipped  one prediction of the shipped small track model (models/track_small_mw.safetensors, or the file
//                named by T2A_TRACK_WEIGHTS) on two 512x384 images, 400 grid points
//   BM_PeakBf16  the machine's bf16 peak (bench_peak.hpp), per thread count
// Arguments: sampler (0 ddpm, 1 ddim, 2 dpmpp), steps, threads, bf16 (1: the bf16 path, skipped without
// AVX512_BF16). Time per iteration = seconds per prediction.
// The reference's cost (250 steps, the encoder on both images at every step) is measured in PyTorch by
// benchmarks/compare_predict.py.
#include <benchmark/benchmark.h>

#include "bench_peak.hpp"
#include "bench_precision.hpp"

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include <track2act/core/tracks.hpp>
#include <track2act/io/image.hpp>
#include <track2act/io/safetensors.hpp>
#include <track2act/nn/track_network.hpp>
#include <track2act/predict/track_predictor.hpp>

namespace {

void fill(std::vector<float>& v, std::uint64_t seed, float scale) {
  std::uint64_t s = seed * 0x9E3779B97F4A7C15ull + 1;
  for (float& x : v) {
    s ^= s << 13;
    s ^= s >> 7;
    s ^= s << 17;
    x = (static_cast<float>(s >> 40) * (1.f / 8388608.f) - 1.f) * scale;
  }
}

// Released-size weights, scaled small so that the random network stays finite over 250 steps.
t2a::io::SafeTensors released_weights() {
  t2a::io::SafeTensorsWriter w;
  std::uint64_t seed = 1;
  std::vector<float> tmp;
  const auto add = [&](const std::string& name, std::vector<std::int64_t> shape, float scale) {
    std::size_t n = 1;
    for (auto d : shape) n *= static_cast<std::size_t>(d);
    tmp.resize(n);
    fill(tmp, seed++, scale);
    if (shape.size() == 1 && name.find("bn") != std::string::npos && name.size() > 7 &&
        name.compare(name.size() - 7, 7, ".weight") == 0) {
      for (float& x : tmp) x += 1.0f;
    }
    w.add_f32(name, shape, tmp.data());
  };
  const int d = 1024, c = 16;
  const auto lin = [&](const std::string& name, std::int64_t in, std::int64_t out) {
    add(name + ".weight", {out, in}, 1.0f / std::sqrt(static_cast<float>(in)));
    add(name + ".bias", {out}, 0.01f);
  };
  lin("x_embedder", c, d);
  lin("t_embedder.mlp.0", 256, d);
  lin("t_embedder.mlp.2", d, d);
  lin("y_embedder", 1024, d);
  for (int i = 0; i < 24; ++i) {
    const std::string b = "blocks." + std::to_string(i) + ".";
    lin(b + "attn.qkv", d, 3 * d);
    lin(b + "attn.proj", d, d);
    lin(b + "mlp.fc1", d, 4 * d);
    lin(b + "mlp.fc2", 4 * d, d);
    lin(b + "adaLN_modulation.1", d, 6 * d);
  }
  lin("final_layer.adaLN_modulation.1", d, 2 * d);
  add("final_layer.linear.weight", {2 * c, d}, 0.001f);
  add("final_layer.linear.bias", {2 * c}, 0.001f);
  const std::string e = "vision_encoder.";
  const auto conv = [&](const std::string& n, std::int64_t cin, std::int64_t cout, std::int64_t k) {
    add(e + n + ".weight", {cout, cin, k, k}, 1.0f / std::sqrt(static_cast<float>(cin * k * k)));
  };
  const auto gn = [&](const std::string& n, std::int64_t ch) {
    add(e + n + ".weight", {ch}, 0.1f);
    add(e + n + ".bias", {ch}, 0.1f);
  };
  conv("conv1", 3, 64, 7);
  gn("bn1", 64);
  const int widths[4] = {64, 128, 256, 512};
  int in = 64;
  for (int l = 0; l < 4; ++l) {
    for (int b = 0; b < 2; ++b) {
      const std::string p = "layer" + std::to_string(l + 1) + "." + std::to_string(b);
      const int out = widths[l];
      const int cin = b == 0 ? in : out;
      conv(p + ".conv1", cin, out, 3);
      gn(p + ".bn1", out);
      conv(p + ".conv2", out, out, 3);
      gn(p + ".bn2", out);
      if (b == 0 && l > 0) {
        conv(p + ".downsample.0", cin, out, 1);
        gn(p + ".downsample.1", out);
      }
    }
    in = widths[l];
  }
  w.set_metadata("num_heads", "16");
  return t2a::io::SafeTensors::from_bytes(w.serialize(), "released-size random weights");
}

t2a::io::Image picture(int cx) {
  t2a::io::Image im(256, 192, 3);
  for (int y = 0; y < 192; ++y)
    for (int x = 0; x < 256; ++x)
      for (int ch = 0; ch < 3; ++ch)
        im.at(x, y, ch) =
            static_cast<std::uint8_t>(std::abs(x - cx) < 30 && std::abs(y - 96) < 30 ? 240 : (x + y + 60 * ch) % 256);
  return im;
}

using t2a_bench::precision_arg;

std::unique_ptr<t2a::predict::TrackPredictor> make_predictor(int threads, t2a::nn::Precision precision) {
  t2a::nn::DiTOptions o;
  o.num_threads = threads;
  o.precision = precision;
  return std::make_unique<t2a::predict::TrackPredictor>(
      std::make_unique<t2a::nn::TrackNetwork>(t2a::nn::TrackNetwork::load(released_weights(), o)));
}

void BM_Predict(benchmark::State& state) {
  const auto kind = static_cast<t2a::diffusion::SamplerKind>(state.range(0));
  const int steps = static_cast<int>(state.range(1)), threads = static_cast<int>(state.range(2));
  t2a::nn::Precision precision;
  if (!precision_arg(state, 3, &precision)) return;
  auto predictor = make_predictor(threads, precision);
  const auto a = picture(80), b = picture(170);
  const auto query = t2a::default_query_grid(a.size(), 20);
  t2a::predict::PredictOptions o;
  o.sampler.kind = kind;
  // Warm-up: a two-step prediction sizes every buffer (the first call's page faults are not a prediction's cost).
  o.sampler.steps = 2;
  predictor->predict(a, b, query, o);
  o.sampler.steps = steps;
  for (auto _ : state) {
    auto t = predictor->predict(a, b, query, o);
    benchmark::DoNotOptimize(t.data().data());
  }
  state.SetLabel(std::string(t2a::diffusion::sampler_name(kind)) + "-" + std::to_string(steps));
  // The DiT forwards' work (the encoder's, once per prediction, is not counted), for the fraction of BM_PeakBf16.
  t2a_bench::set_gflops(state, steps * predictor->network().dit().flops(static_cast<int>(query.rows())));
}

void BM_PredictShipped(benchmark::State& state) {
  const char* env = std::getenv("T2A_TRACK_WEIGHTS");
  const std::string path = env ? env : T2A_MODELS_DIR "/track_small_mw.safetensors";
  const auto kind = static_cast<t2a::diffusion::SamplerKind>(state.range(0));
  const int steps = static_cast<int>(state.range(1)), threads = static_cast<int>(state.range(2));
  t2a::nn::DiTOptions mo;
  mo.num_threads = threads;
  if (!precision_arg(state, 3, &mo.precision)) return;
  auto predictor = t2a::predict::TrackPredictor::load(path, mo);
  t2a::io::Image a(512, 384, 3), b(512, 384, 3);
  for (int y = 0; y < 384; ++y) {
    for (int x = 0; x < 512; ++x) {
      for (int ch = 0; ch < 3; ++ch) {
        a.at(x, y, ch) =
            static_cast<std::uint8_t>(std::abs(x - 200) < 40 && std::abs(y - 200) < 40 ? 230 : 90 + 40 * ch);
        b.at(x, y, ch) =
            static_cast<std::uint8_t>(std::abs(x - 260) < 40 && std::abs(y - 200) < 40 ? 230 : 90 + 40 * ch);
      }
    }
  }
  const auto query = t2a::default_query_grid(a.size(), 20);
  t2a::predict::PredictOptions o;
  o.sampler.kind = kind;
  o.sampler.steps = steps;
  for (auto _ : state) {
    auto t = predictor.predict(a, b, query, o);
    benchmark::DoNotOptimize(t.data().data());
  }
  state.SetLabel(path.substr(path.find_last_of('/') + 1) + " " + t2a::diffusion::sampler_name(kind) + "-" +
                 std::to_string(steps));
}

void BM_Step(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  t2a::nn::Precision precision;
  if (!precision_arg(state, 1, &precision)) return;
  auto predictor = make_predictor(threads, precision);
  auto& dit = predictor->network().dit();
  std::vector<float> y(1024, 0.1f), x(16 * 400), out(32 * 400);
  std::vector<float> fill_x(16 * 400);
  fill(fill_x, 3, 1.0f);
  x = fill_x;
  const auto model = t2a::predict::dit_denoiser(dit, y.data());
  const float t = 500.0f;
  if (state.range(2) != 0) dit.prepare_timesteps(&t, 1, y.data());  // as the predictor does for its steps
  for (auto _ : state) {
    model(t, 1, 400, x.data(), out.data());
    benchmark::DoNotOptimize(out.data());
  }
}

void BM_PeakBf16(benchmark::State& state) { t2a_bench::peak_bf16(state); }

}  // namespace

BENCHMARK(BM_Step)
    ->ArgNames({"threads", "bf16", "prepared"})
    ->ArgsProduct({{1, 2}, {0, 1}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_Predict)
    ->ArgNames({"sampler", "steps", "threads", "bf16"})
    ->Args({0, 250, 2, 0})
    ->Args({1, 50, 2, 0})
    ->Args({1, 20, 2, 0})
    ->Args({2, 20, 2, 0})
    ->Args({2, 10, 2, 0})
    ->Args({2, 10, 2, 1})
    ->Args({2, 10, 1, 0})
    ->Args({2, 10, 1, 1})
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();
BENCHMARK(BM_PredictShipped)
    ->ArgNames({"sampler", "steps", "threads", "bf16"})
    ->Args({2, 10, 1, 0})
    ->Args({2, 10, 1, 1})
    ->Args({1, 20, 1, 0})
    ->Args({0, 250, 1, 0})
    ->Args({0, 250, 1, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_PeakBf16)->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_MAIN();
