// The benchmarks' precision argument: 0 runs the fp32 path, 1 the bf16 path (skipped without AVX512_BF16).
#pragma once

#include <benchmark/benchmark.h>

#include <string>

#include <track2act/nn/gemm_bf16.hpp>

namespace t2a_bench {

// The precision of argument `index`; false (and the benchmark skipped, saying why) when bf16 cannot run here.
inline bool precision_arg(benchmark::State& state, int index, t2a::nn::Precision* precision) {
  *precision = state.range(index) != 0 ? t2a::nn::Precision::bf16 : t2a::nn::Precision::fp32;
  if (*precision == t2a::nn::Precision::bf16 && !t2a::nn::cpu_supports_bf16()) {
    state.SkipWithError(("bf16 needs " + t2a::nn::bf16_missing_features()).c_str());
    return false;
  }
  return true;
}

}  // namespace t2a_bench
