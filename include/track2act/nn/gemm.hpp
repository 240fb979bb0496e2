// Single-precision GEMM for the network layers: C = A B with A (m, k) activations and B (k, n) packed once
// (weights are packed at load time). A register-blocked micro-kernel (AVX-512, AVX2+FMA, or portable scalar,
// chosen at compile time) computes MR x NR tiles over the full k, then hands each tile to an epilogue functor
// (bias, GELU, gated residual, packing for the next GEMM, ...) so that elementwise work happens while the tile
// is in L1. Layouts:
//   packed A: strips of kGemmMR rows; strip s holds rows s*MR.. with element (r, kk) at s*MR*k + kk*MR + r,
//             rows past m zero-filled. Size packed_a_size(m, k).
//   packed B: panels of kGemmNR columns; panel p holds columns p*NR.. with element (kk, c) at p*NR*k + kk*NR + c,
//             columns past n zero-filled.
// Defining T2A_NN_NO_AVX512 (AVX2 kernel) or T2A_NN_PORTABLE_KERNEL (scalar kernel) overrides the choice.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstring>
#include <memory>
#include <new>
#include <string>

#include <track2act/core/error.hpp>
#include <track2act/core/thread_pool.hpp>

#if defined(T2A_NN_PORTABLE_KERNEL)
#define T2A_NN_KERNEL_SCALAR 1
#elif defined(__AVX512F__) && !defined(T2A_NN_NO_AVX512)
#define T2A_NN_KERNEL_AVX512 1
#elif defined(__AVX2__) && defined(__FMA__)
#define T2A_NN_KERNEL_AVX2 1
#else
#define T2A_NN_KERNEL_SCALAR 1
#endif
#if defined(T2A_NN_KERNEL_AVX512) || defined(T2A_NN_KERNEL_AVX2)
#include <immintrin.h>
#endif

namespace t2a::nn {

// ---------------------------------------------------------------------------------------------------------------
// Aligned (64-byte), uninitialised storage that only reallocates when asked for more than it holds.

template <class T>
class AlignedBuffer {
 public:
  AlignedBuffer() = default;
  explicit AlignedBuffer(std::size_t n) { reserve(n); }
  AlignedBuffer(AlignedBuffer&&) noexcept = default;
  AlignedBuffer& operator=(AlignedBuffer&&) noexcept = default;

  // Ensures room for n elements; the contents are lost when it grows.
  T* reserve(std::size_t n) {
    if (n > capacity_) {
      data_.reset(static_cast<T*>(::operator new[](n * sizeof(T), std::align_val_t{64})));
      capacity_ = n;
    }
    return data_.get();
  }
  // Frees the storage.
  void release() {
    data_.reset();
    capacity_ = 0;
  }
  T* data() { return data_.get(); }
  const T* data() const { return data_.get(); }
  std::size_t capacity() const { return capacity_; }

 private:
  struct Free {
    void operator()(T* p) const { ::operator delete[](p, std::align_val_t{64}); }
  };
  std::unique_ptr<T[], Free> data_;
  std::size_t capacity_ = 0;
};

using FloatBuffer = AlignedBuffer<float>;

// ---------------------------------------------------------------------------------------------------------------
// Vector abstraction for the micro-kernel.

namespace detail {

#if defined(T2A_NN_KERNEL_AVX512)
struct Vec {
  static constexpr int width = 16;
  __m512 v;
  static Vec zero() { return {_mm512_setzero_ps()}; }
  static Vec load(const float* p) { return {_mm512_loadu_ps(p)}; }
  static Vec broadcast(const float* p) { return {_mm512_set1_ps(*p)}; }
  void store(float* p) const { _mm512_storeu_ps(p, v); }
  void fma(Vec a, Vec b) { v = _mm512_fmadd_ps(a.v, b.v, v); }
};
inline constexpr int kMR = 12;
#elif defined(T2A_NN_KERNEL_AVX2)
struct Vec {
  static constexpr int width = 8;
  __m256 v;
  static Vec zero() { return {_mm256_setzero_ps()}; }
  static Vec load(const float* p) { return {_mm256_loadu_ps(p)}; }
  static Vec broadcast(const float* p) { return {_mm256_broadcast_ss(p)}; }
  void store(float* p) const { _mm256_storeu_ps(p, v); }
  void fma(Vec a, Vec b) { v = _mm256_fmadd_ps(a.v, b.v, v); }
};
inline constexpr int kMR = 6;
#else
struct Vec {
  static constexpr int width = 4;
  float v[4];
  static Vec zero() { return {{0.f, 0.f, 0.f, 0.f}}; }
  static Vec load(const float* p) { return {{p[0], p[1], p[2], p[3]}}; }
  static Vec broadcast(const float* p) { return {{*p, *p, *p, *p}}; }
  void store(float* p) const {
    for (int i = 0; i < 4; ++i) p[i] = v[i];
  }
  void fma(Vec a, Vec b) {
    for (int i = 0; i < 4; ++i) v[i] += a.v[i] * b.v[i];
  }
};
inline constexpr int kMR = 4;
#endif

}  // namespace detail

inline constexpr int kGemmMR = detail::kMR;
#ifndef T2A_NN_GEMM_KC
#define T2A_NN_GEMM_KC 256  // k block of the GEMM (B block of a panel: KC x NR floats)
#endif
inline constexpr int kGemmNR = 2 * detail::Vec::width;

inline std::size_t gemm_strips(int m) { return static_cast<std::size_t>((m + kGemmMR - 1) / kGemmMR); }
inline std::size_t gemm_panels(int n) { return static_cast<std::size_t>((n + kGemmNR - 1) / kGemmNR); }
inline std::size_t packed_a_size(int m, int k) { return gemm_strips(m) * kGemmMR * static_cast<std::size_t>(k); }
inline std::size_t packed_b_size(int k, int n) { return gemm_panels(n) * kGemmNR * static_cast<std::size_t>(k); }
// Index of element (i, kk) of an (m, k) matrix in packed-A layout.
inline std::size_t packed_a_index(int i, int kk, int k) {
  return static_cast<std::size_t>(i / kGemmMR) * kGemmMR * static_cast<std::size_t>(k) +
         static_cast<std::size_t>(kk) * kGemmMR + static_cast<std::size_t>(i % kGemmMR);
}

// Packs strips [s0, s1) of the row-major (m, k) matrix a (leading dimension lda) into packed-A layout at out.
inline void pack_a_strips(const float* a, int m, int k, std::size_t lda, float* out, std::size_t s0, std::size_t s1) {
  constexpr int MR = kGemmMR;
  const std::size_t ks = static_cast<std::size_t>(k);
  for (std::size_t s = s0; s < s1; ++s) {
    float* dst = out + s * MR * ks;
    const int r0 = static_cast<int>(s) * MR;
    const int rows = std::min(MR, m - r0);
    if (rows == MR) {
      const float* src[MR];
      for (int r = 0; r < MR; ++r) src[r] = a + static_cast<std::size_t>(r0 + r) * lda;
      for (std::size_t kk = 0; kk < ks; ++kk) {
        for (int r = 0; r < MR; ++r) dst[kk * MR + static_cast<std::size_t>(r)] = src[r][kk];
      }
    } else {
      for (std::size_t kk = 0; kk < ks; ++kk) {
        for (int r = 0; r < MR; ++r) {
          dst[kk * MR + static_cast<std::size_t>(r)] = r < rows ? a[static_cast<std::size_t>(r0 + r) * lda + kk] : 0.f;
        }
      }
    }
  }
}

// Packs all of a; with a pool, strips are spread over its workers.
inline void pack_a(const float* a, int m, int k, std::size_t lda, float* out, ThreadPool* pool = nullptr) {
  const std::size_t strips = gemm_strips(m);
  if (pool == nullptr || pool->num_threads() == 1 || strips < 4) {
    pack_a_strips(a, m, k, lda, out, 0, strips);
    return;
  }
  const std::size_t chunk = 4;
  pool->parallel_for((strips + chunk - 1) / chunk, [&](std::size_t c, int) {
    pack_a_strips(a, m, k, lda, out, c * chunk, std::min(strips, (c + 1) * chunk));
  });
}

// Zero-fills the padding rows of a packed A (rows m .. end of the last strip), for producers that write
// packed A element by element.
inline void zero_packed_a_padding(float* packed, int m, int k) {
  const int rows_total = static_cast<int>(gemm_strips(m)) * kGemmMR;
  for (int i = m; i < rows_total; ++i) {
    for (int kk = 0; kk < k; ++kk) packed[packed_a_index(i, kk, k)] = 0.f;
  }
}

// The B operand, packed into column panels. Either from B (k, n) row-major or from W (n, k) row-major as B = W^T
// (a Linear weight, or the keys of attention).
class PackedB {
 public:
  int k() const { return k_; }
  int n() const { return n_; }
  const float* panel(std::size_t p) const { return data_.data() + p * kGemmNR * static_cast<std::size_t>(k_); }
  float* data() { return data_.data(); }

  // Element (kk, j) of B.
  float at(int kk, int j) const {
    return panel(static_cast<std::size_t>(
        j / kGemmNR))[static_cast<std::size_t>(kk) * kGemmNR + static_cast<std::size_t>(j % kGemmNR)];
  }
  bool empty() const { return k_ == 0; }

  // Makes room for a (k, n) operand without packing anything (so later packs do not allocate).
  void reserve(int k, int n) { data_.reserve(packed_b_size(k, n)); }
  // Frees the storage (a layer that switched to bf16 keeps only its bf16 copy).
  void release() {
    data_.release();
    k_ = 0;
    n_ = 0;
  }

  // B = W^T, W (n, k) with leading dimension ldw.
  void pack_transposed(const float* w, int n, int k, std::size_t ldw) {
    resize(k, n);
    const std::size_t ks = static_cast<std::size_t>(k);
    for (std::size_t p = 0; p < gemm_panels(n); ++p) {
      float* dst = data_.data() + p * kGemmNR * ks;
      for (int c = 0; c < kGemmNR; ++c) {
        const int j = static_cast<int>(p) * kGemmNR + c;
        if (j < n) {
          const float* src = w + static_cast<std::size_t>(j) * ldw;
          for (std::size_t kk = 0; kk < ks; ++kk) dst[kk * kGemmNR + static_cast<std::size_t>(c)] = src[kk];
        } else {
          for (std::size_t kk = 0; kk < ks; ++kk) dst[kk * kGemmNR + static_cast<std::size_t>(c)] = 0.f;
        }
      }
    }
  }

  // B (k, n) with leading dimension ldb.
  void pack(const float* b, int k, int n, std::size_t ldb) {
    resize(k, n);
    const std::size_t ks = static_cast<std::size_t>(k);
    for (std::size_t p = 0; p < gemm_panels(n); ++p) {
      float* dst = data_.data() + p * kGemmNR * ks;
      const int j0 = static_cast<int>(p) * kGemmNR;
      const int cols = std::min(kGemmNR, n - j0);
      for (std::size_t kk = 0; kk < ks; ++kk) {
        const float* src = b + kk * ldb + static_cast<std::size_t>(j0);
        float* d = dst + kk * kGemmNR;
        for (int c = 0; c < cols; ++c) d[c] = src[c];
        for (int c = cols; c < kGemmNR; ++c) d[c] = 0.f;
      }
    }
  }

 private:
  void resize(int k, int n) {
    if (k <= 0 || n <= 0) {
      throw InvalidArgument("PackedB: bad shape (" + std::to_string(k) + ", " + std::to_string(n) + ")");
    }
    k_ = k;
    n_ = n;
    data_.reserve(packed_b_size(k, n));
  }
  int k_ = 0;
  int n_ = 0;
  FloatBuffer data_;
};

namespace detail {

// tile (MR x NR, row stride NR) (+)= A strip (k x MR) * B panel (k x NR); adds to the tile when `accumulate`.
inline void micro_kernel(const float* a, const float* b, int k, float* tile, bool accumulate) {
  constexpr int MR = kMR;
  Vec c0[MR];
  Vec c1[MR];
  for (int r = 0; r < MR; ++r) {
    c0[r] = accumulate ? Vec::load(tile + r * 2 * Vec::width) : Vec::zero();
    c1[r] = accumulate ? Vec::load(tile + r * 2 * Vec::width + Vec::width) : Vec::zero();
  }
  for (int kk = 0; kk < k; ++kk) {
    const Vec b0 = Vec::load(b);
    const Vec b1 = Vec::load(b + Vec::width);
#if defined(__GNUC__)
#pragma GCC unroll 16
#endif
    for (int r = 0; r < MR; ++r) {
      const Vec ar = Vec::broadcast(a + r);
      c0[r].fma(ar, b0);
      c1[r].fma(ar, b1);
    }
    a += MR;
    b += 2 * Vec::width;
  }
  for (int r = 0; r < MR; ++r) {
    c0[r].store(tile + r * 2 * Vec::width);
    c1[r].store(tile + r * 2 * Vec::width + Vec::width);
  }
}

// Calls run_panel(p, s0, s1) over every panel p and strip range: the panels (column blocks) spread over the pool's
// workers, and the strips split too when there are few panels, so that every worker gets several items. The last
// 2 x threads items are cut into up to 4 strip ranges each: the workers then finish within a quarter of an item of
// each other, where a worker that took the last whole panel would keep the others waiting up to a panel's time.
template <class RunPanel>
void for_each_panel_block(std::size_t panels, std::size_t strips, ThreadPool* pool, RunPanel&& run_panel) {
  const int threads = pool == nullptr ? 1 : pool->num_threads();
  if (threads == 1) {
    for (std::size_t p = 0; p < panels; ++p) run_panel(p, std::size_t{0}, strips);
    return;
  }
  std::size_t row_chunks = 1;
  while (panels * row_chunks < static_cast<std::size_t>(4 * threads) && row_chunks * 2 <= strips) row_chunks *= 2;
  const std::size_t strips_per_chunk = (strips + row_chunks - 1) / row_chunks;
  const std::size_t blocks = panels * row_chunks;
  const std::size_t tail = std::min(blocks, static_cast<std::size_t>(2 * threads));
  const std::size_t cuts = std::min<std::size_t>(4, strips_per_chunk);
  const std::size_t whole = blocks - tail;
  auto run_block = [&](std::size_t block, std::size_t cut, std::size_t num_cuts) {
    const std::size_t p = block / row_chunks;
    const std::size_t b0 = (block % row_chunks) * strips_per_chunk;
    const std::size_t b1 = std::min(strips, b0 + strips_per_chunk);
    if (b0 >= b1) return;
    const std::size_t per_cut = (b1 - b0 + num_cuts - 1) / num_cuts;
    const std::size_t s0 = b0 + cut * per_cut;
    if (s0 < b1) run_panel(p, s0, std::min(b1, s0 + per_cut));
  };
  pool->parallel_for(whole + tail * cuts, [&](std::size_t item, int) {
    if (item < whole) {
      run_block(item, 0, 1);
    } else {
      run_block(whole + (item - whole) / cuts, (item - whole) % cuts, cuts);
    }
  });
}

}  // namespace detail

// C = A B for packed A (m, k) and packed B (k, n); each tile goes to
//   epilogue(int i0, int rows, int j0, int cols, const float* tile)   tile: rows x cols values, row stride kGemmNR.
// Panels (column blocks) are spread over the pool's workers; the epilogue must be safe for disjoint tiles.
template <class Epilogue>
void gemm_packed(const float* packed_a, int m, const PackedB& b, Epilogue&& epilogue, ThreadPool* pool = nullptr) {
  const int k = b.k();
  const int n = b.n();
  const std::size_t strips = gemm_strips(m);
  const std::size_t panels = gemm_panels(n);
  const std::size_t ks = static_cast<std::size_t>(k);
  // k is cut into blocks of kc so that the B block of a panel (kc x NR) stays in L1 while the strips pass over
  // it; the tiles of up to kTiles strips accumulate on the stack between blocks.
  constexpr std::size_t kc_max = T2A_NN_GEMM_KC;
  constexpr std::size_t kTiles = 8;
  auto run_panel = [&](std::size_t p, std::size_t s0, std::size_t s1) {
    alignas(64) float tiles[kTiles][kGemmMR * kGemmNR];
    const float* bp = b.panel(p);
    const int j0 = static_cast<int>(p) * kGemmNR;
    const int cols = std::min(kGemmNR, n - j0);
    for (std::size_t sb = s0; sb < s1; sb += kTiles) {
      const std::size_t se = std::min(s1, sb + kTiles);
      for (std::size_t k0 = 0; k0 < ks; k0 += kc_max) {
        const int kc = static_cast<int>(std::min(kc_max, ks - k0));
        for (std::size_t s = sb; s < se; ++s) {
          detail::micro_kernel(packed_a + s * kGemmMR * ks + k0 * kGemmMR, bp + k0 * kGemmNR, kc, tiles[s - sb],
                               k0 > 0);
        }
      }
      for (std::size_t s = sb; s < se; ++s) {
        const int i0 = static_cast<int>(s) * kGemmMR;
        epilogue(i0, std::min(kGemmMR, m - i0), j0, cols, static_cast<const float*>(tiles[s - sb]));
      }
    }
  };
  detail::for_each_panel_block(panels, strips, pool, run_panel);
}

// Common epilogues --------------------------------------------------------------------------------------------

// C[i, j] = v (+ bias[j]); C row-major with leading dimension ldc.
struct StoreBias {
  float* c;
  std::size_t ldc;
  const float* bias;  // may be null
  void operator()(int i0, int rows, int j0, int cols, const float* tile) const {
    for (int r = 0; r < rows; ++r) {
      float* dst = c + static_cast<std::size_t>(i0 + r) * ldc + static_cast<std::size_t>(j0);
      const float* t = tile + r * kGemmNR;
      if (bias != nullptr) {
        for (int q = 0; q < cols; ++q) dst[q] = t[q] + bias[j0 + q];
      } else {
        for (int q = 0; q < cols; ++q) dst[q] = t[q];
      }
    }
  }
};

// x[i, j] += gate[j] * (v + bias[j]): the gated residual of an adaLN-Zero block.
struct GatedResidual {
  float* x;
  std::size_t ldx;
  const float* bias;
  const float* gate;
  void operator()(int i0, int rows, int j0, int cols, const float* tile) const {
    for (int r = 0; r < rows; ++r) {
      float* dst = x + static_cast<std::size_t>(i0 + r) * ldx + static_cast<std::size_t>(j0);
      const float* t = tile + r * kGemmNR;
      for (int q = 0; q < cols; ++q) dst[q] += gate[j0 + q] * (t[q] + bias[j0 + q]);
    }
  }
};

// Simple threaded C = A W^T + bias for a row-major A (m, k): packs A into `scratch` (packed_a_size(m, k) floats).
inline void linear_forward(const float* a, int m, std::size_t lda, const PackedB& w, const float* bias, float* c,
                           std::size_t ldc, float* scratch, ThreadPool* pool = nullptr) {
  pack_a(a, m, w.k(), lda, scratch, pool);
  gemm_packed(scratch, m, w, StoreBias{c, ldc, bias}, pool);
}

}  // namespace t2a::nn
