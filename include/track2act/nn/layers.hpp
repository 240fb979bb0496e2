// Network layers on float32 row-major buffers, PyTorch-order shapes: Linear, LayerNorm, GroupNorm, SiLU, GELU
// (tanh and exact), Conv2d, MaxPool2d, global average pooling.
// Token activations are (rows, features) row-major. Image activations inside the encoder are channel-last:
// (H*W, C) row-major, row = y*W + x; convert PyTorch's NCHW at the input with `chw_to_hwc`.
// Layers own their (packed) weights; callers pass scratch so that a forward allocates nothing.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include <track2act/core/error.hpp>
#include <track2act/core/thread_pool.hpp>
#include <track2act/nn/gemm.hpp>
#include <track2act/nn/gemm_bf16.hpp>
#include <track2act/nn/weights.hpp>

namespace t2a::nn {

// ---------------------------------------------------------------------------------------------------------------
// Activations (in place, vectorised through Eigen's packet math).

inline void silu_inplace(float* x, std::size_t n) {
  Eigen::Map<Eigen::ArrayXf> a(x, static_cast<Eigen::Index>(n));
  a = a / (1.f + (-a).exp());
}

// GELU with the tanh approximation: 0.5 x (1 + tanh(sqrt(2/pi) (x + 0.044715 x^3))).
inline void gelu_tanh_inplace(float* x, std::size_t n) {
  Eigen::Map<Eigen::ArrayXf> a(x, static_cast<Eigen::Index>(n));
  constexpr float k0 = 0.7978845608028654f;  // sqrt(2/pi)
  constexpr float k1 = 0.044715f;
  a = 0.5f * a * (1.f + (k0 * (a + k1 * a * a * a)).tanh());
}

// GELU, exact: 0.5 x (1 + erf(x / sqrt(2))).
inline void gelu_exact_inplace(float* x, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) x[i] = 0.5f * x[i] * (1.f + std::erf(x[i] * 0.70710678118654752f));
}

inline void relu_inplace(float* x, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) x[i] = std::max(x[i], 0.f);
}

// ---------------------------------------------------------------------------------------------------------------
// Linear: y = x W^T + b, W (out, in) as in PyTorch; names `prefix.weight`, `prefix.bias`.

class Linear {
 public:
  Linear() = default;

  // Loads `prefix.weight` (out, in) and, when `with_bias`, `prefix.bias` (out).
  void load(WeightStore& w, const std::string& prefix, int in_features, int out_features, bool with_bias = true) {
    in_ = in_features;
    out_ = out_features;
    reset_precision();
    const auto weight = w.take(prefix + ".weight", {out_features, in_features});
    packed_.pack_transposed(weight.data(), out_features, in_features, static_cast<std::size_t>(in_features));
    bias_.clear();
    if (with_bias) bias_ = w.take(prefix + ".bias", {out_features});
  }
  // Builds from memory (weight (out, in) row-major).
  void set(const float* weight, const float* bias, int in_features, int out_features) {
    in_ = in_features;
    out_ = out_features;
    reset_precision();
    packed_.pack_transposed(weight, out_features, in_features, static_cast<std::size_t>(in_features));
    bias_.assign(bias, bias + (bias ? out_features : 0));
  }

  int in_features() const { return in_; }
  int out_features() const { return out_; }
  // The weight packed for the fp32 kernel (empty once the layer runs at bf16).
  const PackedB& packed_weight() const { return packed_; }
  // The weight packed for the bf16 kernel (empty at fp32).
  const PackedBBf16& packed_weight_bf16() const { return packed16_; }
  const float* bias() const { return bias_.empty() ? nullptr : bias_.data(); }

  Precision precision() const { return precision_; }
  // Runs the products at `p` from now on (resolve_precision first: automatic and unsupported bf16 are resolved or
  // refused there). Switching to bf16 rounds the weight and frees its fp32 copy, so it cannot switch back.
  void set_precision(Precision p) {
    p = resolve_precision(p);
    if (p == precision_) return;
    if (p == Precision::fp32) {
      throw InvalidArgument("Linear: back to fp32 from bf16 needs the weights loaded again");
    }
    packed16_.from_packed(packed_);
    packed_.release();
    precision_ = p;
  }

  // C = A W^T for A (m, in) in fp32 packed-A layout (gemm.hpp), tiles to `epilogue` (bias not added). At bf16, A is
  // rounded into `a16` first (grown on first use, then reused).
  template <class Epilogue>
  void gemm(const float* packed_a, int m, Epilogue&& epilogue, ThreadPool* pool, Bf16Buffer& a16) const {
    if (precision_ == Precision::fp32) {
      gemm_packed(packed_a, m, packed_, std::forward<Epilogue>(epilogue), pool);
      return;
    }
    std::uint16_t* a = a16.reserve(packed_a_bf16_size(m, in_));
    repack_a_bf16(packed_a, m, in_, a, pool);
    gemm_packed_bf16(a, m, packed16_, std::forward<Epilogue>(epilogue), pool);
  }

  // C = A W^T for A (m, in) as row-major bf16 rows (gemm_rows_bf16's contract); bf16 layers only.
  template <class Epilogue>
  void gemm_rows(const std::uint16_t* a, std::size_t lda, int m, Epilogue&& epilogue, ThreadPool* pool) const {
    if (precision_ != Precision::bf16) throw InvalidArgument("Linear::gemm_rows: the layer runs at fp32");
    gemm_rows_bf16(a, lda, m, packed16_, std::forward<Epilogue>(epilogue), pool);
  }

  // y (m, out) = x (m, in) W^T + b; `scratch` holds packed_a_size(m, in) floats.
  void forward(const float* x, int m, float* y, float* scratch, ThreadPool* pool = nullptr) const {
    if (precision_ == Precision::fp32) {
      linear_forward(x, m, static_cast<std::size_t>(in_), packed_, bias(), y, static_cast<std::size_t>(out_), scratch,
                     pool);
      return;
    }
    // A's bf16 rows (bf16_kpad(in) <= 2 in halves per row) fit in the fp32 scratch.
    auto* a = reinterpret_cast<std::uint16_t*>(scratch);
    const std::size_t lda = bf16_kpad(in_);
    bf16_rows_from_float(x, m, in_, static_cast<std::size_t>(in_), a, lda, pool);
    gemm_rows_bf16(a, lda, m, packed16_, StoreBias{y, static_cast<std::size_t>(out_), bias()}, pool);
  }

  // y (out) = W x + b for one row, straight from the packed weight (memory bound; panels over the pool).
  void forward_vector(const float* x, float* y, ThreadPool* pool = nullptr) const {
    forward_vectors(x, 1, static_cast<std::size_t>(in_), y, static_cast<std::size_t>(out_), pool);
  }

  // forward_vector of `count` rows xs (leading dimension ldx) into ys (leading dimension ldy): each row bit for bit
  // what forward_vector gives it, with the weight read from memory once for all of them (a panel at a time).
  void forward_vectors(const float* xs, int count, std::size_t ldx, float* ys, std::size_t ldy,
                       ThreadPool* pool = nullptr) const {
    if (precision_ == Precision::bf16) {
      if (count == 1) {
        gemv_bf16(packed16_, xs, bias(), ys, pool);
      } else {
        gemv_bf16_rows(packed16_, xs, count, ldx, bias(), ys, ldy, pool);
      }
      return;
    }
    const std::size_t panels = gemm_panels(out_);
    const std::size_t ks = static_cast<std::size_t>(in_);
    auto run = [&](std::size_t p, int) {
      const float* b = packed_.panel(p);
      const int j0 = static_cast<int>(p) * kGemmNR;
      const int cols = std::min(kGemmNR, out_ - j0);
      for (int r = 0; r < count; ++r) {
        const float* x = xs + static_cast<std::size_t>(r) * ldx;
        float acc[4][kGemmNR] = {};
        std::size_t kk = 0;
        for (; kk + 4 <= ks; kk += 4) {
          for (int u = 0; u < 4; ++u) {
            const float xv = x[kk + static_cast<std::size_t>(u)];
            const float* row = b + (kk + static_cast<std::size_t>(u)) * kGemmNR;
            for (int c = 0; c < kGemmNR; ++c) acc[u][c] += xv * row[c];
          }
        }
        for (; kk < ks; ++kk) {
          const float* row = b + kk * kGemmNR;
          for (int c = 0; c < kGemmNR; ++c) acc[0][c] += x[kk] * row[c];
        }
        float* y = ys + static_cast<std::size_t>(r) * ldy;
        for (int c = 0; c < cols; ++c) {
          const float v = (acc[0][c] + acc[1][c]) + (acc[2][c] + acc[3][c]);
          y[j0 + c] = v + (bias_.empty() ? 0.f : bias_[static_cast<std::size_t>(j0 + c)]);
        }
      }
    };
    if (pool != nullptr && panels >= 8) {
      pool->parallel_for(panels, run);
    } else {
      for (std::size_t p = 0; p < panels; ++p) run(p, 0);
    }
  }

 private:
  int in_ = 0;
  int out_ = 0;
  void reset_precision() {
    precision_ = Precision::fp32;
    packed16_.release();
  }

  Precision precision_ = Precision::fp32;
  PackedB packed_;
  PackedBBf16 packed16_;
  std::vector<float> bias_;
};

// ---------------------------------------------------------------------------------------------------------------
// LayerNorm over the last dimension, optional affine (names `prefix.weight`, `prefix.bias`).

// Mean and 1/sqrt(var + eps) of one row (two passes, double accumulation).
inline void row_moments(const float* x, int d, float eps, float& mean, float& rstd) {
  double s = 0.0;
  for (int j = 0; j < d; ++j) s += x[j];
  const double mu = s / d;
  double v = 0.0;
  for (int j = 0; j < d; ++j) {
    const double e = x[j] - mu;
    v += e * e;
  }
  mean = static_cast<float>(mu);
  rstd = static_cast<float>(1.0 / std::sqrt(v / d + static_cast<double>(eps)));
}

class LayerNorm {
 public:
  LayerNorm() = default;
  LayerNorm(int features, float eps) : d_(features), eps_(eps) {}
  void load(WeightStore& w, const std::string& prefix, int features, float eps) {
    d_ = features;
    eps_ = eps;
    weight_ = w.take(prefix + ".weight", {features});
    bias_ = w.take(prefix + ".bias", {features});
  }
  int features() const { return d_; }
  float eps() const { return eps_; }

  // y (rows, d) = LayerNorm(x); y may be x.
  void forward(const float* x, int rows, float* y) const {
    for (int i = 0; i < rows; ++i) {
      const float* xi = x + static_cast<std::size_t>(i) * static_cast<std::size_t>(d_);
      float* yi = y + static_cast<std::size_t>(i) * static_cast<std::size_t>(d_);
      float mean = 0.f;
      float rstd = 0.f;
      row_moments(xi, d_, eps_, mean, rstd);
      for (int j = 0; j < d_; ++j) {
        float v = (xi[j] - mean) * rstd;
        if (!weight_.empty()) v = v * weight_[static_cast<std::size_t>(j)] + bias_[static_cast<std::size_t>(j)];
        yi[j] = v;
      }
    }
  }

 private:
  int d_ = 0;
  float eps_ = 1e-5f;
  std::vector<float> weight_;
  std::vector<float> bias_;
};

// Non-affine LayerNorm of every row of x (rows, d), then modulate: v * (1 + scale[j]) + shift[j], written in
// packed-A layout (gemm.hpp) so that the next Linear reads it without another pass. Rows are spread over the pool.
inline void layer_norm_modulate_packed(const float* x, int rows, int d, float eps, const float* shift,
                                       const float* scale, float* packed, ThreadPool* pool) {
  const std::size_t strips = gemm_strips(rows);
  const std::size_t ds = static_cast<std::size_t>(d);
  auto strip = [&](std::size_t s, int) {
    float* dst = packed + s * kGemmMR * ds;
    for (int r = 0; r < kGemmMR; ++r) {
      const int i = static_cast<int>(s) * kGemmMR + r;
      if (i >= rows) {
        for (std::size_t j = 0; j < ds; ++j) dst[j * kGemmMR + static_cast<std::size_t>(r)] = 0.f;
        continue;
      }
      const float* xi = x + static_cast<std::size_t>(i) * ds;
      float mean = 0.f;
      float rstd = 0.f;
      row_moments(xi, d, eps, mean, rstd);
      for (std::size_t j = 0; j < ds; ++j) {
        dst[j * kGemmMR + static_cast<std::size_t>(r)] = (xi[j] - mean) * rstd * (1.f + scale[j]) + shift[j];
      }
    }
  };
  if (pool != nullptr && strips > 1) {
    pool->parallel_for(strips, strip);
  } else {
    for (std::size_t s = 0; s < strips; ++s) strip(s, 0);
  }
}

// The same normalisation and modulation for the bf16 path, written as row-major bf16 rows (leading dimension ldo,
// bf16_kpad(d) <= ldo) for gemm_rows_bf16, with the rows up to a whole strip zeroed. The moments are fp32 (Eigen's
// vectorised sums): their error is far below the bf16 rounding that follows.
inline void layer_norm_modulate_bf16_rows(const float* x, int rows, int d, float eps, const float* shift,
                                          const float* scale, std::uint16_t* out, std::size_t ldo, ThreadPool* pool) {
  const std::size_t ds = static_cast<std::size_t>(d);
  const std::size_t padded_rows = gemm_strips(rows) * kGemmMR;
  constexpr std::size_t kChunk = 256;  // values normalised on the stack, then rounded together
  auto row = [&](std::size_t i, int) {
    std::uint16_t* dst = out + i * ldo;
    if (i >= static_cast<std::size_t>(rows)) {
      std::fill(dst, dst + bf16_kpad(d), std::uint16_t{0});
      return;
    }
    const Eigen::Map<const Eigen::ArrayXf> xi(x + i * ds, d);
    const float mean = xi.mean();
    const float rstd = 1.f / std::sqrt((xi - mean).square().mean() + eps);
    alignas(64) float v[kChunk];
    for (std::size_t j0 = 0; j0 < ds; j0 += kChunk) {
      const std::size_t n = std::min(kChunk, ds - j0);
      for (std::size_t j = 0; j < n; ++j) {
        v[j] = (xi[static_cast<Eigen::Index>(j0 + j)] - mean) * rstd * (1.f + scale[j0 + j]) + shift[j0 + j];
      }
      detail::bf16_row(v, static_cast<int>(n), dst + j0);  // pads a zero after an odd d (only the last chunk)
    }
  };
  if (pool != nullptr && rows > 1) {
    // A strip of rows per item: one row is too little work for the pool's hand-out.
    pool->parallel_for(padded_rows / kGemmMR, [&](std::size_t s, int worker) {
      for (std::size_t i = s * kGemmMR; i < (s + 1) * kGemmMR; ++i) row(i, worker);
    });
  } else {
    for (std::size_t i = 0; i < padded_rows; ++i) row(i, 0);
  }
}

// ---------------------------------------------------------------------------------------------------------------
// GroupNorm on channel-last activations (pixels, C); names `prefix.weight`, `prefix.bias`.

class GroupNorm {
 public:
  GroupNorm() = default;
  void load(WeightStore& w, const std::string& prefix, int groups, int channels, float eps = 1e-5f) {
    if (groups <= 0 || channels % groups != 0) {
      throw InvalidArgument("GroupNorm '" + prefix + "': " + std::to_string(channels) + " channels in " +
                            std::to_string(groups) + " groups");
    }
    groups_ = groups;
    channels_ = channels;
    eps_ = eps;
    weight_ = w.take(prefix + ".weight", {channels});
    bias_ = w.take(prefix + ".bias", {channels});
  }
  int channels() const { return channels_; }
  int groups() const { return groups_; }

  // y = GroupNorm(x) (+ residual) (then ReLU when `relu`); x, y, residual are (pixels, C); y may alias x.
  // `scratch` holds 2*C floats.
  void forward(const float* x, int pixels, float* y, const float* residual, bool relu, float* scratch,
               ThreadPool* pool = nullptr) const {
    const int c = channels_;
    const std::size_t cs = static_cast<std::size_t>(c);
    const int cpg = c / groups_;
    float* a = scratch;       // per-channel scale
    float* b = scratch + cs;  // per-channel shift
    // Group means, then variances around them (double accumulation). Each channel of a lane block has its own
    // accumulator, so that the loop over a pixel's channels vectorises (one running sum would serialise the adds).
    constexpr int kLanes = 16;
    auto sum_over_pixels = [&](int c0, int lanes, auto&& term) {
      double acc[kLanes] = {};
      for (int p = 0; p < pixels; ++p) {
        const float* row = x + static_cast<std::size_t>(p) * cs + static_cast<std::size_t>(c0);
        if (lanes == kLanes) {
          for (int q = 0; q < kLanes; ++q) acc[q] += term(row[q]);
        } else {
          for (int q = 0; q < lanes; ++q) acc[q] += term(row[q]);
        }
      }
      double s = 0.0;
      for (int q = 0; q < lanes; ++q) s += acc[q];
      return s;
    };
    auto group = [&](std::size_t gi, int) {
      const int g0 = static_cast<int>(gi) * cpg;
      const double count = static_cast<double>(pixels) * cpg;
      double s = 0.0;
      for (int q0 = 0; q0 < cpg; q0 += kLanes) {
        s += sum_over_pixels(g0 + q0, std::min(kLanes, cpg - q0), [](float v) { return static_cast<double>(v); });
      }
      const double mu = s / count;
      double v = 0.0;
      for (int q0 = 0; q0 < cpg; q0 += kLanes) {
        v += sum_over_pixels(g0 + q0, std::min(kLanes, cpg - q0), [mu](float x) {
          const double e = x - mu;
          return e * e;
        });
      }
      const double rstd = 1.0 / std::sqrt(v / count + static_cast<double>(eps_));
      for (int q = 0; q < cpg; ++q) {
        const std::size_t ch = static_cast<std::size_t>(g0 + q);
        a[ch] = static_cast<float>(rstd * weight_[ch]);
        b[ch] = static_cast<float>(bias_[ch] - mu * rstd * weight_[ch]);
      }
    };
    constexpr int kChunk = 64;  // pixels per work item of the normalisation pass
    auto apply = [&](std::size_t chunk, int) {
      const int p0 = static_cast<int>(chunk) * kChunk;
      const int p1 = std::min(pixels, p0 + kChunk);
      for (int p = p0; p < p1; ++p) {
        const float* xr = x + static_cast<std::size_t>(p) * cs;
        float* yr = y + static_cast<std::size_t>(p) * cs;
        const float* rr = residual ? residual + static_cast<std::size_t>(p) * cs : nullptr;
        for (std::size_t ch = 0; ch < cs; ++ch) {
          float v = xr[ch] * a[ch] + b[ch];
          if (rr) v += rr[ch];
          yr[ch] = relu ? std::max(v, 0.f) : v;
        }
      }
    };
    const std::size_t chunks = static_cast<std::size_t>((pixels + kChunk - 1) / kChunk);
    if (pool != nullptr) {
      pool->parallel_for(static_cast<std::size_t>(groups_), group);
      pool->parallel_for(chunks, apply);
    } else {
      for (std::size_t g = 0; g < static_cast<std::size_t>(groups_); ++g) group(g, 0);
      for (std::size_t c = 0; c < chunks; ++c) apply(c, 0);
    }
  }

 private:
  int groups_ = 1;
  int channels_ = 0;
  float eps_ = 1e-5f;
  std::vector<float> weight_;
  std::vector<float> bias_;
};

// ---------------------------------------------------------------------------------------------------------------
// Conv2d on channel-last activations (H*W, Cin) -> (Ho*Wo, Cout) via im2col + GEMM. Weight (Cout, Cin, kh, kw)
// as in PyTorch (`prefix.weight`, optional `prefix.bias`); it is reordered to (Cout, kh, kw, Cin) and packed.

struct Conv2dShape {
  int in_channels = 0;
  int out_channels = 0;
  int kernel = 1;
  int stride = 1;
  int padding = 0;
};

class Conv2d {
 public:
  Conv2d() = default;
  void load(WeightStore& w, const std::string& prefix, const Conv2dShape& shape, bool with_bias = false) {
    if (shape.kernel <= 0 || shape.stride <= 0 || shape.padding < 0) {
      throw InvalidArgument("Conv2d '" + prefix + "': bad kernel/stride/padding");
    }
    shape_ = shape;
    precision_ = Precision::fp32;
    packed16_.release();
    const int k = shape.kernel;
    const int cin = shape.in_channels;
    const int cout = shape.out_channels;
    const auto weight = w.take(prefix + ".weight", {cout, cin, k, k});
    const std::size_t kdim = static_cast<std::size_t>(k) * k * cin;
    std::vector<float> reordered(static_cast<std::size_t>(cout) * kdim);
    for (int o = 0; o < cout; ++o) {
      for (int ci = 0; ci < cin; ++ci) {
        for (int ky = 0; ky < k; ++ky) {
          for (int kx = 0; kx < k; ++kx) {
            reordered[static_cast<std::size_t>(o) * kdim + static_cast<std::size_t>((ky * k + kx) * cin + ci)] =
                weight[((static_cast<std::size_t>(o) * cin + ci) * k + ky) * k + kx];
          }
        }
      }
    }
    packed_.pack_transposed(reordered.data(), cout, static_cast<int>(kdim), kdim);
    bias_.clear();
    if (with_bias) bias_ = w.take(prefix + ".bias", {cout});
  }

  const Conv2dShape& shape() const { return shape_; }
  int out_size(int in) const { return (in + 2 * shape_.padding - shape_.kernel) / shape_.stride + 1; }
  int kernel_dim() const { return shape_.kernel * shape_.kernel * shape_.in_channels; }

  // Scratch floats needed for an input of h x w.
  std::size_t scratch_size(int h, int w) const {
    const int pixels = out_size(h) * out_size(w);
    const std::size_t kd = static_cast<std::size_t>(kernel_dim());
    const bool direct = shape_.kernel == 1 && shape_.stride == 1 && shape_.padding == 0;
    return (direct ? 0 : static_cast<std::size_t>(pixels) * kd) + packed_a_size(pixels, kernel_dim());
  }

  // y (Ho*Wo, Cout) = conv(x (h*w, Cin)); scratch of scratch_size(h, w) floats.
  void forward(const float* x, int h, int w, float* y, float* scratch, ThreadPool* pool = nullptr) const {
    const int ho = out_size(h);
    const int wo = out_size(w);
    const int pixels = ho * wo;
    const int k = shape_.kernel;
    const int cin = shape_.in_channels;
    const std::size_t kd = static_cast<std::size_t>(kernel_dim());
    const bool direct = k == 1 && shape_.stride == 1 && shape_.padding == 0;
    const float* cols = x;
    float* packed = scratch;
    if (!direct) {
      float* im2col = scratch;
      packed = scratch + static_cast<std::size_t>(pixels) * kd;
      auto output_row = [&](std::size_t oyi, int) {
        const int oy = static_cast<int>(oyi);
        for (int ox = 0; ox < wo; ++ox) {
          float* row = im2col + static_cast<std::size_t>(oy * wo + ox) * kd;
          for (int ky = 0; ky < k; ++ky) {
            const int iy = oy * shape_.stride - shape_.padding + ky;
            for (int kx = 0; kx < k; ++kx) {
              const int ix = ox * shape_.stride - shape_.padding + kx;
              float* dst = row + static_cast<std::size_t>((ky * k + kx) * cin);
              if (iy < 0 || iy >= h || ix < 0 || ix >= w) {
                std::fill(dst, dst + cin, 0.f);
              } else {
                const float* src = x + static_cast<std::size_t>(iy * w + ix) * static_cast<std::size_t>(cin);
                std::copy(src, src + cin, dst);
              }
            }
          }
        }
      };
      if (pool != nullptr) {
        pool->parallel_for(static_cast<std::size_t>(ho), output_row);
      } else {
        for (std::size_t oy = 0; oy < static_cast<std::size_t>(ho); ++oy) output_row(oy, 0);
      }
      cols = im2col;
    }
    const StoreBias store{y, static_cast<std::size_t>(shape_.out_channels), bias()};
    if (precision_ == Precision::bf16) {
      auto* a = reinterpret_cast<std::uint16_t*>(packed);  // bf16 rows of bf16_kpad(kd) <= 2 kd halves fit
      const std::size_t lda = bf16_kpad(static_cast<int>(kd));
      bf16_rows_from_float(cols, pixels, static_cast<int>(kd), kd, a, lda, pool);
      gemm_rows_bf16(a, lda, pixels, packed16_, store, pool);
      return;
    }
    pack_a(cols, pixels, static_cast<int>(kd), kd, packed, pool);
    gemm_packed(packed, pixels, packed_, store, pool);
  }
  const float* bias() const { return bias_.empty() ? nullptr : bias_.data(); }

  Precision precision() const { return precision_; }
  // As Linear::set_precision: bf16 rounds the weight and frees its fp32 copy.
  void set_precision(Precision p) {
    p = resolve_precision(p);
    if (p == precision_) return;
    if (p == Precision::fp32) throw InvalidArgument("Conv2d: back to fp32 from bf16 needs the weights loaded again");
    packed16_.from_packed(packed_);
    packed_.release();
    precision_ = p;
  }

 private:
  Conv2dShape shape_;
  Precision precision_ = Precision::fp32;
  PackedB packed_;
  PackedBBf16 packed16_;
  std::vector<float> bias_;
};

// ---------------------------------------------------------------------------------------------------------------
// Pooling and layout helpers (channel-last).

inline int pool_out_size(int in, int kernel, int stride, int padding) {
  return (in + 2 * padding - kernel) / stride + 1;
}

// MaxPool2d(kernel, stride, padding) with implicit -inf padding: (h*w, C) -> (Ho*Wo, C).
inline void max_pool2d(const float* x, int h, int w, int c, int kernel, int stride, int padding, float* y) {
  const int ho = pool_out_size(h, kernel, stride, padding);
  const int wo = pool_out_size(w, kernel, stride, padding);
  const std::size_t cs = static_cast<std::size_t>(c);
  for (int oy = 0; oy < ho; ++oy) {
    for (int ox = 0; ox < wo; ++ox) {
      float* dst = y + static_cast<std::size_t>(oy * wo + ox) * cs;
      std::fill(dst, dst + c, -std::numeric_limits<float>::infinity());
      for (int ky = 0; ky < kernel; ++ky) {
        const int iy = oy * stride - padding + ky;
        if (iy < 0 || iy >= h) continue;
        for (int kx = 0; kx < kernel; ++kx) {
          const int ix = ox * stride - padding + kx;
          if (ix < 0 || ix >= w) continue;
          const float* src = x + static_cast<std::size_t>(iy * w + ix) * cs;
          for (std::size_t q = 0; q < cs; ++q) dst[q] = std::max(dst[q], src[q]);
        }
      }
    }
  }
}

// Mean over pixels: (pixels, C) -> (C).
inline void global_avg_pool(const float* x, int pixels, int c, float* y) {
  const std::size_t cs = static_cast<std::size_t>(c);
  for (std::size_t q = 0; q < cs; ++q) y[q] = 0.f;
  for (int p = 0; p < pixels; ++p) {
    const float* row = x + static_cast<std::size_t>(p) * cs;
    for (std::size_t q = 0; q < cs; ++q) y[q] += row[q];
  }
  const float inv = 1.f / static_cast<float>(pixels);
  for (std::size_t q = 0; q < cs; ++q) y[q] *= inv;
}

// torch.flatten(adaptive_avg_pool2d(x, g), 1) of a channel-last (h*w, c) map: y[q * g * g + i * g + j] is the mean
// of channel q over rows [floor(i h / g), ceil((i + 1) h / g)) and columns [floor(j w / g), ceil((j + 1) w / g)).
inline void adaptive_avg_pool_flat(const float* x, int h, int w, int c, int g, float* y) {
  const std::size_t cs = static_cast<std::size_t>(c), cells = static_cast<std::size_t>(g) * static_cast<std::size_t>(g);
  for (int i = 0; i < g; ++i) {
    const int r0 = i * h / g, r1 = ((i + 1) * h + g - 1) / g;
    for (int j = 0; j < g; ++j) {
      const int c0 = j * w / g, c1 = ((j + 1) * w + g - 1) / g;
      const std::size_t cell = static_cast<std::size_t>(i) * static_cast<std::size_t>(g) + static_cast<std::size_t>(j);
      for (std::size_t q = 0; q < cs; ++q) y[q * cells + cell] = 0.f;
      for (int r = r0; r < r1; ++r) {
        for (int col = c0; col < c1; ++col) {
          const float* px =
              x + (static_cast<std::size_t>(r) * static_cast<std::size_t>(w) + static_cast<std::size_t>(col)) * cs;
          for (std::size_t q = 0; q < cs; ++q) y[q * cells + cell] += px[q];
        }
      }
      const float inv = 1.f / static_cast<float>((r1 - r0) * (c1 - c0));
      for (std::size_t q = 0; q < cs; ++q) y[q * cells + cell] *= inv;
    }
  }
}

// (C, H, W) planar -> (H*W, C) channel-last.
inline void chw_to_hwc(const float* x, int c, int h, int w, float* y) {
  const std::size_t hw = static_cast<std::size_t>(h) * static_cast<std::size_t>(w);
  for (std::size_t p = 0; p < hw; ++p) {
    for (int q = 0; q < c; ++q)
      y[p * static_cast<std::size_t>(c) + static_cast<std::size_t>(q)] = x[static_cast<std::size_t>(q) * hw + p];
  }
}

// (H*W, C) channel-last -> (C, H, W) planar.
inline void hwc_to_chw(const float* x, int c, int h, int w, float* y) {
  const std::size_t hw = static_cast<std::size_t>(h) * static_cast<std::size_t>(w);
  for (std::size_t p = 0; p < hw; ++p) {
    for (int q = 0; q < c; ++q)
      y[static_cast<std::size_t>(q) * hw + p] = x[p * static_cast<std::size_t>(c) + static_cast<std::size_t>(q)];
  }
}

}  // namespace t2a::nn
