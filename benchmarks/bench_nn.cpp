// Network benchmarks at the released size (random weights made in memory, no file needed):
//   BM_Gemm            400x1024 @ 1024x4096, the dominant GEMM shape (the sgemm throughput of the linear layers)
//   BM_BlockGemm       the four GEMM shapes of a released-size DiT block (k, n as arguments)
//   BM_AttentionCore   softmax(QK^T/sqrt(d))V over all heads: 400 tokens x 16 heads x 64, 404 x 8 x 64 (policy);
//                      at bf16 from and to bf16 rows, as the blocks run it (attention_core_bf16)
//   BM_DiTBlock        one DiT block (hidden 1024, 16 heads, 400 tokens; a depth-1 DiT, embed + final included)
//   BM_DiTForward      the whole released DiT forward (24 blocks)
//   BM_Encoder         ResNet18-GN on two 128x128 images (forward_batch, as TrackNetwork::encode)
//   BM_EncoderOneImage ResNet18-GN on one 128x128 image (forward: each layer split over the threads)
//   BM_PeakFp32        the machine's fp32 peak: independent vfmadd231ps chains in registers, per thread
//   BM_PeakBf16        the machine's bf16 peak: independent vdpbf16ps chains in registers, per thread
//   BM_DiTForwardBf16Error  not a speed: the released DiT forward (random weights) at bf16 against fp32, every
//                      intermediate; counters max_rel_x_embed, max_rel_block (the worst of the 24), max_rel_out
// Arguments: the thread count, and bf16 (0: the fp32 path, 1: the bf16 path; skipped without AVX512_BF16).
// Counters: GFLOP/s (multiply-adds count 2).
// benchmarks/compare_pytorch.py runs this binary and the same shapes in PyTorch.
#include <benchmark/benchmark.h>

#include "bench_peak.hpp"
#include "bench_precision.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <track2act/core/thread_pool.hpp>
#include <track2act/io/safetensors.hpp>
#include <track2act/nn/attention.hpp>
#include <track2act/nn/dit.hpp>
#include <track2act/nn/gemm.hpp>
#include <track2act/nn/gemm_bf16.hpp>
#include <track2act/nn/layers.hpp>
#include <track2act/nn/resnet.hpp>

namespace {

using t2a::ThreadPool;
using t2a::nn::Precision;

using t2a_bench::precision_arg;

// Uniform values in [-scale, scale) from a xorshift generator.
void fill(float* p, std::size_t n, std::uint64_t seed, float scale) {
  std::uint64_t s = seed * 0x9E3779B97F4A7C15ull + 1;
  for (std::size_t i = 0; i < n; ++i) {
    s ^= s << 13;
    s ^= s >> 7;
    s ^= s << 17;
    p[i] = (static_cast<float>(s >> 40) * (1.f / 8388608.f) - 1.f) * scale;
  }
}

// A safetensors file in memory holding random F32 tensors of the given names and shapes (one copy).
struct TensorSpec {
  std::string name;
  std::vector<std::int64_t> shape;
};

t2a::io::SafeTensors random_weights(const std::vector<TensorSpec>& specs,
                                    const std::map<std::string, std::string>& meta) {
  nlohmann::json header = nlohmann::json::object();
  header["__metadata__"] = meta;
  std::size_t offset = 0;
  for (const auto& s : specs) {
    std::size_t n = 1;
    for (auto d : s.shape) n *= static_cast<std::size_t>(d);
    header[s.name] = {{"dtype", "F32"}, {"shape", s.shape}, {"data_offsets", {offset, offset + 4 * n}}};
    offset += 4 * n;
  }
  std::string text = header.dump();
  text.append((8 - text.size() % 8) % 8, ' ');
  std::vector<std::uint8_t> bytes(8 + text.size() + offset);
  const std::uint64_t len = text.size();
  std::memcpy(bytes.data(), &len, 8);
  std::memcpy(bytes.data() + 8, text.data(), text.size());
  std::size_t at = 8 + text.size();
  std::uint64_t seed = 1;
  std::vector<float> tmp;
  for (const auto& s : specs) {
    std::size_t n = 1;
    for (auto d : s.shape) n *= static_cast<std::size_t>(d);
    std::size_t fan_in = 1;
    for (std::size_t i = 1; i < s.shape.size(); ++i) fan_in *= static_cast<std::size_t>(s.shape[i]);
    const float scale = s.shape.size() >= 2 ? 1.f / std::sqrt(static_cast<float>(fan_in)) : 0.1f;
    tmp.resize(n);
    fill(tmp.data(), n, seed++, scale);
    std::memcpy(bytes.data() + at, tmp.data(), 4 * n);
    at += 4 * n;
  }
  return t2a::io::SafeTensors::from_bytes(std::move(bytes), "random");
}

std::vector<TensorSpec> dit_specs(int depth, int d, int c) {
  std::vector<TensorSpec> s;
  auto lin = [&](const std::string& name, std::int64_t in, std::int64_t out) {
    s.push_back({name + ".weight", {out, in}});
    s.push_back({name + ".bias", {out}});
  };
  lin("x_embedder", c, d);
  lin("t_embedder.mlp.0", 256, d);
  lin("t_embedder.mlp.2", d, d);
  lin("y_embedder", 1024, d);
  for (int i = 0; i < depth; ++i) {
    const std::string b = "blocks." + std::to_string(i) + ".";
    lin(b + "attn.qkv", d, 3 * d);
    lin(b + "attn.proj", d, d);
    lin(b + "mlp.fc1", d, 4 * d);
    lin(b + "mlp.fc2", 4 * d, d);
    lin(b + "adaLN_modulation.1", d, 6 * d);
  }
  lin("final_layer.adaLN_modulation.1", d, 2 * d);
  lin("final_layer.linear", d, 2 * c);
  return s;
}

std::vector<TensorSpec> resnet_specs() {
  std::vector<TensorSpec> s;
  for (auto& [name, shape] : t2a::nn::ResNet18GN::tensor_shapes()) s.push_back({name, shape});
  return s;
}

using t2a_bench::set_gflops;

// C (m, n) = A (m, k) W^T + bias through Linear::forward (A packed on each call, as the layers do).
void run_gemm(benchmark::State& state, int threads, Precision precision, int m, int k, int n) {
  ThreadPool pool(threads);
  std::vector<float> a(static_cast<std::size_t>(m) * k), w(static_cast<std::size_t>(n) * k), bias(n),
      c(static_cast<std::size_t>(m) * n);
  fill(a.data(), a.size(), 1, 1.f);
  fill(w.data(), w.size(), 2, 0.03f);
  fill(bias.data(), bias.size(), 3, 0.1f);
  t2a::nn::Linear linear;
  linear.set(w.data(), bias.data(), k, n);
  linear.set_precision(precision);
  t2a::nn::FloatBuffer scratch(t2a::nn::packed_a_size(m, k));
  for (auto _ : state) {
    linear.forward(a.data(), m, c.data(), scratch.data(), &pool);
    benchmark::DoNotOptimize(c.data());
  }
  set_gflops(state, 2.0 * m * k * n);
}

void BM_Gemm(benchmark::State& state) {
  Precision precision;
  if (!precision_arg(state, 1, &precision)) return;
  run_gemm(state, static_cast<int>(state.range(0)), precision, 400, 1024, 4096);
}

// The four products of a released-size DiT block (400 tokens): k, n = 1024, 3072 (qkv), 1024, 1024 (proj),
// 1024, 4096 (fc1), 4096, 1024 (fc2).
void BM_BlockGemm(benchmark::State& state) {
  Precision precision;
  if (!precision_arg(state, 1, &precision)) return;
  run_gemm(state, static_cast<int>(state.range(0)), precision, 400, static_cast<int>(state.range(2)),
           static_cast<int>(state.range(3)));
}

void BM_AttentionCore(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  const int p = static_cast<int>(state.range(1));
  const int heads = static_cast<int>(state.range(2));
  Precision precision;
  if (!precision_arg(state, 3, &precision)) return;
  const int d = heads * 64;
  ThreadPool pool(threads);
  std::vector<float> qkv(static_cast<std::size_t>(p) * 3 * d), out(static_cast<std::size_t>(p) * d);
  fill(qkv.data(), qkv.size(), 4, 2.f);
  std::vector<t2a::nn::AttentionScratch> scratch;
  if (precision == Precision::bf16) {
    // The blocks' bf16 path: qkv and the output as bf16 rows (attention_core_bf16).
    const std::size_t rows = t2a::nn::gemm_strips(p) * t2a::nn::kGemmMR;
    const std::size_t ldq = t2a::nn::bf16_kpad(3 * d), ldo = t2a::nn::bf16_kpad(d);
    t2a::nn::Bf16Buffer qkv16(rows * ldq), out16(rows * ldo);
    t2a::nn::bf16_rows_from_float(qkv.data(), p, 3 * d, static_cast<std::size_t>(3 * d), qkv16.data(), ldq);
    for (auto _ : state) {
      t2a::nn::attention_core_bf16(qkv16.data(), ldq, p, d, heads, out16.data(), ldo, scratch, &pool);
      benchmark::DoNotOptimize(out16.data());
    }
  } else {
    for (auto _ : state) {
      t2a::nn::attention_core(qkv.data(), p, d, heads, out.data(), false, scratch, &pool, precision);
      benchmark::DoNotOptimize(out.data());
    }
  }
  set_gflops(state, 4.0 * heads * static_cast<double>(p) * p * 64);
}

void run_dit(benchmark::State& state, int depth) {
  const int threads = static_cast<int>(state.range(0));
  t2a::nn::DiTOptions opt;
  if (!precision_arg(state, 1, &opt.precision)) return;
  const int d = 1024, c = 16, p = 400;
  const auto file = random_weights(dit_specs(depth, d, c), {{"num_heads", "16"}});
  opt.pool = std::make_shared<ThreadPool>(threads);
  auto model = t2a::nn::DiT::load(file, opt);
  std::vector<float> x(static_cast<std::size_t>(c) * p), cond(d), out(static_cast<std::size_t>(2 * c) * p);
  fill(x.data(), x.size(), 5, 1.f);
  fill(cond.data(), cond.size(), 6, 1.f);
  model.forward(x.data(), p, cond.data(), out.data());  // warm-up: sizes the workspace
  for (auto _ : state) {
    model.forward(x.data(), p, cond.data(), out.data());
    benchmark::DoNotOptimize(out.data());
  }
  set_gflops(state, model.flops(p));
}

// max |a - b| / max |b| over n values.
double max_relative(const float* a, const float* b, std::size_t n) {
  double diff = 0, scale = 0;
  for (std::size_t i = 0; i < n; ++i) {
    diff = std::max(diff, static_cast<double>(std::abs(a[i] - b[i])));
    scale = std::max(scale, static_cast<double>(std::abs(b[i])));
  }
  return scale > 0 ? diff / scale : diff;
}

void BM_DiTForwardBf16Error(benchmark::State& state) {
  if (!t2a::nn::cpu_supports_bf16()) {
    state.SkipWithError(("bf16 needs " + t2a::nn::bf16_missing_features()).c_str());
    return;
  }
  const int d = 1024, c = 16, p = 400;
  const auto file = random_weights(dit_specs(24, d, c), {{"num_heads", "16"}});
  t2a::nn::DiTOptions opt;
  opt.pool = std::make_shared<ThreadPool>(2);
  auto fp32 = t2a::nn::DiT::load(file, opt);
  opt.precision = Precision::bf16;
  auto bf16 = t2a::nn::DiT::load(file, opt);
  std::vector<float> x(static_cast<std::size_t>(c) * p), cond(d), out32(static_cast<std::size_t>(2 * c) * p),
      out16(out32.size());
  fill(x.data(), x.size(), 5, 1.f);
  fill(cond.data(), cond.size(), 6, 1.f);
  t2a::nn::DiTTrace t32, t16;
  double worst_block = 0;
  for (auto _ : state) {
    fp32.forward(x.data(), p, cond.data(), out32.data(), &t32);
    bf16.forward(x.data(), p, cond.data(), out16.data(), &t16);
    for (std::size_t i = 0; i < t32.blocks.size(); ++i) {
      worst_block = std::max(worst_block, max_relative(t16.blocks[i].data(), t32.blocks[i].data(),
                                                       static_cast<std::size_t>(t32.blocks[i].size())));
    }
  }
  state.counters["max_rel_x_embed"] =
      max_relative(t16.x_embed.data(), t32.x_embed.data(), static_cast<std::size_t>(t32.x_embed.size()));
  state.counters["max_rel_block"] = worst_block;
  state.counters["max_rel_out"] = max_relative(out16.data(), out32.data(), out32.size());
}

void BM_DiTBlock(benchmark::State& state) { run_dit(state, 1); }
void BM_DiTForward(benchmark::State& state) { run_dit(state, 24); }

double encoder_flops(int size) {
  double f = 0;
  auto conv = [&](int hw_out, int cin, int cout, int k) { f += 2.0 * hw_out * hw_out * cin * cout * k * k; };
  int s = size / 2;
  conv(s, 3, 64, 7);
  s /= 2;
  const int widths[4] = {64, 128, 256, 512};
  int in = 64;
  for (int l = 0; l < 4; ++l) {
    if (l > 0) s /= 2;
    conv(s, in, widths[l], 3);
    conv(s, widths[l], widths[l], 3);
    if (l > 0) conv(s, in, widths[l], 1);
    conv(s, widths[l], widths[l], 3);
    conv(s, widths[l], widths[l], 3);
    in = widths[l];
  }
  return f;
}

void BM_Encoder(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  Precision precision;
  if (!precision_arg(state, 1, &precision)) return;
  const auto file = random_weights(resnet_specs(), {});
  auto net = t2a::nn::ResNet18GN::load(file, "", false, std::make_shared<ThreadPool>(threads));
  net.set_precision(precision);
  std::vector<float> img(3 * 128 * 128 * 2), z(1024);
  fill(img.data(), img.size(), 7, 127.f);
  for (float& v : img) v += 128.f;
  const t2a::nn::EncoderImage images[2] = {{img.data(), z.data()}, {img.data() + 3 * 128 * 128, z.data() + 512}};
  net.forward_batch(images, 2, 128, 128);
  for (auto _ : state) {
    net.forward_batch(images, 2, 128, 128);
    benchmark::DoNotOptimize(z.data());
  }
  set_gflops(state, 2 * encoder_flops(128));
}

void BM_EncoderOneImage(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  Precision precision;
  if (!precision_arg(state, 1, &precision)) return;
  const auto file = random_weights(resnet_specs(), {});
  auto net = t2a::nn::ResNet18GN::load(file, "", false, std::make_shared<ThreadPool>(threads));
  net.set_precision(precision);
  std::vector<float> img(3 * 128 * 128), z(512);
  fill(img.data(), img.size(), 7, 127.f);
  for (float& v : img) v += 128.f;
  net.forward(img.data(), 128, 128, z.data());
  for (auto _ : state) {
    net.forward(img.data(), 128, 128, z.data());
    benchmark::DoNotOptimize(z.data());
  }
  set_gflops(state, encoder_flops(128));
}

void BM_PeakFp32(benchmark::State& state) { t2a_bench::peak_fp32(state); }
void BM_PeakBf16(benchmark::State& state) { t2a_bench::peak_bf16(state); }

}  // namespace

BENCHMARK(BM_Gemm)
    ->ArgNames({"threads", "bf16"})
    ->ArgsProduct({{1, 2}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_BlockGemm)
    ->ArgNames({"threads", "bf16", "k", "n"})
    ->Args({2, 1, 1024, 3072})
    ->Args({2, 1, 1024, 1024})
    ->Args({2, 1, 1024, 4096})
    ->Args({2, 1, 4096, 1024})
    ->Args({1, 1, 1024, 3072})
    ->Args({1, 1, 1024, 1024})
    ->Args({1, 1, 1024, 4096})
    ->Args({1, 1, 4096, 1024})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_AttentionCore)
    ->ArgNames({"threads", "tokens", "heads", "bf16"})
    ->Args({1, 400, 16, 0})
    ->Args({2, 400, 16, 0})
    ->Args({1, 404, 8, 0})
    ->Args({2, 404, 8, 0})
    ->Args({1, 400, 16, 1})
    ->Args({2, 400, 16, 1})
    ->Args({1, 404, 8, 1})
    ->Args({2, 404, 8, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_DiTBlock)
    ->ArgNames({"threads", "bf16"})
    ->ArgsProduct({{1, 2}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_DiTForward)
    ->ArgNames({"threads", "bf16"})
    ->ArgsProduct({{1, 2}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(3.0);
BENCHMARK(BM_Encoder)
    ->ArgNames({"threads", "bf16"})
    ->ArgsProduct({{1, 2}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_EncoderOneImage)
    ->ArgNames({"threads", "bf16"})
    ->ArgsProduct({{1, 2}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_DiTForwardBf16Error)->Iterations(1)->Unit(benchmark::kSecond);
BENCHMARK(BM_PeakFp32)->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_PeakBf16)->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

BENCHMARK_MAIN();
