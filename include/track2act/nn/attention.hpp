// Multi-head self-attention as in timm / DiT: qkv = x W_qkv^T + b, heads of size D/heads, scale 1/sqrt(head_dim),
// softmax(q k^T * scale) v per head, heads concatenated, then proj. Tokens are rows: x is (P, D).
// The qkv columns are [q | k | v], each D wide and split into heads (column s*D + h*head_dim + d).
// Heads run in parallel on the pool; the softmax subtracts the row maximum before exp.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include <track2act/core/error.hpp>
#include <track2act/core/thread_pool.hpp>
#include <track2act/nn/gemm.hpp>
#include <track2act/nn/gemm_bf16.hpp>
#include <track2act/nn/layers.hpp>
#include <track2act/nn/weights.hpp>

namespace t2a::nn {

// Per-worker scratch of the attention core; grows on first use and is reused afterwards.
struct AttentionScratch {
  FloatBuffer q;  // packed Q of one head
  FloatBuffer s;  // scores / probabilities (P, P)
  FloatBuffer s_packed;
  FloatBuffer inv_sum;  // (P)
  PackedB k;
  PackedB v;
  // The bf16 path's operands.
  Bf16Buffer q16;
  Bf16Buffer s16;
  PackedBBf16 k16;
  PackedBBf16 v16;

  // Sizes every buffer of the path at `precision` for p tokens of head size hd.
  void reserve(int p, int hd, Precision precision = Precision::fp32) {
    const std::size_t ps = static_cast<std::size_t>(p);
    s.reserve(ps * ps);
    inv_sum.reserve(ps);
    if (precision == Precision::bf16) {
      q16.reserve(rows_bf16_size(p, hd));
      s16.reserve(rows_bf16_size(p, p));
      k16.reserve(hd, p);
      v16.reserve(p, hd);
      return;
    }
    q.reserve(packed_a_size(p, hd));
    s_packed.reserve(packed_a_size(p, p));
    k.reserve(hd, p);
    v.reserve(p, hd);
  }
};

namespace detail {

inline void check_heads(int d, int heads) {
  if (heads <= 0 || d % heads != 0) {
    throw InvalidArgument("attention: hidden size " + std::to_string(d) + " does not split into " +
                          std::to_string(heads) + " heads");
  }
}

// One scratch per pool worker, every buffer sized now, so that no later call allocates.
inline void reserve_attention_scratch(std::vector<AttentionScratch>& scratch, ThreadPool* pool, int p, int hd,
                                      Precision precision) {
  const std::size_t workers = pool ? static_cast<std::size_t>(pool->num_threads()) : 1;
  if (scratch.size() < workers) scratch.resize(workers);
  for (auto& ws : scratch) ws.reserve(p, hd, precision);
}

// Epilogue of Q K^T: the scores s (P, P) row-major, times the softmax scale.
struct StoreScaledScores {
  float* s;
  std::size_t ld;
  float scale;
  void operator()(int i0, int rows, int j0, int cols, const float* tile) const {
    for (int r = 0; r < rows; ++r) {
      float* dst = s + static_cast<std::size_t>(i0 + r) * ld + static_cast<std::size_t>(j0);
      const float* t = tile + r * kGemmNR;
      for (int c = 0; c < cols; ++c) dst[c] = t[c] * scale;
    }
  }
};

// Softmax numerators of `rows` score rows of p values in place and their 1 / sum in inv (applied to P V's rows).
// With s16, each row is also rounded into bf16 rows of p_pad values while in cache, and the rows up to a whole
// strip are zeroed.
inline void softmax_rows(float* s, int rows, int p, float* inv, std::uint16_t* s16, std::size_t p_pad) {
  const std::size_t ps = static_cast<std::size_t>(p);
  const std::size_t n = static_cast<std::size_t>(rows);
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::Map<Eigen::ArrayXf> row(s + i * ps, p);
    const float mx = row.maxCoeff();
    row = (row - mx).exp();
    inv[i] = 1.f / row.sum();
    if (s16) detail::bf16_row(s + i * ps, p, s16 + i * p_pad);
  }
  if (s16) std::fill(s16 + n * p_pad, s16 + gemm_strips(rows) * kGemmMR * p_pad, std::uint16_t{0});
}

// The same for the whole (P, P) score matrix.
inline void softmax_numerators(float* s, int p, float* inv, std::uint16_t* s16, std::size_t p_pad) {
  softmax_rows(s, p, p, inv, s16, p_pad);
}

// Query rows per pass of attention_core_bf16: a multiple of kGemmMR whose scores (fp32) and probabilities (bf16)
// stay in a core's L2 beside K and V at the released size (96 x 400 tokens: 150 KB and 75 KB).
constexpr int kAttentionRowBlock = 8 * kGemmMR;

// head(h, worker) for every head, over the pool when there is one.
template <class Head>
void for_each_head(int heads, ThreadPool* pool, Head&& head) {
  if (pool != nullptr) {
    pool->parallel_for(static_cast<std::size_t>(heads), head);
  } else {
    for (std::size_t h = 0; h < static_cast<std::size_t>(heads); ++h) head(h, 0);
  }
}

}  // namespace detail

// softmax(Q K^T / sqrt(hd)) V for every head of qkv (P, 3D) into out (P, D): row-major when `packed_out` is false,
// packed-A layout (the input of the next Linear) when true. `scratch` has one entry per pool worker. At bf16 the
// two products round their operands (Q, K, the probabilities, V) to bf16; the softmax stays fp32.
inline void attention_core(const float* qkv, int p, int d, int heads, float* out, bool packed_out,
                           std::vector<AttentionScratch>& scratch, ThreadPool* pool,
                           Precision precision = Precision::fp32) {
  detail::check_heads(d, heads);
  const int hd = d / heads;
  const std::size_t ld = 3 * static_cast<std::size_t>(d);
  const std::size_t ps = static_cast<std::size_t>(p);
  const float scale = 1.f / std::sqrt(static_cast<float>(hd));
  const bool bf16 = resolve_precision(precision) == Precision::bf16;
  detail::reserve_attention_scratch(scratch, pool, p, hd, bf16 ? Precision::bf16 : Precision::fp32);
  auto head = [&](std::size_t h, int worker) {
    AttentionScratch& ws = scratch[static_cast<std::size_t>(worker)];
    const float* q = qkv + h * static_cast<std::size_t>(hd);
    const float* k = q + static_cast<std::size_t>(d);
    const float* v = k + static_cast<std::size_t>(d);
    float* qp = ws.q.data();
    float* s = ws.s.data();
    float* sp = ws.s_packed.data();
    float* inv = ws.inv_sum.data();
    const detail::StoreScaledScores store_scores{s, ps, scale};
    const std::size_t hd_pad = bf16_kpad(hd), p_pad = bf16_kpad(p);
    if (bf16) {
      bf16_rows_from_float(q, p, hd, ld, ws.q16.data(), hd_pad);
      ws.k16.pack_transposed(k, p, hd, ld);
      gemm_rows_bf16(ws.q16.data(), hd_pad, p, ws.k16, store_scores);
    } else {
      pack_a(q, p, hd, ld, qp);
      ws.k.pack_transposed(k, p, hd, ld);
      gemm_packed(qp, p, ws.k, store_scores);
    }
    detail::softmax_numerators(s, p, inv, bf16 ? ws.s16.data() : nullptr, p_pad);
    const std::size_t col0 = h * static_cast<std::size_t>(hd);
    auto store_out = [&](int i0, int rows, int j0, int cols, const float* tile) {
      for (int r = 0; r < rows; ++r) {
        const int i = i0 + r;
        const float f = inv[i];
        const float* t = tile + r * kGemmNR;
        if (packed_out) {
          for (int c = 0; c < cols; ++c) out[packed_a_index(i, static_cast<int>(col0) + j0 + c, d)] = t[c] * f;
        } else {
          float* dst =
              out + static_cast<std::size_t>(i) * static_cast<std::size_t>(d) + col0 + static_cast<std::size_t>(j0);
          for (int c = 0; c < cols; ++c) dst[c] = t[c] * f;
        }
      }
    };
    if (bf16) {
      ws.v16.pack(v, p, hd, ld);
      gemm_rows_bf16(ws.s16.data(), p_pad, p, ws.v16, store_out);
    } else {
      pack_a(s, p, p, ps, sp);
      ws.v.pack(v, p, hd, ld);
      gemm_packed(sp, p, ws.v, store_out);
    }
  };
  detail::for_each_head(heads, pool, head);
  if (packed_out) zero_packed_a_padding(out, p, d);
}

// The bf16 path of attention_core from bf16 operands: qkv (P, 3D) as bf16 rows of leading dimension ldq >= 3D, with
// zero (or finite) rows up to a whole strip (the rows gemm_rows_bf16 reads past P), as the qkv product writes them
// (StoreBiasBf16); out (P, D) as bf16 rows of leading dimension ldo >= bf16_kpad(D), the rows up to a whole strip
// zeroed, ready for the next product's gemm_rows. Each head's Q is the A operand in place, K and V are packed from
// their bf16 rows, so nothing is rounded twice: the same numbers as attention_core at bf16 from the fp32 qkv that
// rounds to these values.
inline void attention_core_bf16(const std::uint16_t* qkv, std::size_t ldq, int p, int d, int heads, std::uint16_t* out,
                                std::size_t ldo, std::vector<AttentionScratch>& scratch, ThreadPool* pool) {
  detail::check_heads(d, heads);
  resolve_precision(Precision::bf16);  // UnsupportedError where the kernel cannot run
  const int hd = d / heads;
  const std::size_t ps = static_cast<std::size_t>(p);
  const float scale = 1.f / std::sqrt(static_cast<float>(hd));
  detail::reserve_attention_scratch(scratch, pool, p, hd, Precision::bf16);
  const std::size_t p_pad = bf16_kpad(p);
  auto head = [&](std::size_t h, int worker) {
    AttentionScratch& ws = scratch[static_cast<std::size_t>(worker)];
    const std::uint16_t* q = qkv + h * static_cast<std::size_t>(hd);
    const std::uint16_t* k = q + static_cast<std::size_t>(d);
    const std::uint16_t* v = k + static_cast<std::size_t>(d);
    float* s = ws.s.data();
    float* inv = ws.inv_sum.data();
    ws.k16.pack_transposed_bf16(k, p, hd, ldq);
    ws.v16.pack_bf16(v, p, hd, ldq);
    const std::size_t col0 = h * static_cast<std::size_t>(hd);
    // A block of query rows at a time, scores to output, so that the scores never leave the cache. Every value is
    // what the whole-matrix order gives: each product's sums do not depend on how many rows it has.
    for (int r0 = 0; r0 < p; r0 += detail::kAttentionRowBlock) {
      const int rows_here = std::min(detail::kAttentionRowBlock, p - r0);
      const std::size_t row0 = static_cast<std::size_t>(r0);
      gemm_rows_bf16(q + row0 * ldq, ldq, rows_here, ws.k16, detail::StoreScaledScores{s, ps, scale});
      detail::softmax_rows(s, rows_here, p, inv, ws.s16.data(), p_pad);
      std::uint16_t* out_rows = out + row0 * ldo + col0;
      gemm_rows_bf16(
          ws.s16.data(), p_pad, rows_here, ws.v16, [&](int i0, int rows, int j0, int cols, const float* tile) {
            alignas(64) float o[kGemmNR < 16 ? 16 : kGemmNR];
            for (int r = 0; r < rows; ++r) {
              const int i = i0 + r;
              const float* t = tile + r * kGemmNR;
              for (int c = 0; c < cols; ++c) o[c] = t[c] * inv[i];
              detail::bf16_values(o, cols, out_rows + static_cast<std::size_t>(i) * ldo + static_cast<std::size_t>(j0));
            }
          });
    }
  };
  detail::for_each_head(heads, pool, head);
  const std::size_t padded_rows = gemm_strips(p) * kGemmMR;
  for (std::size_t i = ps; i < padded_rows; ++i)
    std::fill(out + i * ldo, out + i * ldo + bf16_kpad(d), std::uint16_t{0});
  if (d & 1) {
    for (std::size_t i = 0; i < ps; ++i) out[i * ldo + static_cast<std::size_t>(d)] = 0;
  }
}

// timm's Attention: `prefix.qkv` Linear(D -> 3D) with bias, `prefix.proj` Linear(D -> D).
class MultiHeadSelfAttention {
 public:
  void load(WeightStore& w, const std::string& prefix, int dim, int num_heads) {
    if (num_heads <= 0 || dim % num_heads != 0) {
      throw InvalidArgument("attention '" + prefix + "': hidden size " + std::to_string(dim) + " does not split into " +
                            std::to_string(num_heads) + " heads");
    }
    dim_ = dim;
    heads_ = num_heads;
    qkv_.load(w, prefix + ".qkv", dim, 3 * dim);
    proj_.load(w, prefix + ".proj", dim, dim);
  }
  int dim() const { return dim_; }
  int num_heads() const { return heads_; }
  const Linear& qkv() const { return qkv_; }
  const Linear& proj() const { return proj_; }
  Precision precision() const { return qkv_.precision(); }
  void set_precision(Precision p) {
    qkv_.set_precision(p);
    proj_.set_precision(p);
  }

  // y (P, D) = attention(x (P, D)); reuses internal scratch (not for concurrent calls).
  void forward(const float* x, int p, float* y, ThreadPool* pool = nullptr) {
    const std::size_t ps = static_cast<std::size_t>(p);
    const std::size_t ds = static_cast<std::size_t>(dim_);
    float* a = packed_.reserve(packed_a_size(p, dim_));
    float* qkv = qkv_buf_.reserve(ps * 3 * ds);
    qkv_.forward(x, p, qkv, a, pool);
    attention_core(qkv, p, dim_, heads_, a, true, scratch_, pool, precision());
    proj_.gemm(a, p, StoreBias{y, ds, proj_.bias()}, pool, a16_);
  }

 private:
  int dim_ = 0;
  int heads_ = 0;
  Linear qkv_;
  Linear proj_;
  FloatBuffer packed_;
  FloatBuffer qkv_buf_;
  Bf16Buffer a16_;
  std::vector<AttentionScratch> scratch_;
};

}  // namespace t2a::nn
