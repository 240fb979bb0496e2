// bf16 GEMM on AVX512_BF16: C = A B with A and B rounded to bfloat16 (round to nearest even) and the products
// accumulated in fp32 by `vdpbf16ps`, which multiplies two bf16 pairs and adds both products to an fp32 lane.
// The tiles handed to the epilogues are fp32 and have the fp32 kernel's geometry (kGemmMR x kGemmNR, row stride
// kGemmNR), so every epilogue of gemm.hpp works unchanged. Layouts (kpad = k rounded up to even, odd k padded with
// a zero):
//   bf16 packed A: strips of kGemmMR rows; strip s at s*MR*kpad holds element (r, kk) at
//                  (kk/2)*2*MR + 2r + kk%2: each row's pair (kk, kk+1) is one 32-bit word to broadcast.
//   bf16 packed B: panels of kGemmNR columns; panel p at p*NR*kpad holds element (kk, c) at
//                  (kk/2)*2*NR + 2c + kk%2: one 512-bit load gives 16 columns' pairs.
// The kernel is compiled for AVX512_BF16 with a target attribute and chosen at run time (cpu_supports_bf16), so a
// binary built for plain AVX-512 runs everywhere its fp32 kernel does. It exists only beside the AVX-512 fp32
// kernel (kGemmMR 12, kGemmNR 32); other builds report bf16 as unsupported. T2A_NN_NO_BF16 leaves it out.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include <track2act/core/error.hpp>
#include <track2act/core/thread_pool.hpp>
#include <track2act/nn/gemm.hpp>

#if defined(T2A_NN_KERNEL_AVX512) && !defined(T2A_NN_NO_BF16) && (defined(__x86_64__) || defined(__i386__)) && \
    (defined(__GNUC__) || defined(__clang__))
#define T2A_NN_BF16_KERNEL 1
#define T2A_NN_BF16_TARGET __attribute__((target("avx512f,avx512bw,avx512vl,avx512bf16")))
#else
#define T2A_NN_BF16_KERNEL 0
#define T2A_NN_BF16_TARGET
#endif

namespace t2a::nn {

// ---------------------------------------------------------------------------------------------------------------
// Precision of a model's products.

enum class Precision {
  fp32,       // the reference path (parity with PyTorch's fp32)
  bf16,       // bf16 products, fp32 accumulation; UnsupportedError where the processor lacks AVX512_BF16
  automatic,  // bf16 where the processor has it, fp32 elsewhere
};

inline const char* to_string(Precision p) {
  switch (p) {
    case Precision::fp32: return "fp32";
    case Precision::bf16: return "bf16";
    case Precision::automatic: return "auto";
  }
  return "?";
}

// "fp32" | "bf16" | "auto"; InvalidArgument naming the text otherwise.
inline Precision parse_precision(const std::string& text) {
  if (text == "fp32") return Precision::fp32;
  if (text == "bf16") return Precision::bf16;
  if (text == "auto") return Precision::automatic;
  throw InvalidArgument("precision '" + text + "': expected fp32, bf16 or auto");
}

// The instruction sets the bf16 kernel needs that this processor (or this build) lacks; empty when it can run.
inline std::string bf16_missing_features() {
#if T2A_NN_BF16_KERNEL
  static const std::string missing = [] {
    __builtin_cpu_init();
    std::string m;
    if (!__builtin_cpu_supports("avx512f")) m += " AVX512F";
    if (!__builtin_cpu_supports("avx512bw")) m += " AVX512BW";
    if (!__builtin_cpu_supports("avx512vl")) m += " AVX512VL";
    if (!__builtin_cpu_supports("avx512bf16")) m += " AVX512_BF16";
    return m.empty() ? m : m.substr(1);
  }();
  return missing;
#else
  return "a build with the AVX-512 kernel (this one was compiled without AVX-512 or with T2A_NN_NO_BF16)";
#endif
}

inline bool cpu_supports_bf16() { return bf16_missing_features().empty(); }

// The precision a model runs at when `requested` is asked for: automatic resolves by the processor; bf16 where it
// cannot run throws UnsupportedError naming what is missing.
inline Precision resolve_precision(Precision requested) {
  if (requested == Precision::automatic) return cpu_supports_bf16() ? Precision::bf16 : Precision::fp32;
  if (requested == Precision::bf16 && !cpu_supports_bf16()) {
    throw UnsupportedError("bf16 inference needs " + bf16_missing_features() + ", which this processor lacks");
  }
  return requested;
}

// ---------------------------------------------------------------------------------------------------------------
// Scalar conversions, bit-identical to vcvtneps2bf16: round to nearest even, denormals to signed zero, NaN kept.

inline std::uint16_t float_to_bf16(float f) {
  std::uint32_t u = 0;
  std::memcpy(&u, &f, sizeof u);
  if ((u & 0x7fffffffu) > 0x7f800000u) return static_cast<std::uint16_t>((u >> 16) | 0x40u);  // quiet NaN
  if ((u & 0x7f800000u) == 0) return static_cast<std::uint16_t>((u >> 16) & 0x8000u);         // denormal or 0
  u += 0x7fffu + ((u >> 16) & 1u);
  return static_cast<std::uint16_t>(u >> 16);
}

inline float bf16_to_float(std::uint16_t h) {
  const std::uint32_t u = static_cast<std::uint32_t>(h) << 16;
  float f = 0.f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

// f rounded to bf16 and back (what a product sees of an operand).
inline float round_to_bf16(float f) { return bf16_to_float(float_to_bf16(f)); }

using Bf16Buffer = AlignedBuffer<std::uint16_t>;

inline std::size_t bf16_kpad(int k) { return static_cast<std::size_t>(k + (k & 1)); }
inline std::size_t packed_a_bf16_size(int m, int k) { return gemm_strips(m) * kGemmMR * bf16_kpad(k); }
inline std::size_t packed_b_bf16_size(int k, int n) { return gemm_panels(n) * kGemmNR * bf16_kpad(k); }

namespace detail {

// Writes the pairs (src[2q], src[2q+1]) of a row of k floats, rounded to bf16, at dst + q * pair_stride (a zero
// pads an odd k).
T2A_NN_BF16_TARGET inline void store_bf16_pairs(const float* src, int k, std::uint16_t* dst, std::size_t pair_stride) {
  int i = 0;
#if T2A_NN_BF16_KERNEL
  for (; i + 16 <= k; i += 16) {
    const __m256i h = reinterpret_cast<__m256i>(_mm512_cvtneps_pbh(_mm512_loadu_ps(src + i)));
    alignas(32) std::uint32_t pairs[8];
    _mm256_store_si256(reinterpret_cast<__m256i*>(pairs), h);
    std::uint16_t* d = dst + static_cast<std::size_t>(i / 2) * pair_stride;
    for (int q = 0; q < 8; ++q) std::memcpy(d + static_cast<std::size_t>(q) * pair_stride, &pairs[q], 4);
  }
#endif
  for (; i < k; i += 2) {
    std::uint16_t* d = dst + static_cast<std::size_t>(i / 2) * pair_stride;
    d[0] = float_to_bf16(src[i]);
    d[1] = i + 1 < k ? float_to_bf16(src[i + 1]) : std::uint16_t{0};
  }
}

}  // namespace detail

namespace detail {

// One strip of an fp32 packed A (gemm.hpp layout) into bf16 packed-A layout.
T2A_NN_BF16_TARGET inline void repack_strip_bf16(const float* src, int k, std::uint16_t* dst) {
  constexpr int MR = kGemmMR;
  int kk = 0;
#if T2A_NN_BF16_KERNEL
  static_assert(MR == 12, "the bf16 repack interleaves 12-row strips");
  // Rows kk and kk+1 of the strip are 24 consecutive floats: v0[0..11] v1[0..11]; interleave them pairwise.
  const __m512i lo = _mm512_setr_epi32(0, 12, 1, 13, 2, 14, 3, 15, 4, 16, 5, 17, 6, 18, 7, 19);
  const __m512i hi = _mm512_setr_epi32(8, 20, 9, 21, 10, 22, 11, 23, 0, 0, 0, 0, 0, 0, 0, 0);
  for (; kk + 2 <= k; kk += 2) {
    const float* p = src + static_cast<std::size_t>(kk) * MR;
    const __m512 a = _mm512_loadu_ps(p);
    const __m512 b = _mm512_maskz_loadu_ps(0x00ff, p + 16);
    std::uint16_t* d = dst + static_cast<std::size_t>(kk) * MR;
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(d),
                        reinterpret_cast<__m256i>(_mm512_cvtneps_pbh(_mm512_permutex2var_ps(a, lo, b))));
    _mm_storeu_si128(
        reinterpret_cast<__m128i*>(d + 16),
        _mm256_castsi256_si128(reinterpret_cast<__m256i>(_mm512_cvtneps_pbh(_mm512_permutex2var_ps(a, hi, b)))));
  }
#endif
  for (; kk < k; kk += 2) {
    std::uint16_t* d = dst + static_cast<std::size_t>(kk) * MR;
    for (int r = 0; r < MR; ++r) {
      d[2 * r] = float_to_bf16(src[static_cast<std::size_t>(kk) * MR + static_cast<std::size_t>(r)]);
      d[2 * r + 1] =
          kk + 1 < k ? float_to_bf16(src[static_cast<std::size_t>(kk + 1) * MR + static_cast<std::size_t>(r)]) : 0;
    }
  }
}

}  // namespace detail

// An fp32 packed A (m, k) (gemm.hpp layout, as the fused producers write it) rounded into bf16 packed-A layout.
inline void repack_a_bf16(const float* packed, int m, int k, std::uint16_t* out, ThreadPool* pool = nullptr) {
  const std::size_t strips = gemm_strips(m);
  const std::size_t ks = static_cast<std::size_t>(k);
  const std::size_t kp = bf16_kpad(k);
  auto strip = [&](std::size_t s, int) {
    detail::repack_strip_bf16(packed + s * kGemmMR * ks, k, out + s * kGemmMR * kp);
  };
  if (pool == nullptr || pool->num_threads() == 1 || strips < 4) {
    for (std::size_t s = 0; s < strips; ++s) strip(s, 0);
  } else {
    pool->parallel_for(strips, strip);
  }
}

// The B operand in bf16, packed into column panels (see the layout above).
class PackedBBf16 {
 public:
  int k() const { return k_; }
  int n() const { return n_; }
  bool empty() const { return k_ == 0; }
  const std::uint16_t* panel(std::size_t p) const { return data_.data() + p * kGemmNR * bf16_kpad(k_); }
  // Element (kk, j) of B, widened to float.
  float at(int kk, int j) const {
    const std::size_t c = static_cast<std::size_t>(j % kGemmNR);
    return bf16_to_float(panel(static_cast<std::size_t>(
        j / kGemmNR))[static_cast<std::size_t>(kk / 2) * 2 * kGemmNR + 2 * c + static_cast<std::size_t>(kk & 1)]);
  }

  // Makes room for a (k, n) operand without packing anything (so later packs do not allocate).
  void reserve(int k, int n) { data_.reserve(packed_b_bf16_size(k, n)); }

  // B = W^T, W (n, k) fp32 with leading dimension ldw.
  void pack_transposed(const float* w, int n, int k, std::size_t ldw) {
    resize(k, n);
    const std::size_t n_padded = gemm_panels(n) * kGemmNR;
    for (std::size_t j = 0; j < n_padded; ++j) {
      std::uint16_t* dst = mutable_panel(j / kGemmNR) + 2 * (j % kGemmNR);
      if (j < static_cast<std::size_t>(n)) {
        detail::store_bf16_pairs(w + j * ldw, k, dst, 2 * kGemmNR);
      } else {
        for (std::size_t q = 0; q < bf16_kpad(k) / 2; ++q) dst[q * 2 * kGemmNR] = dst[q * 2 * kGemmNR + 1] = 0;
      }
    }
  }

  // B (k, n) fp32 with leading dimension ldb.
  void pack(const float* b, int k, int n, std::size_t ldb) {
    resize(k, n);
    const std::size_t kp = bf16_kpad(k);
    for (std::size_t p = 0; p < gemm_panels(n); ++p) {
      std::uint16_t* dst = mutable_panel(p);
      const int j0 = static_cast<int>(p) * kGemmNR;
      const int cols = std::min(kGemmNR, n - j0);
      for (std::size_t kk = 0; kk < kp; kk += 2) {
        const float* r0 = b + kk * ldb + static_cast<std::size_t>(j0);
        const float* r1 = kk + 1 < static_cast<std::size_t>(k) ? r0 + ldb : nullptr;
        interleave_rows(r0, r1, cols, dst + kk * kGemmNR);
      }
    }
  }

  // B = W^T, W (n, k) already bf16 (row-major, leading dimension ldw): the pairs are copied, nothing is rounded.
  void pack_transposed_bf16(const std::uint16_t* w, int n, int k, std::size_t ldw) {
    resize(k, n);
    const std::size_t kpairs = bf16_kpad(k) / 2;
    const std::size_t n_padded = gemm_panels(n) * kGemmNR;
    for (std::size_t j = 0; j < n_padded; ++j) {
      auto* dst = reinterpret_cast<std::uint32_t*>(mutable_panel(j / kGemmNR)) + j % kGemmNR;
      if (j >= static_cast<std::size_t>(n)) {
        for (std::size_t q = 0; q < kpairs; ++q) dst[q * kGemmNR] = 0;
        continue;
      }
      const std::uint16_t* row = w + j * ldw;
      for (std::size_t q = 0; q < kpairs; ++q) {
        const std::uint32_t lo = row[2 * q];
        const std::uint32_t hi = 2 * q + 1 < static_cast<std::size_t>(k) ? row[2 * q + 1] : 0u;
        dst[q * kGemmNR] = lo | (hi << 16);
      }
    }
  }

  // B (k, n) already bf16 (row-major, leading dimension ldb): rows kk and kk + 1 interleaved, nothing rounded.
  void pack_bf16(const std::uint16_t* b, int k, int n, std::size_t ldb) {
    resize(k, n);
    const std::size_t kp = bf16_kpad(k);
    for (std::size_t p = 0; p < gemm_panels(n); ++p) {
      auto* dst = reinterpret_cast<std::uint32_t*>(mutable_panel(p));
      const std::size_t j0 = p * kGemmNR;
      const int cols = std::min(kGemmNR, n - static_cast<int>(j0));
      for (std::size_t kk = 0; kk < kp; kk += 2, dst += kGemmNR) {
        const std::uint16_t* r0 = b + kk * ldb + j0;
        const std::uint16_t* r1 = kk + 1 < static_cast<std::size_t>(k) ? r0 + ldb : nullptr;
        for (int c = 0; c < cols; ++c) {
          const std::uint32_t hi = r1 ? r1[c] : 0u;
          dst[c] = static_cast<std::uint32_t>(r0[c]) | (hi << 16);
        }
        for (int c = cols; c < kGemmNR; ++c) dst[c] = 0;
      }
    }
  }

  // The same operand as an fp32 PackedB (a layer switching to bf16 at load).
  void from_packed(const PackedB& f) {
    resize(f.k(), f.n());
    const std::size_t kp = bf16_kpad(k_);
    for (std::size_t p = 0; p < gemm_panels(n_); ++p) {
      std::uint16_t* dst = mutable_panel(p);
      const float* src = f.panel(p);
      for (std::size_t kk = 0; kk < kp; ++kk) {
        for (std::size_t c = 0; c < static_cast<std::size_t>(kGemmNR); ++c) {
          const float v = kk < static_cast<std::size_t>(k_) ? src[kk * kGemmNR + c] : 0.f;
          dst[(kk / 2) * 2 * kGemmNR + 2 * c + (kk & 1)] = float_to_bf16(v);
        }
      }
    }
  }

  void release() {
    data_.release();
    k_ = 0;
    n_ = 0;
  }

 private:
  std::uint16_t* mutable_panel(std::size_t p) { return data_.data() + p * kGemmNR * bf16_kpad(k_); }

  // dst[2c] = r0[c], dst[2c + 1] = r1[c] (0 when r1 is null), for c < cols; zeros up to kGemmNR.
  T2A_NN_BF16_TARGET static void interleave_rows(const float* r0, const float* r1, int cols, std::uint16_t* dst) {
    int c = 0;
#if T2A_NN_BF16_KERNEL
    const __m512i lo = _mm512_setr_epi32(0, 16, 1, 17, 2, 18, 3, 19, 4, 20, 5, 21, 6, 22, 7, 23);
    const __m512i hi = _mm512_setr_epi32(8, 24, 9, 25, 10, 26, 11, 27, 12, 28, 13, 29, 14, 30, 15, 31);
    for (; c + 16 <= cols; c += 16) {
      const __m512 a = _mm512_loadu_ps(r0 + c);
      const __m512 b = r1 ? _mm512_loadu_ps(r1 + c) : _mm512_setzero_ps();
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst + 2 * c),
                          reinterpret_cast<__m256i>(_mm512_cvtneps_pbh(_mm512_permutex2var_ps(a, lo, b))));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst + 2 * c + 16),
                          reinterpret_cast<__m256i>(_mm512_cvtneps_pbh(_mm512_permutex2var_ps(a, hi, b))));
    }
#endif
    for (; c < cols; ++c) {
      dst[2 * c] = float_to_bf16(r0[c]);
      dst[2 * c + 1] = r1 ? float_to_bf16(r1[c]) : std::uint16_t{0};
    }
    for (; c < kGemmNR; ++c) dst[2 * c] = dst[2 * c + 1] = 0;
  }

  void resize(int k, int n) {
    if (k <= 0 || n <= 0) {
      throw InvalidArgument("PackedBBf16: bad shape (" + std::to_string(k) + ", " + std::to_string(n) + ")");
    }
    k_ = k;
    n_ = n;
    data_.reserve(packed_b_bf16_size(k, n));
  }
  int k_ = 0;
  int n_ = 0;
  Bf16Buffer data_;
};

namespace detail {

// The first Rows rows of tile (MR x NR fp32, row stride NR) (+)= A strip (kpairs pairs x MR) * B panel (kpairs
// pairs x NR); the others are left as they are. The strip is bf16 packed-A (kRows false: row r's pair q at
// a + 2r + q 2MR) or row-major (kRows true: at a + r lda + 2q). Each row's sums are the same for every Rows (one
// accumulator chain per row and half panel, in k order), so a strip's last rows cost only what they hold.
template <bool kRows, int Rows = kGemmMR>
T2A_NN_BF16_TARGET inline void micro_kernel_bf16(const std::uint16_t* a, std::size_t lda, const std::uint16_t* b,
                                                 int kpairs, float* tile, bool accumulate) {
#if T2A_NN_BF16_KERNEL
  static_assert(kGemmNR == 32, "the bf16 kernel reads 32-column panels");
  static_assert(Rows >= 1 && Rows <= kGemmMR, "a strip holds at most kGemmMR rows");
  constexpr int MR = Rows;
  constexpr int kPairStep = 2 * kGemmMR;  // packed-A strips are kGemmMR rows wide whatever Rows is
  const std::size_t row_step = kRows ? lda : 2;
  const std::size_t pair_step = kRows ? 2 : kPairStep;
  __m512 c0[MR];
  __m512 c1[MR];
  for (int r = 0; r < MR; ++r) {
    c0[r] = accumulate ? _mm512_loadu_ps(tile + r * kGemmNR) : _mm512_setzero_ps();
    c1[r] = accumulate ? _mm512_loadu_ps(tile + r * kGemmNR + 16) : _mm512_setzero_ps();
  }
  for (int q = 0; q < kpairs; ++q) {
    const __m512bh b0 = reinterpret_cast<__m512bh>(_mm512_loadu_si512(b));
    const __m512bh b1 = reinterpret_cast<__m512bh>(_mm512_loadu_si512(b + 32));
#if defined(__GNUC__)
#pragma GCC unroll 12
#endif
    for (int r = 0; r < MR; ++r) {
      std::int32_t pair = 0;
      std::memcpy(&pair, a + static_cast<std::size_t>(r) * row_step, sizeof pair);
      const __m512bh ar = reinterpret_cast<__m512bh>(_mm512_set1_epi32(pair));
      c0[r] = _mm512_dpbf16_ps(c0[r], ar, b0);
      c1[r] = _mm512_dpbf16_ps(c1[r], ar, b1);
    }
    a += pair_step;
    b += 2 * kGemmNR;
  }
  for (int r = 0; r < MR; ++r) {
    _mm512_storeu_ps(tile + r * kGemmNR, c0[r]);
    _mm512_storeu_ps(tile + r * kGemmNR + 16, c1[r]);
  }
#else
  (void)a, (void)lda, (void)b, (void)kpairs, (void)tile, (void)accumulate;
  throw UnsupportedError("bf16 GEMM: " + bf16_missing_features());
#endif
}

// acc (kGemmNR) = x B for one panel of a bf16 B, x as kpairs bf16 pairs.
T2A_NN_BF16_TARGET inline void gemv_panel_bf16(const std::uint16_t* b, const std::uint32_t* xp, int kpairs,
                                               float* acc) {
#if T2A_NN_BF16_KERNEL
  static_assert(kGemmNR == 32, "the bf16 kernel reads 32-column panels");
  __m512 a0 = _mm512_setzero_ps(), a1 = _mm512_setzero_ps(), a2 = _mm512_setzero_ps(), a3 = _mm512_setzero_ps();
  int q = 0;
  for (; q + 2 <= kpairs; q += 2) {
    const __m512bh x0 = reinterpret_cast<__m512bh>(_mm512_set1_epi32(static_cast<int>(xp[q])));
    const __m512bh x1 = reinterpret_cast<__m512bh>(_mm512_set1_epi32(static_cast<int>(xp[q + 1])));
    a0 = _mm512_dpbf16_ps(a0, x0, reinterpret_cast<__m512bh>(_mm512_loadu_si512(b)));
    a1 = _mm512_dpbf16_ps(a1, x0, reinterpret_cast<__m512bh>(_mm512_loadu_si512(b + 32)));
    a2 = _mm512_dpbf16_ps(a2, x1, reinterpret_cast<__m512bh>(_mm512_loadu_si512(b + 64)));
    a3 = _mm512_dpbf16_ps(a3, x1, reinterpret_cast<__m512bh>(_mm512_loadu_si512(b + 96)));
    b += 4 * kGemmNR;
  }
  if (q < kpairs) {
    const __m512bh x0 = reinterpret_cast<__m512bh>(_mm512_set1_epi32(static_cast<int>(xp[q])));
    a0 = _mm512_dpbf16_ps(a0, x0, reinterpret_cast<__m512bh>(_mm512_loadu_si512(b)));
    a1 = _mm512_dpbf16_ps(a1, x0, reinterpret_cast<__m512bh>(_mm512_loadu_si512(b + 32)));
  }
  _mm512_storeu_ps(acc, _mm512_add_ps(a0, a2));
  _mm512_storeu_ps(acc + 16, _mm512_add_ps(a1, a3));
#else
  (void)b, (void)xp, (void)kpairs, (void)acc;
  throw UnsupportedError("bf16 GEMV: " + bf16_missing_features());
#endif
}

}  // namespace detail

#ifndef T2A_NN_GEMM_BF16_KC
// k block of the bf16 GEMM. 1024 (a panel's B block of 64 KiB, from L2) measured 2-3% faster than 256 or 512 on
// the 400x1024x4096 product (Zen 4, one thread): fewer passes of the tiles through memory.
#define T2A_NN_GEMM_BF16_KC 1024
#endif

namespace detail {

// The driver of both A layouts: lda 0 means bf16 packed A, otherwise row-major with that leading dimension.
template <bool kRows, class Epilogue>
void gemm_bf16_driver(const std::uint16_t* a, std::size_t lda, int m, const PackedBBf16& b, Epilogue&& epilogue,
                      ThreadPool* pool) {
  const int k = b.k();
  const int n = b.n();
  const std::size_t strips = gemm_strips(m);
  const std::size_t panels = gemm_panels(n);
  const std::size_t kp = bf16_kpad(k);
  constexpr std::size_t kc_max = T2A_NN_GEMM_BF16_KC;
  static_assert(kc_max % 2 == 0, "the bf16 k block holds whole pairs");
  constexpr std::size_t kTiles = 8;
  auto strip_at = [&](std::size_t s, std::size_t k0) {
    return kRows ? a + s * kGemmMR * lda + k0 : a + s * kGemmMR * kp + k0 * kGemmMR;
  };
  auto run_panel = [&](std::size_t p, std::size_t s0, std::size_t s1) {
    alignas(64) float tiles[kTiles][kGemmMR * kGemmNR];
    const std::uint16_t* bp = b.panel(p);
    const int j0 = static_cast<int>(p) * kGemmNR;
    const int cols = std::min(kGemmNR, n - j0);
    for (std::size_t sb = s0; sb < s1; sb += kTiles) {
      const std::size_t se = std::min(s1, sb + kTiles);
      for (std::size_t k0 = 0; k0 < kp; k0 += kc_max) {
        const int kpairs = static_cast<int>(std::min(kc_max, kp - k0) / 2);
        for (std::size_t s = sb; s < se; ++s) {
          const std::uint16_t* as = strip_at(s, k0);
          const std::uint16_t* bs = bp + k0 * kGemmNR;
          const int rows = m - static_cast<int>(s) * kGemmMR;  // the last strip may hold fewer than kGemmMR
          if (rows <= 4) {
            micro_kernel_bf16<kRows, 4>(as, lda, bs, kpairs, tiles[s - sb], k0 > 0);
          } else if (rows <= 8) {
            micro_kernel_bf16<kRows, 8>(as, lda, bs, kpairs, tiles[s - sb], k0 > 0);
          } else {
            micro_kernel_bf16<kRows>(as, lda, bs, kpairs, tiles[s - sb], k0 > 0);
          }
        }
      }
      for (std::size_t s = sb; s < se; ++s) {
        const int i0 = static_cast<int>(s) * kGemmMR;
        epilogue(i0, std::min(kGemmMR, m - i0), j0, cols, static_cast<const float*>(tiles[s - sb]));
      }
    }
  };
  for_each_panel_block(panels, strips, pool, run_panel);
}

}  // namespace detail

// C = A B for a bf16 packed A (m, k) and a bf16 packed B (k, n); each fp32 tile goes to
//   epilogue(int i0, int rows, int j0, int cols, const float* tile)   tile: rows x cols values, row stride kGemmNR,
// exactly as gemm_packed does. Panels (and, when there are few, row blocks) are spread over the pool.
template <class Epilogue>
void gemm_packed_bf16(const std::uint16_t* packed_a, int m, const PackedBBf16& b, Epilogue&& epilogue,
                      ThreadPool* pool = nullptr) {
  detail::gemm_bf16_driver<false>(packed_a, 0, m, b, std::forward<Epilogue>(epilogue), pool);
}

// The same for a row-major bf16 A (rows of lda >= bf16_kpad(k) values, a zero after an odd k) that holds
// gemm_strips(m) * kGemmMR rows: the rows past m are read (and their results dropped), so they must be finite
// (bf16_rows_from_float zeroes them). No packing pass: a producer writes A's rows once, contiguously.
template <class Epilogue>
void gemm_rows_bf16(const std::uint16_t* a, std::size_t lda, int m, const PackedBBf16& b, Epilogue&& epilogue,
                    ThreadPool* pool = nullptr) {
  detail::gemm_bf16_driver<true>(a, lda, m, b, std::forward<Epilogue>(epilogue), pool);
}

namespace detail {

// dst[0 .. n) = src[0 .. n) rounded to bf16 (no padding written).
T2A_NN_BF16_TARGET inline void bf16_values(const float* src, int n, std::uint16_t* dst) {
  int i = 0;
#if T2A_NN_BF16_KERNEL
  for (; i + 16 <= n; i += 16) {
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst + i),
                        reinterpret_cast<__m256i>(_mm512_cvtneps_pbh(_mm512_loadu_ps(src + i))));
  }
#endif
  for (; i < n; ++i) dst[i] = float_to_bf16(src[i]);
}

// dst[0 .. kpad) = src[0 .. k) rounded to bf16, then a zero when k is odd.
inline void bf16_row(const float* src, int k, std::uint16_t* dst) {
  bf16_values(src, k, dst);
  if (k & 1) dst[k] = 0;
}

}  // namespace detail

// Rounds the row-major (m, k) fp32 matrix x (leading dimension ldx) into row-major bf16 rows of ldo values for
// gemm_rows_bf16, including the zero rows up to a whole strip. Rows are spread over the pool.
inline void bf16_rows_from_float(const float* x, int m, int k, std::size_t ldx, std::uint16_t* out, std::size_t ldo,
                                 ThreadPool* pool = nullptr) {
  const std::size_t rows = gemm_strips(m) * kGemmMR;
  auto row = [&](std::size_t i, int) {
    std::uint16_t* dst = out + i * ldo;
    if (i < static_cast<std::size_t>(m)) {
      detail::bf16_row(x + i * ldx, k, dst);
    } else {
      std::fill(dst, dst + bf16_kpad(k), std::uint16_t{0});
    }
  };
  if (pool != nullptr && pool->num_threads() > 1 && m >= 4 * kGemmMR) {
    pool->parallel_for(rows, row);
  } else {
    for (std::size_t i = 0; i < rows; ++i) row(i, 0);
  }
}

// C[i, j] = bf16(v + bias[j]) into row-major bf16 rows (leading dimension ldc): a product whose result is the next
// product's bf16 operand, rounded once as the tile leaves the kernel.
struct StoreBiasBf16 {
  std::uint16_t* c;
  std::size_t ldc;
  const float* bias;  // may be null
  void operator()(int i0, int rows, int j0, int cols, const float* tile) const {
    alignas(64) float v[kGemmNR < 16 ? 16 : kGemmNR];
    for (int r = 0; r < rows; ++r) {
      const float* t = tile + r * kGemmNR;
      for (int q = 0; q < cols; ++q) v[q] = t[q] + (bias != nullptr ? bias[j0 + q] : 0.f);
      detail::bf16_values(v, cols, c + static_cast<std::size_t>(i0 + r) * ldc + static_cast<std::size_t>(j0));
    }
  }
};

// Size (values) of the row-major bf16 A of gemm_rows_bf16 for (m, k) with lda = bf16_kpad(k).
inline std::size_t rows_bf16_size(int m, int k) { return gemm_strips(m) * kGemmMR * bf16_kpad(k); }

namespace detail {

// Rows [0, count) of ys (leading dimension ldy) += xs' pairs (count rows of kpairs at pair_stride) times the pairs
// [q0, q0 + kpairs) of B, panel by panel over the pool. Each row's sums are the same whatever count is: a panel's
// B block is read once for all rows (from memory for the first, from cache for the others).
inline void gemv_bf16_block(const PackedBBf16& b, const std::uint32_t* pairs, std::size_t pair_stride, int count,
                            int q0, int kpairs, float* ys, std::size_t ldy, ThreadPool* pool) {
  const int n = b.n();
  const std::size_t panels = gemm_panels(n);
  auto run = [&](std::size_t p, int) {
    alignas(64) float acc[kGemmNR];
    const int j0 = static_cast<int>(p) * kGemmNR;
    const int cols = std::min(kGemmNR, n - j0);
    for (int r = 0; r < count; ++r) {
      gemv_panel_bf16(b.panel(p) + static_cast<std::size_t>(q0) * 2 * kGemmNR,
                      pairs + static_cast<std::size_t>(r) * pair_stride, kpairs, acc);
      float* y = ys + static_cast<std::size_t>(r) * ldy;
      for (int c = 0; c < cols; ++c) y[j0 + c] += acc[c];
    }
  };
  if (pool != nullptr && panels >= 8) {
    pool->parallel_for(panels, run);
  } else {
    for (std::size_t p = 0; p < panels; ++p) run(p, 0);
  }
}

// x's values [2 q0, 2 (q0 + kpairs)) of a row of k, rounded to bf16 pairs.
inline void bf16_pairs(const float* x, int k, int q0, int kpairs, std::uint32_t* pairs) {
  for (int q = 0; q < kpairs; ++q) {
    const int kk = 2 * (q0 + q);
    const std::uint32_t lo = float_to_bf16(x[kk]);
    const std::uint32_t hi = kk + 1 < k ? float_to_bf16(x[kk + 1]) : 0u;
    pairs[q] = lo | (hi << 16);
  }
}

constexpr int kGemvBlockPairs = 4096;  // k in blocks of 8192 values

}  // namespace detail

// y (n) = x (k) B (+ bias) for one row, straight from a bf16 packed B (memory bound; panels over the pool). x is
// rounded to bf16 pairs on the stack, k in blocks of 8192.
inline void gemv_bf16(const PackedBBf16& b, const float* x, const float* bias, float* y, ThreadPool* pool = nullptr) {
  const int k = b.k();
  alignas(64) std::uint32_t pairs[detail::kGemvBlockPairs];
  for (int j = 0; j < b.n(); ++j) y[j] = bias ? bias[j] : 0.f;
  const int kpairs_all = static_cast<int>(bf16_kpad(k) / 2);
  for (int q0 = 0; q0 < kpairs_all; q0 += detail::kGemvBlockPairs) {
    const int kpairs = std::min(detail::kGemvBlockPairs, kpairs_all - q0);
    detail::bf16_pairs(x, k, q0, kpairs, pairs);
    detail::gemv_bf16_block(b, pairs, 0, 1, q0, kpairs, y, 0, pool);
  }
}

// gemv_bf16 of `count` rows xs (leading dimension ldx) into ys (leading dimension ldy), each row bit for bit what
// gemv_bf16 gives it, with B read from memory once for all of them. Allocates the rows' pairs.
inline void gemv_bf16_rows(const PackedBBf16& b, const float* xs, int count, std::size_t ldx, const float* bias,
                           float* ys, std::size_t ldy, ThreadPool* pool = nullptr) {
  if (count <= 0) return;
  const int k = b.k();
  const std::size_t rows = static_cast<std::size_t>(count);
  for (std::size_t r = 0; r < rows; ++r) {
    for (int j = 0; j < b.n(); ++j) ys[r * ldy + static_cast<std::size_t>(j)] = bias ? bias[j] : 0.f;
  }
  const int kpairs_all = static_cast<int>(bf16_kpad(k) / 2);
  const std::size_t stride = static_cast<std::size_t>(std::min(detail::kGemvBlockPairs, kpairs_all));
  std::vector<std::uint32_t> pairs(rows * stride);
  for (int q0 = 0; q0 < kpairs_all; q0 += detail::kGemvBlockPairs) {
    const int kpairs = std::min(detail::kGemvBlockPairs, kpairs_all - q0);
    for (std::size_t r = 0; r < rows; ++r) detail::bf16_pairs(xs + r * ldx, k, q0, kpairs, pairs.data() + r * stride);
    detail::gemv_bf16_block(b, pairs.data(), stride, count, q0, kpairs, ys, ldy, pool);
  }
}

}  // namespace t2a::nn
