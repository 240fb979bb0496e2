// Layer-level checks against direct formulas: GEMM (odd shapes, threads, epilogues), thread pool, activations,
// norms, convolution and pooling.
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include <atomic>
#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include <track2act/core/thread_pool.hpp>
#include <track2act/nn/attention.hpp>
#include <track2act/nn/layers.hpp>

namespace {

using namespace t2a::nn;

std::vector<float> random_vector(std::size_t n, unsigned seed, float lo = -1.f, float hi = 1.f) {
  std::mt19937 g(seed);
  std::uniform_real_distribution<float> u(lo, hi);
  std::vector<float> v(n);
  for (auto& x : v) x = u(g);
  return v;
}

TEST(ThreadPool, RunsEveryItemOnceAndRethrows) {
  t2a::ThreadPool pool(2);
  EXPECT_EQ(pool.num_threads(), 2);
  std::vector<std::atomic<int>> hits(1000);
  for (int rep = 0; rep < 50; ++rep) {
    pool.parallel_for(hits.size(), [&](std::size_t i, int worker) {
      EXPECT_GE(worker, 0);
      EXPECT_LT(worker, 2);
      hits[i].fetch_add(1);
    });
  }
  for (auto& h : hits) EXPECT_EQ(h.load(), 50);
  EXPECT_THROW(pool.parallel_for(100,
                                 [](std::size_t i, int) {
                                   if (i == 37) throw std::runtime_error("item 37");
                                 }),
               std::runtime_error);
  // Still usable afterwards, and nested calls run inline.
  std::atomic<int> count{0};
  pool.parallel_for(4, [&](std::size_t, int) { pool.parallel_for(3, [&](std::size_t, int) { count++; }); });
  EXPECT_EQ(count.load(), 12);
}

// Many small jobs in quick succession, some after the workers have gone to sleep: every item runs once, and a
// job returns only when its items are done (the results are read right after).
TEST(ThreadPool, SmallJobsBetweenSleepsRunEveryItemOnce) {
  for (const int threads : {2, 3}) {
    t2a::ThreadPool pool(threads);
    std::vector<int> hits(5);  // plain ints: a job that returned early would leave a count behind
    for (int rep = 0; rep < 3000; ++rep) {
      if (rep % 500 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(2));
      const std::size_t n = 1 + static_cast<std::size_t>(rep % 5);
      pool.parallel_for(n, [&](std::size_t i, int) { hits[i] += 1; });
      for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(hits[i], 1) << "job " << rep << " item " << i;
      std::fill(hits.begin(), hits.end(), 0);
    }
  }
}

void check_gemm(int m, int k, int n, t2a::ThreadPool* pool) {
  const auto a = random_vector(static_cast<std::size_t>(m) * k, 1);
  const auto w = random_vector(static_cast<std::size_t>(n) * k, 2);
  const auto b = random_vector(static_cast<std::size_t>(n), 3);
  Linear lin;
  lin.set(w.data(), b.data(), k, n);
  std::vector<float> scratch(packed_a_size(m, k));
  std::vector<float> y(static_cast<std::size_t>(m) * n);
  lin.forward(a.data(), m, y.data(), scratch.data(), pool);
  double max_err = 0;
  for (int i = 0; i < m; ++i) {
    for (int j = 0; j < n; ++j) {
      double r = b[j];
      for (int q = 0; q < k; ++q) r += double(a[i * k + q]) * w[j * k + q];
      max_err = std::max(max_err, std::abs(r - y[static_cast<std::size_t>(i) * n + j]));
    }
  }
  EXPECT_LT(max_err, 1e-4 * std::sqrt(double(k))) << m << "x" << k << "x" << n;
  // The one-row path.
  std::vector<float> yv(static_cast<std::size_t>(n));
  lin.forward_vector(a.data(), yv.data(), pool);
  for (int j = 0; j < n; ++j) EXPECT_NEAR(yv[j], y[j], 1e-4 * std::sqrt(double(k)));
}

TEST(Gemm, MatchesDirectSumsOnOddShapes) {
  t2a::ThreadPool pool(2);
  for (int m : {1, 5, 13, 37}) {
    for (int k : {1, 7, 64}) {
      for (int n : {1, 16, 45, 97}) {
        check_gemm(m, k, n, nullptr);
        check_gemm(m, k, n, &pool);
      }
    }
  }
  check_gemm(400, 300, 160, &pool);
}

TEST(Activations, MatchTheirFormulas) {
  auto x = random_vector(101, 4, -6.f, 6.f);
  auto g = x, e = x, s = x;
  gelu_tanh_inplace(g.data(), g.size());
  gelu_exact_inplace(e.data(), e.size());
  silu_inplace(s.data(), s.size());
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double v = x[i];
    EXPECT_NEAR(g[i], 0.5 * v * (1 + std::tanh(std::sqrt(2 / M_PI) * (v + 0.044715 * v * v * v))), 2e-6);
    EXPECT_NEAR(e[i], 0.5 * v * (1 + std::erf(v / std::sqrt(2.0))), 2e-6);
    EXPECT_NEAR(s[i], v / (1 + std::exp(-v)), 2e-6);
  }
}

TEST(Attention, SoftmaxIsStableForLargeScores) {
  // Scores of 1e4 would overflow a naive exp: the max-subtraction keeps them finite.
  const int p = 7, d = 8, heads = 2;
  std::vector<float> qkv(static_cast<std::size_t>(p) * 3 * d);
  for (int i = 0; i < p; ++i) {
    for (int j = 0; j < d; ++j) {
      qkv[i * 3 * d + j] = 100.f * (i == 0 ? 1.f : 0.5f);  // q
      qkv[i * 3 * d + d + j] = 100.f * float(i);           // k: token 6 dominates
      qkv[i * 3 * d + 2 * d + j] = float(i);               // v
    }
  }
  std::vector<float> out(static_cast<std::size_t>(p) * d);
  std::vector<AttentionScratch> scratch;
  attention_core(qkv.data(), p, d, heads, out.data(), false, scratch, nullptr);
  for (float v : out) {
    EXPECT_TRUE(std::isfinite(v));
    EXPECT_NEAR(v, 6.f, 1e-4);
  }
}

TEST(Conv2d, MatchesDirectConvolutionWithStrideAndPadding) {
  const int cin = 5, cout = 7, k = 3, stride = 2, pad = 1, h = 9, w = 6;
  const auto wt = random_vector(static_cast<std::size_t>(cout) * cin * k * k, 5);
  const auto bias = random_vector(static_cast<std::size_t>(cout), 6);
  t2a::io::SafeTensorsWriter writer;
  writer.add_f32("c.weight", {cout, cin, k, k}, wt.data());
  writer.add_f32("c.bias", {cout}, bias.data());
  const auto file = t2a::io::SafeTensors::from_bytes(writer.serialize());
  WeightStore store(file);
  Conv2d conv;
  conv.load(store, "c", {cin, cout, k, stride, pad}, true);
  EXPECT_TRUE(store.unused().empty());
  const auto x = random_vector(static_cast<std::size_t>(h) * w * cin, 7);  // (h*w, cin)
  const int ho = conv.out_size(h), wo = conv.out_size(w);
  std::vector<float> y(static_cast<std::size_t>(ho) * wo * cout);
  std::vector<float> scratch(conv.scratch_size(h, w));
  conv.forward(x.data(), h, w, y.data(), scratch.data());
  for (int oy = 0; oy < ho; ++oy) {
    for (int ox = 0; ox < wo; ++ox) {
      for (int o = 0; o < cout; ++o) {
        double r = bias[o];
        for (int ci = 0; ci < cin; ++ci) {
          for (int ky = 0; ky < k; ++ky) {
            for (int kx = 0; kx < k; ++kx) {
              const int iy = oy * stride - pad + ky, ix = ox * stride - pad + kx;
              if (iy < 0 || iy >= h || ix < 0 || ix >= w) continue;
              r += double(wt[((o * cin + ci) * k + ky) * k + kx]) * x[(iy * w + ix) * cin + ci];
            }
          }
        }
        EXPECT_NEAR(y[(oy * wo + ox) * cout + o], r, 1e-5);
      }
    }
  }
}

TEST(Pooling, MaxPoolPadsWithMinusInfinityAndAvgPoolAverages) {
  // 3x3 image, one channel, values 0..8; max pool 3x3 stride 2 pad 1 -> 2x2.
  std::vector<float> x(9);
  for (int i = 0; i < 9; ++i) x[i] = float(i) - 10.f;  // all negative: zero padding would be wrong
  std::vector<float> y(4);
  max_pool2d(x.data(), 3, 3, 1, 3, 2, 1, y.data());
  EXPECT_EQ(y[0], 4.f - 10.f);
  EXPECT_EQ(y[1], 5.f - 10.f);
  EXPECT_EQ(y[2], 7.f - 10.f);
  EXPECT_EQ(y[3], 8.f - 10.f);
  float avg = 0;
  global_avg_pool(x.data(), 9, 1, &avg);
  EXPECT_FLOAT_EQ(avg, 4.f - 10.f);
}

TEST(Norms, LayerNormAndGroupNormNormalise) {
  const auto x = random_vector(3 * 32, 8, -3.f, 5.f);
  t2a::io::SafeTensorsWriter writer;
  std::vector<float> gw(32, 2.f), gb(32, 0.5f);
  writer.add_f32("g.weight", {32}, gw.data());
  writer.add_f32("g.bias", {32}, gb.data());
  const auto file = t2a::io::SafeTensors::from_bytes(writer.serialize());
  WeightStore store(file);
  GroupNorm gn;
  gn.load(store, "g", 2, 32);
  std::vector<float> y(x.size()), scratch(64);
  gn.forward(x.data(), 3, y.data(), nullptr, false, scratch.data());
  for (int g = 0; g < 2; ++g) {  // each group of 16 channels over 3 pixels: mean 0.5, std 2
    double s = 0, s2 = 0;
    for (int p = 0; p < 3; ++p) {
      for (int q = 0; q < 16; ++q) {
        const double v = (y[p * 32 + g * 16 + q] - 0.5) / 2.0;
        s += v;
        s2 += v * v;
      }
    }
    EXPECT_NEAR(s / 48, 0.0, 1e-5);
    EXPECT_NEAR(s2 / 48, 1.0, 1e-3);
  }
  LayerNorm ln(32, 1e-6f);
  std::vector<float> z(x.size());
  ln.forward(x.data(), 3, z.data());
  for (int r = 0; r < 3; ++r) {
    double s = 0;
    for (int q = 0; q < 32; ++q) s += z[r * 32 + q];
    EXPECT_NEAR(s, 0.0, 1e-4);
  }
}

}  // namespace
