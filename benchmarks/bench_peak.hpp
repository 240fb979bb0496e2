// The machine's peak throughput, for benchmarks that report a fraction of it in the same run: kChains independent
// chains of vfmadd231ps (fp32) or vdpbf16ps (bf16) in registers on every thread of a pool, so that latency never
// limits. peak_fp32 / peak_bf16 are benchmark bodies (argument 0: the thread count; counter GFLOP/s).
#pragma once

#include <benchmark/benchmark.h>

#include <cstddef>
#include <vector>

#include <track2act/core/thread_pool.hpp>
#include <track2act/nn/gemm_bf16.hpp>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace t2a_bench {

// Counter GFLOP/s of `flops` floating-point operations per iteration (multiply-adds count 2).
inline void set_gflops(benchmark::State& state, double flops) {
  state.counters["GFLOP/s"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}

// Peak throughput: kChains independent accumulator chains per thread, so that latency never limits.
constexpr int kChains = 16;
constexpr long kPeakIterations = 1 << 20;

#if T2A_NN_BF16_KERNEL
T2A_NN_BF16_TARGET inline double peak_bf16_loop() {
  __m512 acc[kChains];
  for (auto& a : acc) a = _mm512_setzero_ps();
  const __m512bh x = reinterpret_cast<__m512bh>(_mm512_set1_epi32(0x3f803f80));  // (1, 1)
  const __m512bh y = reinterpret_cast<__m512bh>(_mm512_set1_epi32(0x00010001));  // tiny, so nothing overflows
  for (long i = 0; i < kPeakIterations; ++i) {
    for (auto& a : acc) a = _mm512_dpbf16_ps(a, x, y);
  }
  __m512 s = _mm512_setzero_ps();
  for (auto& a : acc) s = _mm512_add_ps(s, a);
  return _mm512_reduce_add_ps(s);
}
#endif

#if defined(__AVX512F__)
inline double peak_fp32_loop() {
  __m512 acc[kChains];
  for (auto& a : acc) a = _mm512_setzero_ps();
  const __m512 x = _mm512_set1_ps(1.f), y = _mm512_set1_ps(1e-30f);
  for (long i = 0; i < kPeakIterations; ++i) {
    for (auto& a : acc) a = _mm512_fmadd_ps(x, y, a);
  }
  __m512 s = _mm512_setzero_ps();
  for (auto& a : acc) s = _mm512_add_ps(s, a);
  return _mm512_reduce_add_ps(s);
}
#endif

// Runs `loop` on every worker of a pool of `threads`; flops per thread per call: kPeakIterations kChains `per_op`.
template <class Loop>
void run_peak(benchmark::State& state, Loop loop, double flops_per_op) {
  const int threads = static_cast<int>(state.range(0));
  t2a::ThreadPool pool(threads);
  std::vector<double> sink(static_cast<std::size_t>(threads));
  for (auto _ : state) {
    pool.on_each_worker([&](int worker, int) { sink[static_cast<std::size_t>(worker)] = loop(); });
    benchmark::DoNotOptimize(sink.data());
  }
  set_gflops(state, static_cast<double>(threads) * kPeakIterations * kChains * flops_per_op);
}

inline void peak_fp32(benchmark::State& state) {
#if defined(__AVX512F__)
  run_peak(state, peak_fp32_loop, 32.0);  // 16 lanes x multiply-add
#else
  state.SkipWithError("the fp32 peak kernel is written for AVX-512");
#endif
}

inline void peak_bf16(benchmark::State& state) {
#if T2A_NN_BF16_KERNEL
  if (!t2a::nn::cpu_supports_bf16()) {
    state.SkipWithError(("bf16 needs " + t2a::nn::bf16_missing_features()).c_str());
    return;
  }
  run_peak(state, peak_bf16_loop, 64.0);  // 16 lanes x two multiply-adds
#else
  state.SkipWithError(("bf16 needs " + t2a::nn::bf16_missing_features()).c_str());
#endif
}

}  // namespace t2a_bench
