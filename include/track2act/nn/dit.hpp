// The track denoiser of Track2Act: a DiT over point tokens with adaLN-Zero conditioning (docs/design.md §3).
// Input x is (C = 2H, P) with channel 2*t + k = coordinate k of step t; tokens are points, rows (P, D) inside.
// Output is (out_channels, P): eps in the first C channels and, with learn_sigma, the variance value v in the last C.
// Tensor names are the PyTorch state_dict keys: x_embedder, t_embedder.mlp.{0,2}, y_embedder, [pos_embed],
// blocks.{i}.{norm1,attn.qkv,attn.proj,norm2,mlp.fc1,mlp.fc2,adaLN_modulation.1}, final_layer.{linear,
// adaLN_modulation.1}. Depth and hidden size come from the weights, the head count from metadata or an option.
// The forward takes the condition c = t_emb(t) + y_embedder(concat(z0, zg)) separately: encode the images once per
// prediction, then call forward once per sampling step. After the first forward at a given P nothing is allocated.
// The small models' extensions add TokenInputs, computed once per prediction (TrackNetwork): an offset (P, D) on
// every point token after x_embedder (point features) and K image tokens (K, D) after the points, which go through
// every block (in-context conditioning); the output is read from the point tokens only.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <track2act/core/error.hpp>
#include <track2act/core/thread_pool.hpp>
#include <track2act/core/types.hpp>
#include <track2act/io/safetensors.hpp>
#include <track2act/nn/adaln_blocks.hpp>
#include <track2act/nn/gemm.hpp>
#include <track2act/nn/layers.hpp>
#include <track2act/nn/weights.hpp>

namespace t2a::nn {

struct DiTOptions {
  int num_heads = 0;                 // 0: from the file's metadata 'num_heads' (an error when absent)
  bool allow_extra_tensors = false;  // ignore tensors the DiT does not use instead of refusing the file
  std::string prefix;                // prefix of every DiT tensor name ("" for converted checkpoints)
  int num_threads = 0;               // size of the model's own thread pool (0 = all cores), when `pool` is null
  std::shared_ptr<ThreadPool> pool;  // a pool to share with other models
  // Products of the transformer blocks (attention, MLP, adaLN): fp32 (the reference), bf16 (UnsupportedError
  // without AVX512_BF16) or automatic. The embedders and the final layer stay fp32 (under 1% of the work, and
  // they read and write the track coordinates).
  Precision precision = Precision::fp32;
};

// The 256-d frequency embedding of timestep t, [cos(t f_i), sin(t f_i)], f_i = exp(-ln(10000) i / half), computed
// in float32 as the reference does (docs/design.md §3); `dim` even.
inline void timestep_frequency_embedding(float t, int dim, float* out) {
  const int half = dim / 2;
  const float a = static_cast<float>(-std::log(10000.0));
  for (int i = 0; i < half; ++i) {
    const float f = std::exp((a * static_cast<float>(i)) / static_cast<float>(half));
    const float arg = t * f;
    out[i] = std::cos(arg);
    out[half + i] = std::sin(arg);
  }
}

// What the extensions add to one forward (null / 0: the reference architecture). Row-major, hidden size D wide.
struct TokenInputs {
  const float* point_offsets = nullptr;  // (P, D), added to the point tokens
  const float* context = nullptr;        // (K, D), appended after the point tokens
  int context_tokens = 0;                // K
};

// Intermediates of one forward, for tests and debugging (copies; the normal forward does not make them).
struct DiTTrace {
  MatrixRowF x_embed;              // (P, D) after x_embedder (+ pos_embed)
  std::vector<MatrixRowF> blocks;  // (P + K, D) after every block (K context tokens after the points)
};

class DiT {
 public:
  DiT() = default;

  // Loads every DiT tensor from `file` and checks that nothing else is there (unless allowed).
  static DiT load(const io::SafeTensors& file, const DiTOptions& options = {}) {
    WeightStore store(file);
    DiT model;
    model.load_from(store, options);
    store.check_all_used(options.allow_extra_tensors, "the DiT");
    return model;
  }

  // Loads from a store shared with other parts of a checkpoint (the caller checks for unused tensors).
  void load_from(WeightStore& w, const DiTOptions& options) {
    const std::string& pre = options.prefix;
    const auto& xe = w.shape(pre + "x_embedder.weight");
    if (xe.size() != 2) throw ShapeError(w.file().source() + ": tensor '" + pre + "x_embedder.weight' is not 2-D");
    hidden_ = static_cast<int>(xe[0]);
    in_channels_ = static_cast<int>(xe[1]);
    heads_ = options.num_heads > 0 ? options.num_heads : metadata_positive_int(w.file(), "num_heads", 0);
    if (heads_ <= 0) {
      throw InvalidArgument(w.file().source() +
                            ": the head count is neither in the metadata ('num_heads') nor given in DiTOptions");
    }
    if (hidden_ % heads_ != 0) {
      throw InvalidArgument(w.file().source() + ": hidden size " + std::to_string(hidden_) + " does not split into " +
                            std::to_string(heads_) + " heads");
    }
    const auto& fl = w.shape(pre + "final_layer.linear.weight");
    out_channels_ = static_cast<int>(fl.at(0));
    const auto& te = w.shape(pre + "t_embedder.mlp.0.weight");
    freq_dim_ = static_cast<int>(te.at(1));
    if (freq_dim_ % 2 != 0) throw ShapeError(w.file().source() + ": odd frequency embedding size");
    const auto& ye = w.shape(pre + "y_embedder.weight");
    y_dim_ = static_cast<int>(ye.at(1));
    x_embedder_.load(w, pre + "x_embedder", in_channels_, hidden_);
    t_mlp0_.load(w, pre + "t_embedder.mlp.0", freq_dim_, hidden_);
    t_mlp2_.load(w, pre + "t_embedder.mlp.2", hidden_, hidden_);
    y_embedder_.load(w, pre + "y_embedder", y_dim_, hidden_);
    pos_embed_.clear();
    pos_points_ = 0;
    if (w.contains(pre + "pos_embed")) {
      const auto& pe = w.shape(pre + "pos_embed");
      if (pe.size() != 3 || pe[0] != 1 || pe[1] <= 0 || pe[2] != hidden_) {
        throw ShapeError(w.file().source() + ": tensor '" + pre + "pos_embed' has shape " + io::shape_string(pe) +
                         ", expected (1, P, " + std::to_string(hidden_) + ")");
      }
      pos_points_ = static_cast<int>(pe[1]);
      pos_embed_ = w.take(pre + "pos_embed", {1, pos_points_, hidden_});
    }
    blocks_.load_from(w, pre + "blocks.", hidden_, heads_);
    final_ada_.load(w, pre + "final_layer.adaLN_modulation.1", hidden_, 2 * hidden_);
    final_linear_.load(w, pre + "final_layer.linear", hidden_, out_channels_);
    pool_ = options.pool ? options.pool : std::make_shared<ThreadPool>(options.num_threads);
    blocks_.set_precision(options.precision);
  }

  // The precision of the transformer blocks (never automatic: resolved at load).
  Precision precision() const { return blocks_.precision(); }
  // Switches the blocks to `p` (fp32 -> bf16 only; see Linear::set_precision).
  void set_precision(Precision p) { blocks_.set_precision(p); }

  int hidden_size() const { return hidden_; }
  int depth() const { return blocks_.depth(); }
  int num_heads() const { return heads_; }
  int in_channels() const { return in_channels_; }    // 2H
  int out_channels() const { return out_channels_; }  // 2C with learn_sigma, else C
  int horizon() const { return in_channels_ / 2; }
  bool learn_sigma() const { return out_channels_ == 2 * in_channels_; }
  int label_size() const { return y_dim_; }  // 1024 = two 512-d image embeddings
  bool has_pos_embed() const { return !pos_embed_.empty(); }
  int pos_embed_points() const { return pos_points_; }
  const std::shared_ptr<ThreadPool>& thread_pool() const { return pool_; }
  void set_thread_pool(std::shared_ptr<ThreadPool> pool) { pool_ = std::move(pool); }

  // y (D) = y_embedder(z), z = concat(z0, zg) (label_size()).
  void embed_label(const float* z, float* y) const { y_embedder_.forward_vector(z, y, pool_.get()); }

  // t_emb (D) = t_embedder(t), t the original timestep index (0..999) as a float.
  void embed_timestep(float t, float* t_emb) {
    float* freq = freq_.reserve(static_cast<std::size_t>(freq_dim_));
    float* h = cond_hidden_.reserve(static_cast<std::size_t>(hidden_));
    timestep_frequency_embedding(t, freq_dim_, freq);
    t_mlp0_.forward_vector(freq, h, pool_.get());
    silu_inplace(h, static_cast<std::size_t>(hidden_));
    t_mlp2_.forward_vector(h, t_emb, pool_.get());
  }

  // c (D) = t_embedder(t) + y.
  void condition(float t, const float* y, float* c) {
    embed_timestep(t, c);
    for (int j = 0; j < hidden_; ++j) c[j] += y[j];
  }

  // Prepares the adaLN modulations of every block and of the final layer for the conditions
  // c = t_embedder(t) + y of n timesteps (a sampler's steps), one product per layer for all of them (see
  // AdaLnBlocks::prepare_modulations): at the released size those weights are 300 MB per forward, a third of a
  // forward's memory traffic, read once per prediction instead of once per step. The forwards whose condition is
  // one of these bit for bit use them, with the same outputs as unprepared. n = 0 clears them. Allocates.
  void prepare_timesteps(const float* timesteps, int n, const float* y) {
    const std::size_t ds = static_cast<std::size_t>(hidden_), ns = static_cast<std::size_t>(std::max(n, 0));
    std::vector<float> silu(ns * ds);
    float* c = cond_.reserve(ds);
    float* sc = silu_c_.reserve(ds);
    for (std::size_t i = 0; i < ns; ++i) {
      // In forward()'s buffers: Eigen's vectorised exp may round a value differently at another alignment.
      condition(timesteps[i], y, c);
      std::copy(c, c + ds, sc);
      silu_inplace(sc, ds);
      std::copy(sc, sc + ds, silu.data() + i * ds);
    }
    blocks_.prepare_modulations(silu.data(), static_cast<int>(ns), pool_.get());
    prepared_final_.assign(ns * 2 * ds, 0.f);
    final_ada_.forward_vectors(silu.data(), static_cast<int>(ns), ds, prepared_final_.data(), 2 * ds, pool_.get());
  }
  int num_prepared_timesteps() const { return blocks_.num_prepared_modulations(); }
  // The index of condition c (D) among the prepared ones (the order of prepare_timesteps), or -1.
  int prepared_index(const float* c) {
    float* sc = silu_c_.reserve(static_cast<std::size_t>(hidden_));
    std::copy(c, c + hidden_, sc);
    silu_inplace(sc, static_cast<std::size_t>(hidden_));
    return blocks_.find_prepared(sc);
  }

  // out (out_channels, P) = DiT(x (C, P), c (D)), with the extensions' token inputs when given.
  void forward(const float* x, int p, const float* c, float* out, DiTTrace* trace = nullptr,
               const TokenInputs& extra = {}) {
    if (p <= 0) throw InvalidArgument("DiT::forward: " + std::to_string(p) + " points");
    if (extra.context_tokens < 0 || (extra.context_tokens > 0) != (extra.context != nullptr)) {
      throw InvalidArgument("DiT::forward: context tokens need both their values and their count");
    }
    if (has_pos_embed() && p != pos_points_) {
      throw ShapeError("DiT::forward: " + std::to_string(p) + " points, but pos_embed was trained for " +
                       std::to_string(pos_points_));
    }
    ThreadPool* pool = pool_.get();
    const int d = hidden_;
    const std::size_t ds = static_cast<std::size_t>(d);
    const std::size_t ps = static_cast<std::size_t>(p);
    const int rows = p + extra.context_tokens;
    float* xs = x_.reserve(static_cast<std::size_t>(rows) * ds);
    float* a = a_.reserve(packed_a_size(rows, std::max(d, in_channels_)));
    float* sc = silu_c_.reserve(ds);
    float* mod = mod_.reserve(2 * ds);
    float* tokens = tokens_.reserve(ps * static_cast<std::size_t>(in_channels_));

    // x_embedder (+ pos_embed): tokens (P, C) from x (C, P).
    for (int ch = 0; ch < in_channels_; ++ch) {
      for (int i = 0; i < p; ++i) {
        tokens[static_cast<std::size_t>(i) * static_cast<std::size_t>(in_channels_) + static_cast<std::size_t>(ch)] =
            x[static_cast<std::size_t>(ch) * ps + static_cast<std::size_t>(i)];
      }
    }
    pack_a(tokens, p, in_channels_, static_cast<std::size_t>(in_channels_), a);
    const float* pos = has_pos_embed() ? pos_embed_.data() : nullptr;
    const float* xb = x_embedder_.bias();
    gemm_packed(
        a, p, x_embedder_.packed_weight(),
        [&](int i0, int rows, int j0, int cols, const float* tile) {
          for (int r = 0; r < rows; ++r) {
            const std::size_t i = static_cast<std::size_t>(i0 + r);
            float* dst = xs + i * ds + static_cast<std::size_t>(j0);
            const float* t = tile + r * kGemmNR;
            for (int q = 0; q < cols; ++q) dst[q] = t[q] + xb[j0 + q];
            if (pos) {
              const float* pr = pos + i * ds + static_cast<std::size_t>(j0);
              for (int q = 0; q < cols; ++q) dst[q] += pr[q];
            }
            if (extra.point_offsets) {
              const float* off = extra.point_offsets + i * ds + static_cast<std::size_t>(j0);
              for (int q = 0; q < cols; ++q) dst[q] += off[q];
            }
          }
        },
        pool);
    if (trace) {
      trace->x_embed = Eigen::Map<const MatrixRowF>(xs, p, d);
    }
    if (extra.context_tokens > 0) {
      std::copy(extra.context, extra.context + static_cast<std::size_t>(extra.context_tokens) * ds, xs + ps * ds);
    }

    std::copy(c, c + d, sc);
    silu_inplace(sc, ds);
    blocks_.forward(xs, rows, sc, pool, trace ? &trace->blocks : nullptr);

    // Final layer: linear(modulate(norm_final(x), shift, scale)), written transposed to (out_channels, P).
    const int prepared = blocks_.find_prepared(sc);
    if (prepared >= 0) {
      mod = prepared_final_.data() + static_cast<std::size_t>(prepared) * 2 * ds;
    } else {
      final_ada_.forward_vector(sc, mod, pool);
    }
    layer_norm_modulate_packed(xs, p, d, 1e-6f, mod, mod + ds, a, pool);
    const float* fb = final_linear_.bias();
    gemm_packed(
        a, p, final_linear_.packed_weight(),
        [&](int i0, int rows, int j0, int cols, const float* tile) {
          for (int r = 0; r < rows; ++r) {
            const float* t = tile + r * kGemmNR;
            for (int q = 0; q < cols; ++q) {
              out[static_cast<std::size_t>(j0 + q) * ps + static_cast<std::size_t>(i0 + r)] = t[q] + fb[j0 + q];
            }
          }
        },
        pool);
  }

  // Convenience: out = DiT(x, t_embedder(t) + y), with the extensions' token inputs when given.
  void forward(const float* x, int p, float t, const float* y, float* out, const TokenInputs& extra = {}) {
    float* c = cond_.reserve(static_cast<std::size_t>(hidden_));
    condition(t, y, c);
    forward(x, p, c, out, nullptr, extra);
  }

  // Floating-point operations of one forward at P points (multiply-adds count 2), for benchmarks.
  double flops(int p) const {
    const double P = p;
    const double D = hidden_;
    return blocks_.flops(p) + 2 * P * in_channels_ * D + 2 * D * 2 * D + 2 * P * D * out_channels_;
  }

 private:
  int hidden_ = 0;
  int in_channels_ = 0;
  int out_channels_ = 0;
  int heads_ = 0;
  int freq_dim_ = 256;
  int y_dim_ = 0;
  int pos_points_ = 0;
  Linear x_embedder_;
  Linear t_mlp0_;
  Linear t_mlp2_;
  Linear y_embedder_;
  std::vector<float> pos_embed_;
  AdaLnBlocks blocks_;
  Linear final_ada_;
  Linear final_linear_;
  std::shared_ptr<ThreadPool> pool_;

  // Workspace, sized on the first forward.
  FloatBuffer x_, a_, silu_c_, mod_, tokens_, freq_, cond_hidden_, cond_;
  std::vector<float> prepared_final_;  // (prepared timesteps, 2 D): the final layer's modulations
};

}  // namespace t2a::nn
