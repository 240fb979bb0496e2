// The stack of adaLN-Zero transformer blocks shared by the track DiT and the residual policy (docs/design.md §3, §4):
//   x += gate_msa * attn(modulate(norm1(x), shift_msa, scale_msa))
//   x += gate_mlp * mlp(modulate(norm2(x), shift_mlp, scale_mlp)),  [shift, scale, gate]x2 = adaLN(SiLU(c))
// norm1/norm2 are LayerNorms without affine (eps 1e-6), mlp = fc1, GELU (tanh), fc2. Tensor names under a prefix:
// {prefix}{i}.{attn.qkv, attn.proj, mlp.fc1, mlp.fc2, adaLN_modulation.1}. Tokens are rows of x (P, D).
// After the first forward at a given P nothing is allocated.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include <track2act/core/error.hpp>
#include <track2act/core/thread_pool.hpp>
#include <track2act/core/types.hpp>
#include <track2act/nn/attention.hpp>
#include <track2act/nn/gemm.hpp>
#include <track2act/nn/gemm_bf16.hpp>
#include <track2act/nn/layers.hpp>
#include <track2act/nn/weights.hpp>

namespace t2a::nn {

class AdaLnBlocks {
 public:
  // Loads blocks {prefix}0, {prefix}1, ... until one is missing; at least one must exist.
  void load_from(WeightStore& w, const std::string& prefix, int hidden, int heads) {
    if (heads <= 0 || hidden % heads != 0) {
      throw InvalidArgument(w.file().source() + ": hidden size " + std::to_string(hidden) + " does not split into " +
                            std::to_string(heads) + " heads");
    }
    hidden_ = hidden;
    heads_ = heads;
    precision_ = Precision::fp32;
    blocks_.clear();
    if (!w.contains(prefix + "0.attn.qkv.weight")) {
      throw NotFoundError(w.file().source() + ": no tensor '" + prefix + "0.attn.qkv.weight'");
    }
    const auto& f1 = w.shape(prefix + "0.mlp.fc1.weight");
    if (f1.size() != 2) throw ShapeError(w.file().source() + ": tensor '" + prefix + "0.mlp.fc1.weight' is not 2-D");
    mlp_hidden_ = static_cast<int>(f1[0]);
    for (int i = 0; w.contains(prefix + std::to_string(i) + ".attn.qkv.weight"); ++i) {
      const std::string b = prefix + std::to_string(i) + ".";
      Block blk;
      blk.qkv.load(w, b + "attn.qkv", hidden_, 3 * hidden_);
      blk.proj.load(w, b + "attn.proj", hidden_, hidden_);
      blk.fc1.load(w, b + "mlp.fc1", hidden_, mlp_hidden_);
      blk.fc2.load(w, b + "mlp.fc2", mlp_hidden_, hidden_);
      blk.ada.load(w, b + "adaLN_modulation.1", hidden_, 6 * hidden_);
      blocks_.push_back(std::move(blk));
    }
  }

  int depth() const { return static_cast<int>(blocks_.size()); }
  int hidden_size() const { return hidden_; }
  int num_heads() const { return heads_; }
  int mlp_hidden_size() const { return mlp_hidden_; }

  Precision precision() const { return precision_; }
  // Runs every product at `p` (see Linear::set_precision); the norms, GELU and softmax stay fp32.
  void set_precision(Precision p) {
    p = resolve_precision(p);
    for (auto& blk : blocks_) {
      for (Linear* l : {&blk.qkv, &blk.proj, &blk.fc1, &blk.fc2, &blk.ada}) l->set_precision(p);
    }
    precision_ = p;
  }

  // Stores every block's modulation for n conditions known in advance (a sampler's steps), one product per block
  // for all of them: each adaLN weight (6 D x D, the largest of a block, and read for a single row) is then read
  // once for the n steps instead of once per step. forward() takes a stored modulation when its SiLU(c) is one of
  // these bit for bit and computes it otherwise, with the same sums, so the outputs do not depend on whether the
  // conditions were prepared (Linear::forward_vectors). n = 0 clears them. Allocates (the forwards do not).
  void prepare_modulations(const float* silu_cs, int n, ThreadPool* pool) {
    const std::size_t ds = static_cast<std::size_t>(hidden_), ns = static_cast<std::size_t>(std::max(n, 0));
    prepared_ = static_cast<int>(ns);
    prepared_silu_.assign(silu_cs, silu_cs + ns * ds);
    prepared_mod_.assign(blocks_.size() * ns * 6 * ds, 0.f);
    if (ns == 0) return;
    for (std::size_t b = 0; b < blocks_.size(); ++b) {
      blocks_[b].ada.forward_vectors(silu_cs, n, ds, prepared_mod_.data() + b * ns * 6 * ds, 6 * ds, pool);
    }
  }
  int num_prepared_modulations() const { return prepared_; }
  // The index of silu_c among the prepared conditions (bit for bit), or -1.
  int find_prepared(const float* silu_c) const {
    const std::size_t ds = static_cast<std::size_t>(hidden_);
    for (int i = 0; i < prepared_; ++i) {
      if (std::memcmp(prepared_silu_.data() + static_cast<std::size_t>(i) * ds, silu_c, ds * sizeof(float)) == 0) {
        return i;
      }
    }
    return -1;
  }

  // Runs every block on x (P, D) row-major, in place; silu_c = SiLU(c) (D). With `trace`, x after every block.
  void forward(float* xs, int p, const float* silu_c, ThreadPool* pool, std::vector<MatrixRowF>* trace = nullptr) {
    const int d = hidden_;
    const std::size_t ds = static_cast<std::size_t>(d);
    const std::size_t ps = static_cast<std::size_t>(p);
    const bool bf16 = precision_ == Precision::bf16;
    float* a = bf16 ? nullptr : a_.reserve(packed_a_size(p, d));
    float* hbuf = bf16 ? nullptr : h_.reserve(packed_a_size(p, mlp_hidden_));
    float* qkv = bf16 ? nullptr : qkv_.reserve(ps * 3 * ds);
    float* const computed_mod = mod_.reserve(6 * ds);
    if (trace) trace->clear();
    // At bf16 the norms and the MLP's GELU write bf16 rows that the next product reads without a packing pass.
    const std::size_t ld16 = bf16_kpad(d), ldh16 = bf16_kpad(mlp_hidden_);
    const std::size_t padded_rows = gemm_strips(p) * kGemmMR;
    std::uint16_t* rows16 = bf16 ? rows16_.reserve(padded_rows * ld16) : nullptr;
    std::uint16_t* h16 = bf16 ? h16_.reserve(padded_rows * ldh16) : nullptr;
    const std::size_t ldq16 = bf16_kpad(3 * d);
    std::uint16_t* qkv16 = bf16 ? qkv16_.reserve(padded_rows * ldq16) : nullptr;
    if (bf16) std::fill(qkv16 + ps * ldq16, qkv16 + padded_rows * ldq16, std::uint16_t{0});  // rows past P: finite
    const int prepared = find_prepared(silu_c);
    for (std::size_t bi = 0; bi < blocks_.size(); ++bi) {
      Block& blk = blocks_[bi];
      const float* mod = computed_mod;
      if (prepared >= 0) {
        mod = prepared_mod_.data() +
              (bi * static_cast<std::size_t>(prepared_) + static_cast<std::size_t>(prepared)) * 6 * ds;
      } else {
        blk.ada.forward_vector(silu_c, computed_mod, pool);
      }
      const float* shift_msa = mod;
      const float* scale_msa = mod + ds;
      const float* gate_msa = mod + 2 * ds;
      const float* shift_mlp = mod + 3 * ds;
      const float* scale_mlp = mod + 4 * ds;
      const float* gate_mlp = mod + 5 * ds;
      // x += gate_msa * attn(modulate(norm1(x)))
      // At bf16, qkv and the attention's output are bf16 rows: each value is rounded once, as it leaves its product.
      const GatedResidual residual_msa{xs, ds, blk.proj.bias(), gate_msa};
      if (bf16) {
        layer_norm_modulate_bf16_rows(xs, p, d, 1e-6f, shift_msa, scale_msa, rows16, ld16, pool);
        blk.qkv.gemm_rows(rows16, ld16, p, StoreBiasBf16{qkv16, ldq16, blk.qkv.bias()}, pool);
        attention_core_bf16(qkv16, ldq16, p, d, heads_, rows16, ld16, attn_scratch_, pool);
        blk.proj.gemm_rows(rows16, ld16, p, residual_msa, pool);
      } else {
        layer_norm_modulate_packed(xs, p, d, 1e-6f, shift_msa, scale_msa, a, pool);
        blk.qkv.gemm(a, p, StoreBias{qkv, 3 * ds, blk.qkv.bias()}, pool, a16_);
        attention_core(qkv, p, d, heads_, a, true, attn_scratch_, pool, precision_);
        blk.proj.gemm(a, p, residual_msa, pool, a16_);
      }
      // x += gate_mlp * mlp(modulate(norm2(x)))
      const int hidden = mlp_hidden_;
      const float* b1 = blk.fc1.bias();
      // fc1's tile + bias, then GELU, into v (cols values).
      auto gelu_tile_row = [&](const float* tile, int r, int j0, int cols, float* v) {
        const float* t = tile + r * kGemmNR;
        for (int q = 0; q < cols; ++q) v[q] = t[q] + b1[j0 + q];
        gelu_tanh_inplace(v, static_cast<std::size_t>(cols));
      };
      const GatedResidual residual_mlp{xs, ds, blk.fc2.bias(), gate_mlp};
      if (bf16) {
        layer_norm_modulate_bf16_rows(xs, p, d, 1e-6f, shift_mlp, scale_mlp, rows16, ld16, pool);
        blk.fc1.gemm_rows(
            rows16, ld16, p,
            [&](int i0, int rows, int j0, int cols, const float* tile) {
              alignas(64) float v[kGemmNR < 16 ? 16 : kGemmNR];
              for (int r = 0; r < rows; ++r) {
                gelu_tile_row(tile, r, j0, cols, v);
                detail::bf16_row(v, cols,
                                 h16 + static_cast<std::size_t>(i0 + r) * ldh16 + static_cast<std::size_t>(j0));
              }
            },
            pool);
        // The rows past p, read by the last strip, stay finite.
        std::fill(h16 + ps * ldh16, h16 + padded_rows * ldh16, std::uint16_t{0});
        blk.fc2.gemm_rows(h16, ldh16, p, residual_mlp, pool);
      } else {
        layer_norm_modulate_packed(xs, p, d, 1e-6f, shift_mlp, scale_mlp, a, pool);
        blk.fc1.gemm(
            a, p,
            [&](int i0, int rows, int j0, int cols, const float* tile) {
              alignas(64) float v[kGemmNR < 16 ? 16 : kGemmNR];  // >= one AVX-512 packet: GCC 12 warns otherwise
              for (int r = 0; r < rows; ++r) {
                gelu_tile_row(tile, r, j0, cols, v);
                float* dst = hbuf + packed_a_index(i0 + r, j0, hidden);
                for (int q = 0; q < cols; ++q) dst[static_cast<std::size_t>(q) * kGemmMR] = v[q];
              }
            },
            pool, a16_);
        zero_packed_a_padding(hbuf, p, hidden);
        blk.fc2.gemm(hbuf, p, residual_mlp, pool, a16_);
      }
      if (trace) trace->push_back(Eigen::Map<const MatrixRowF>(xs, p, d));
    }
  }

  // Floating-point operations of forward() at P tokens (multiply-adds count 2).
  double flops(int p) const {
    const double P = p;
    const double D = hidden_;
    const double H = mlp_hidden_;
    const double hd = D / heads_;
    const double per_block =
        2 * P * D * (3 * D) + 2 * P * D * D + 2 * P * D * H * 2 + 2 * D * 6 * D + heads_ * (2 * P * P * hd * 2);
    return depth() * per_block;
  }

 private:
  struct Block {
    Linear qkv;
    Linear proj;
    Linear fc1;
    Linear fc2;
    Linear ada;
  };

  int hidden_ = 0;
  int heads_ = 0;
  int mlp_hidden_ = 0;
  std::vector<Block> blocks_;
  Precision precision_ = Precision::fp32;
  FloatBuffer a_, h_, qkv_, mod_;  // workspace, sized on the first forward
  int prepared_ = 0;
  std::vector<float> prepared_silu_;  // (prepared_, D)
  std::vector<float> prepared_mod_;   // (depth, prepared_, 6 D)
  Bf16Buffer a16_, rows16_, h16_, qkv16_;
  std::vector<AttentionScratch> attn_scratch_;
};

}  // namespace t2a::nn
