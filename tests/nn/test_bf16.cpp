// The bf16 path (nn/gemm_bf16.hpp): conversions bit-identical to the hardware's, the GEMM equal to exact sums of
// the rounded operands, every packing equal to the others, and the layers, the attention core, the DiT and the
// encoder within 1e-2 relative of the fp32 path (and of the PyTorch fp32 reference). The tests that run the kernel
// skip on processors without AVX512_BF16; the errors for asking anyway are checked in test_bf16_unsupported.cpp.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <random>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <track2act/nn/attention.hpp>
#include <track2act/nn/dit.hpp>
#include <track2act/nn/gemm_bf16.hpp>
#include <track2act/nn/layers.hpp>
#include <track2act/nn/resnet.hpp>
#include "nn_test_util.hpp"

namespace {

using namespace t2a::nn;
using t2a_test::relative_error;

#define SKIP_WITHOUT_BF16()                                                          \
  if (!cpu_supports_bf16()) {                                                        \
    GTEST_SKIP() << "no bf16 kernel on this processor: " << bf16_missing_features(); \
  }

std::vector<float> normal_vector(std::size_t n, unsigned seed, float sigma = 1.f) {
  std::mt19937 g(seed);
  std::normal_distribution<float> d(0.f, sigma);
  std::vector<float> v(n);
  for (auto& x : v) x = d(g);
  return v;
}

// Prints the figure for the record and checks it.
void expect_close(const std::string& what, const float* actual, const std::vector<float>& expected, double tol) {
  const double err = relative_error(actual, expected);
  std::printf("[bf16] %-34s max rel err %.3e (%zu values)\n", what.c_str(), err, expected.size());
  EXPECT_LT(err, tol) << what;
}

TEST(Bf16Conversion, RoundsToNearestEvenAndKeepsSpecialValues) {
  EXPECT_EQ(float_to_bf16(1.f), 0x3f80);
  EXPECT_EQ(float_to_bf16(-2.f), 0xc000);
  // 1 + 2^-8 is halfway between 1 and 1 + 2^-7: ties go to the even mantissa (1); a hair above goes up.
  EXPECT_EQ(bf16_to_float(float_to_bf16(1.f + std::ldexp(1.f, -8))), 1.f);
  EXPECT_EQ(bf16_to_float(float_to_bf16(1.f + std::ldexp(1.f, -8) + std::ldexp(1.f, -20))), 1.f + std::ldexp(1.f, -7));
  EXPECT_EQ(bf16_to_float(float_to_bf16(1.f + 3 * std::ldexp(1.f, -8))), 1.f + std::ldexp(1.f, -6));
  EXPECT_TRUE(std::isinf(bf16_to_float(float_to_bf16(std::numeric_limits<float>::infinity()))));
  EXPECT_TRUE(std::isnan(bf16_to_float(float_to_bf16(std::numeric_limits<float>::quiet_NaN()))));
  EXPECT_TRUE(std::isinf(bf16_to_float(float_to_bf16(std::numeric_limits<float>::max()))));  // overflows to inf
  EXPECT_EQ(bf16_to_float(float_to_bf16(std::numeric_limits<float>::denorm_min())), 0.f);
}

TEST(Bf16Conversion, ScalarMatchesTheVectorInstructionBitForBit) {
  SKIP_WITHOUT_BF16();
  // Every 16-float block goes through vcvtneps2bf16, the odd tail through the scalar code: compare both on the
  // same values, ties, denormals and specials included.
  std::vector<float> v = normal_vector(4096, 1, 3.f);
  std::mt19937 g(2);
  for (std::size_t i = 0; i < v.size(); i += 7) {
    std::uint32_t u = static_cast<std::uint32_t>(g());
    if (i % 3 == 0) u = (u & 0xffff0000u) | 0x8000u;  // exact ties
    std::memcpy(&v[i], &u, 4);
  }
  v[5] = std::numeric_limits<float>::denorm_min();
  v[6] = -std::numeric_limits<float>::infinity();
  v[9] = std::numeric_limits<float>::quiet_NaN();
  std::vector<std::uint16_t> vec(v.size());
  detail::store_bf16_pairs(v.data(), static_cast<int>(v.size()), vec.data(), 2);
  for (std::size_t i = 0; i < v.size(); ++i) {
    const std::uint16_t s = float_to_bf16(v[i]);
    if (std::isnan(v[i])) {
      EXPECT_TRUE(std::isnan(bf16_to_float(vec[i]))) << i;
    } else {
      ASSERT_EQ(vec[i], s) << "value " << v[i] << " at " << i;
    }
  }
}

// C (m, n) = A (m, k) W^T in double, from the bf16-rounded operands.
std::vector<double> exact_rounded_product(const std::vector<float>& a, const std::vector<float>& w, int m, int k, int n,
                                          std::vector<double>* magnitude) {
  std::vector<double> c(static_cast<std::size_t>(m) * n);
  magnitude->assign(c.size(), 0.0);
  for (int i = 0; i < m; ++i) {
    for (int j = 0; j < n; ++j) {
      double s = 0.0, mag = 0.0;
      for (int q = 0; q < k; ++q) {
        const double p = static_cast<double>(round_to_bf16(a[static_cast<std::size_t>(i) * k + q])) *
                         round_to_bf16(w[static_cast<std::size_t>(j) * k + q]);
        s += p;
        mag += std::abs(p);
      }
      c[static_cast<std::size_t>(i) * n + j] = s;
      (*magnitude)[static_cast<std::size_t>(i) * n + j] = mag;
    }
  }
  return c;
}

TEST(GemmBf16, EqualsExactSumsOfTheRoundedOperandsOnOddShapes) {
  SKIP_WITHOUT_BF16();
  t2a::ThreadPool pool(2);
  // m past a strip (last strips of 1, 4, 7 and 8 rows: each of the kernel's row counts), k odd and past the k block
  // (T2A_NN_GEMM_BF16_KC, 1024), n past a panel.
  const int shapes[][3] = {{1, 1, 1},     {13, 7, 33},   {25, 2101, 65}, {12, 512, 32},
                           {40, 64, 100}, {19, 300, 40}, {20, 1030, 64}};
  for (const auto& s : shapes) {
    const int m = s[0], k = s[1], n = s[2];
    const auto a = normal_vector(static_cast<std::size_t>(m) * k, 3);
    const auto w = normal_vector(static_cast<std::size_t>(n) * k, 4);
    std::vector<double> mag;
    const auto expected = exact_rounded_product(a, w, m, k, n, &mag);
    FloatBuffer fp(packed_a_size(m, k));
    pack_a(a.data(), m, k, static_cast<std::size_t>(k), fp.data());
    Bf16Buffer pa(packed_a_bf16_size(m, k));
    repack_a_bf16(fp.data(), m, k, pa.data());
    PackedBBf16 b;
    b.pack_transposed(w.data(), n, k, static_cast<std::size_t>(k));
    // The same A as row-major bf16 rows (what the layers and attention use).
    const std::size_t lda = bf16_kpad(k) + 2;  // a leading dimension wider than the row
    Bf16Buffer rows(gemm_strips(m) * kGemmMR * lda);
    bf16_rows_from_float(a.data(), m, k, static_cast<std::size_t>(k), rows.data(), lda);
    for (t2a::ThreadPool* p : {static_cast<t2a::ThreadPool*>(nullptr), &pool}) {
      std::vector<float> c(static_cast<std::size_t>(m) * n, NAN), c_rows(c.size(), NAN);
      gemm_packed_bf16(pa.data(), m, b, StoreBias{c.data(), static_cast<std::size_t>(n), nullptr}, p);
      gemm_rows_bf16(rows.data(), lda, m, b, StoreBias{c_rows.data(), static_cast<std::size_t>(n), nullptr}, p);
      double worst = 0.0;
      for (std::size_t i = 0; i < c.size(); ++i) worst = std::max(worst, std::abs(c[i] - expected[i]) / mag[i]);
      // fp32 accumulation of k products: a few ulps of the sum of magnitudes.
      EXPECT_LT(worst, 1e-6) << m << "x" << k << "x" << n;
      EXPECT_EQ(c_rows, c) << "row-major A, " << m << "x" << k << "x" << n;
    }
  }
}

// A row's results do not depend on how many rows the product has (the last strip's shorter kernels sum in the
// same order), so a token's output is the same whatever the token count.
TEST(GemmBf16, ARowsResultDoesNotDependOnTheRowCount) {
  SKIP_WITHOUT_BF16();
  const int k = 1100, n = 70, m_all = 36;
  const auto a = normal_vector(static_cast<std::size_t>(m_all) * k, 5);
  const auto w = normal_vector(static_cast<std::size_t>(n) * k, 6);
  PackedBBf16 b;
  b.pack_transposed(w.data(), n, k, static_cast<std::size_t>(k));
  const std::size_t lda = bf16_kpad(k);
  auto product = [&](int m) {
    Bf16Buffer rows(gemm_strips(m) * kGemmMR * lda);
    bf16_rows_from_float(a.data(), m, k, static_cast<std::size_t>(k), rows.data(), lda);
    std::vector<float> c(static_cast<std::size_t>(m) * n, NAN);
    gemm_rows_bf16(rows.data(), lda, m, b, StoreBias{c.data(), static_cast<std::size_t>(n), nullptr});
    return c;
  };
  const auto all = product(m_all);
  for (int m : {25, 28, 31, 32, 35}) {
    const auto some = product(m);
    for (std::size_t i = 0; i < some.size(); ++i) ASSERT_EQ(some[i], all[i]) << "m " << m << ", value " << i;
  }
}

TEST(GemmBf16, EveryPackingGivesTheSameOperand) {
  SKIP_WITHOUT_BF16();
  const int m = 30, k = 77, n = 45;
  const auto a = normal_vector(static_cast<std::size_t>(m) * k, 5);
  const auto w = normal_vector(static_cast<std::size_t>(n) * k, 6);
  // A: the fp32 packed-A layout the fused producers write, rounded into the documented bf16 layout (row r's pair
  // (kk, kk+1) of strip s at s*MR*kpad + (kk/2)*2*MR + 2r, zeros past m and after an odd k).
  FloatBuffer fp(packed_a_size(m, k));
  pack_a(a.data(), m, k, static_cast<std::size_t>(k), fp.data());
  Bf16Buffer repacked(packed_a_bf16_size(m, k));
  repack_a_bf16(fp.data(), m, k, repacked.data());
  const std::size_t kp = bf16_kpad(k);
  for (std::size_t i = 0; i < gemm_strips(m) * kGemmMR; ++i) {
    for (std::size_t kk = 0; kk < kp; ++kk) {
      const float want = i < static_cast<std::size_t>(m) && kk < static_cast<std::size_t>(k)
                             ? round_to_bf16(a[i * static_cast<std::size_t>(k) + kk])
                             : 0.f;
      const std::size_t at = (i / kGemmMR) * kGemmMR * kp + (kk / 2) * 2 * kGemmMR + 2 * (i % kGemmMR) + (kk & 1);
      ASSERT_EQ(bf16_to_float(repacked.data()[at]), want) << "row " << i << " column " << kk;
    }
  }
  // B: W^T from (n, k), B from (k, n) row-major, and from an fp32 PackedB.
  std::vector<float> wt(static_cast<std::size_t>(k) * n);
  for (int j = 0; j < n; ++j)
    for (int q = 0; q < k; ++q) wt[static_cast<std::size_t>(q) * n + j] = w[static_cast<std::size_t>(j) * k + q];
  PackedBBf16 b1, b2, b3;
  b1.pack_transposed(w.data(), n, k, static_cast<std::size_t>(k));
  b2.pack(wt.data(), k, n, static_cast<std::size_t>(n));
  PackedB f;
  f.pack_transposed(w.data(), n, k, static_cast<std::size_t>(k));
  b3.from_packed(f);
  for (int q = 0; q < k; ++q) {
    for (int j = 0; j < n; ++j) {
      const float want = round_to_bf16(w[static_cast<std::size_t>(j) * k + q]);
      ASSERT_EQ(b1.at(q, j), want);
      ASSERT_EQ(b2.at(q, j), want);
      ASSERT_EQ(b3.at(q, j), want);
    }
  }
  const std::size_t words = packed_b_bf16_size(k, n);
  for (std::size_t i = 0; i < words; ++i) {
    ASSERT_EQ(b1.panel(0)[i], b2.panel(0)[i]) << i;  // padding included
    ASSERT_EQ(b1.panel(0)[i], b3.panel(0)[i]) << i;
  }
}

TEST(GemmBf16, VectorProductMatchesTheMatrixProduct) {
  SKIP_WITHOUT_BF16();
  t2a::ThreadPool pool(2);
  for (int k : {1, 9, 1024, 9001}) {  // 9001: past the 8192-value stack block
    const int n = 300;
    const auto x = normal_vector(static_cast<std::size_t>(k), 7);
    const auto w = normal_vector(static_cast<std::size_t>(n) * k, 8);
    const auto bias = normal_vector(static_cast<std::size_t>(n), 9);
    std::vector<double> mag;
    const auto expected = exact_rounded_product(x, w, 1, k, n, &mag);
    PackedBBf16 b;
    b.pack_transposed(w.data(), n, k, static_cast<std::size_t>(k));
    std::vector<float> y(static_cast<std::size_t>(n));
    gemv_bf16(b, x.data(), bias.data(), y.data(), &pool);
    for (int j = 0; j < n; ++j) EXPECT_NEAR(y[j], expected[j] + bias[j], 1e-6 * mag[j] + 1e-6) << k << " " << j;
  }
}

TEST(LinearBf16, IsWithinBf16RoundingOfFp32AndCannotGoBack) {
  SKIP_WITHOUT_BF16();
  const int m = 37, in = 300, out = 70;
  const auto w = normal_vector(static_cast<std::size_t>(out) * in, 10, 0.05f);
  const auto bias = normal_vector(static_cast<std::size_t>(out), 11);
  const auto x = normal_vector(static_cast<std::size_t>(m) * in, 12);
  Linear l32, l16;
  l32.set(w.data(), bias.data(), in, out);
  l16.set(w.data(), bias.data(), in, out);
  l16.set_precision(Precision::bf16);
  EXPECT_EQ(l16.precision(), Precision::bf16);
  EXPECT_TRUE(l16.packed_weight().empty());  // the fp32 copy is freed
  std::vector<float> y32(static_cast<std::size_t>(m) * out), y16(y32.size());
  FloatBuffer scratch(packed_a_size(m, in));
  l32.forward(x.data(), m, y32.data(), scratch.data());
  l16.forward(x.data(), m, y16.data(), scratch.data());
  expect_close("Linear 37x300 -> 70", y16.data(), y32, 1e-2);
  // The fused path: A in fp32 packed layout, rounded inside gemm().
  FloatBuffer pa(packed_a_size(m, in));
  pack_a(x.data(), m, in, static_cast<std::size_t>(in), pa.data());
  std::vector<float> y16b(y32.size());
  Bf16Buffer a16;
  l16.gemm(pa.data(), m, StoreBias{y16b.data(), static_cast<std::size_t>(out), l16.bias()}, nullptr, a16);
  EXPECT_EQ(y16b, y16);
  std::vector<float> v32(static_cast<std::size_t>(out)), v16(v32.size());
  l32.forward_vector(x.data(), v32.data());
  l16.forward_vector(x.data(), v16.data());
  expect_close("Linear vector", v16.data(), v32, 1e-2);
  EXPECT_THROW(l16.set_precision(Precision::fp32), t2a::InvalidArgument);
  l16.set_precision(Precision::bf16);  // no-op
}

TEST(AttentionBf16, CoreIsWithin1e2OfFp32) {
  SKIP_WITHOUT_BF16();
  t2a::ThreadPool pool(2);
  const int p = 130, heads = 4, d = 4 * 64;
  const auto qkv = normal_vector(static_cast<std::size_t>(p) * 3 * d, 13, 1.5f);
  std::vector<float> o32(static_cast<std::size_t>(p) * d), o16(o32.size());
  std::vector<AttentionScratch> s32, s16;
  attention_core(qkv.data(), p, d, heads, o32.data(), false, s32, &pool);
  attention_core(qkv.data(), p, d, heads, o16.data(), false, s16, &pool, Precision::bf16);
  expect_close("attention core 130 tok, 4x64", o16.data(), o32, 1e-2);
  // Packed output: the same values in packed-A layout.
  FloatBuffer packed(packed_a_size(p, d));
  attention_core(qkv.data(), p, d, heads, packed.data(), true, s16, &pool, Precision::bf16);
  for (int i = 0; i < p; i += 17)
    for (int c = 0; c < d; c += 5)
      EXPECT_EQ(packed.data()[packed_a_index(i, c, d)], o16[static_cast<std::size_t>(i) * d + c]);
}

// From bf16 operands (the qkv product's bf16 rows, bf16 rows out): bit for bit attention_core at bf16 from the fp32
// qkv that rounds to them, rounded once; the rows past P zeroed for the next product.
TEST(AttentionBf16, CoreFromBf16RowsEqualsTheFp32InputPathBitForBit) {
  SKIP_WITHOUT_BF16();
  t2a::ThreadPool pool(2);
  for (const auto& [p, heads, hd] : {std::tuple{130, 4, 64}, std::tuple{37, 3, 20}}) {
    const int d = heads * hd;
    const std::size_t ld3 = static_cast<std::size_t>(3 * d) + 6;  // a leading dimension wider than the row
    const auto qkv = normal_vector(static_cast<std::size_t>(p) * 3 * d, 17, 1.5f);
    const std::size_t padded = gemm_strips(p) * kGemmMR;
    std::vector<std::uint16_t> qkv16(padded * ld3, 0);
    std::vector<float> rounded(qkv.size());
    for (int i = 0; i < p; ++i) {
      for (int c = 0; c < 3 * d; ++c) {
        const std::size_t src = static_cast<std::size_t>(i) * 3 * d + c;
        qkv16[static_cast<std::size_t>(i) * ld3 + c] = float_to_bf16(qkv[src]);
        rounded[src] = round_to_bf16(qkv[src]);
      }
    }
    std::vector<float> expected(static_cast<std::size_t>(p) * d);
    std::vector<AttentionScratch> s_ref, s_new;
    attention_core(rounded.data(), p, d, heads, expected.data(), false, s_ref, &pool, Precision::bf16);
    const std::size_t ldo = bf16_kpad(d) + 4;
    std::vector<std::uint16_t> out(padded * ldo, 0xffff);  // NaN everywhere: the rows past P must be rewritten
    attention_core_bf16(qkv16.data(), ld3, p, d, heads, out.data(), ldo, s_new, &pool);
    for (int i = 0; i < p; ++i) {
      for (int c = 0; c < d; ++c) {
        ASSERT_EQ(out[static_cast<std::size_t>(i) * ldo + c],
                  float_to_bf16(expected[static_cast<std::size_t>(i) * d + c]))
            << "token " << i << " column " << c << " (P " << p << ", head size " << hd << ")";
      }
    }
    for (std::size_t i = static_cast<std::size_t>(p); i < padded; ++i) {
      for (std::size_t c = 0; c < bf16_kpad(d); ++c) ASSERT_EQ(out[i * ldo + c], 0) << "padding row " << i;
    }
  }
}

// The packers from bf16 values give the same operand as the fp32 packers from those values widened.
TEST(Bf16Packing, FromBf16RowsEqualsFromTheirFloatValues) {
  SKIP_WITHOUT_BF16();
  for (const auto& [k, n] : {std::pair{64, 130}, std::pair{37, 45}, std::pair{130, 64}}) {
    const std::size_t ld = static_cast<std::size_t>(std::max(k, n)) + 3;
    const auto w = normal_vector(static_cast<std::size_t>(std::max(k, n)) * ld, 23);
    std::vector<std::uint16_t> w16(w.size());
    std::vector<float> wr(w.size());
    for (std::size_t i = 0; i < w.size(); ++i) {
      w16[i] = float_to_bf16(w[i]);
      wr[i] = bf16_to_float(w16[i]);
    }
    PackedBBf16 from_float, from_bf16;
    from_float.pack_transposed(wr.data(), n, k, ld);  // B = W^T, W (n, k)
    from_bf16.pack_transposed_bf16(w16.data(), n, k, ld);
    PackedBBf16 b_float, b_bf16;
    b_float.pack(wr.data(), k, n, ld);  // B (k, n)
    b_bf16.pack_bf16(w16.data(), k, n, ld);
    const int kp = static_cast<int>(bf16_kpad(k));
    const int np = static_cast<int>(gemm_panels(n)) * kGemmNR;
    for (int kk = 0; kk < kp; ++kk) {
      for (int j = 0; j < np; ++j) {
        ASSERT_EQ(from_bf16.at(kk, j), from_float.at(kk, j)) << "W^T (" << kk << ", " << j << "), k " << k;
        ASSERT_EQ(b_bf16.at(kk, j), b_float.at(kk, j)) << "B (" << kk << ", " << j << "), k " << k;
      }
    }
  }
}

// The DiT at bf16 against the PyTorch fp32 reference: the condition exactly as at fp32 (those layers stay fp32),
// every block and the output within 1e-2.
void check_dit_bf16(const t2a::io::SafeTensors& file, const t2a::io::SafeTensors& ref, const std::string& prefix,
                    const std::string& what) {
  DiTOptions opt;
  opt.num_threads = 2;
  opt.precision = Precision::bf16;
  DiT model = DiT::load(file, opt);
  EXPECT_EQ(model.precision(), Precision::bf16);
  const int c = model.in_channels();
  const int p = static_cast<int>(ref.info("x").shape.back());
  const auto x = ref.to_float("x");
  const auto z = ref.to_float("z");
  const float t = ref.to_float("t")[0];
  std::vector<float> y(static_cast<std::size_t>(model.hidden_size())), cond(y.size());
  model.embed_label(z.data(), y.data());
  model.condition(t, y.data(), cond.data());
  t2a_test::expect_parity(what + " condition", cond.data(), ref.to_float(prefix + "condition"));
  std::vector<float> out(static_cast<std::size_t>(model.out_channels() * p));
  DiTTrace trace;
  model.forward(x.data(), p, cond.data(), out.data(), &trace);
  (void)c;
  for (int i = 0; i < model.depth(); ++i) {
    const std::string name = prefix + "block" + std::to_string(i);
    expect_close(what + " " + name, trace.blocks[static_cast<std::size_t>(i)].data(), ref.to_float(name), 1e-2);
  }
  expect_close(what + " out", out.data(), ref.to_float(prefix + "out"), 1e-2);
}

TEST(DiTBf16, SmallConfigurationIsWithin1e2OfPyTorchFp32InEveryBlock) {
  SKIP_WITHOUT_BF16();
  const auto weights = t2a::io::SafeTensors::open(t2a_test::nn_data("dit_small.safetensors"));
  const auto ref = t2a::io::SafeTensors::open(t2a_test::nn_data("dit_small_ref.safetensors"));
  check_dit_bf16(weights, ref, "s0.", "small");
}

TEST(DiTBf16, ReleasedWidthBlockIsWithin1e2OfPyTorchFp32) {
  SKIP_WITHOUT_BF16();
  const auto ref = t2a::io::SafeTensors::open(t2a_test::nn_data("dit_wide_ref.safetensors"));
  t2a::io::SafeTensorsWriter w;
  t2a_test::add_generated_weights(ref, w);
  w.set_metadata("num_heads", ref.metadata_or("num_heads", ""));
  const auto file = t2a_test::to_file(w, "dit_wide(generated)");
  check_dit_bf16(file, ref, "", "released width");
}

// The F32 tensors of `file` written as BF16 (the shape of `bad_name`, when given, transposed).
t2a::io::SafeTensors as_bf16_file(const t2a::io::SafeTensors& file, const std::string& bad_name = "") {
  t2a::io::SafeTensorsWriter w;
  for (const auto& t : file.tensors()) {
    const auto v = file.to_float(t.name);
    std::vector<std::uint16_t> h(v.size());
    for (std::size_t i = 0; i < v.size(); ++i) h[i] = float_to_bf16(v[i]);
    auto shape = t.shape;
    if (t.name == bad_name) std::swap(shape.front(), shape.back());
    w.add(t.name, t2a::io::Dtype::kBF16, shape, h.data(), h.size() * sizeof(std::uint16_t));
  }
  for (const auto& [k, v] : file.metadata()) w.set_metadata(k, v);
  return t2a_test::to_file(w, "bf16 copy");
}

TEST(DiTBf16, Bf16FilesLoadOnBothPathsAndWrongShapesAreNamed) {
  const auto f32 = t2a::io::SafeTensors::open(t2a_test::nn_data("dit_small.safetensors"));
  const auto ref = t2a::io::SafeTensors::open(t2a_test::nn_data("dit_small_ref.safetensors"));
  const auto b16 = as_bf16_file(f32);
  const auto x = ref.to_float("x");
  const auto z = ref.to_float("z");
  const float t = ref.to_float("t")[0];
  const int p = static_cast<int>(ref.info("x").shape.back());
  std::vector<Precision> paths{Precision::fp32};
  if (cpu_supports_bf16()) paths.push_back(Precision::bf16);
  for (const auto precision : paths) {
    DiTOptions opt;
    opt.num_threads = 1;
    opt.precision = precision;
    DiT model = DiT::load(b16, opt);
    std::vector<float> y(static_cast<std::size_t>(model.hidden_size()));
    model.embed_label(z.data(), y.data());
    std::vector<float> out(static_cast<std::size_t>(model.out_channels() * p));
    model.forward(x.data(), p, t, y.data(), out.data());
    // Weights rounded to bf16 (and, on the bf16 path, activations too) against PyTorch's fp32.
    expect_close(std::string("bf16 file on the ") + to_string(precision) + " path", out.data(), ref.to_float("s0.out"),
                 2e-2);
  }
  const std::string bad = "blocks.1.mlp.fc2.weight";
  try {
    DiT::load(as_bf16_file(f32, bad));
    FAIL() << "a transposed BF16 tensor was accepted";
  } catch (const t2a::ShapeError& e) {
    EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
  }
}

TEST(EncoderBf16, EmbeddingsAreWithin1e2OfPyTorchFp32) {
  SKIP_WITHOUT_BF16();
  const auto ref = t2a::io::SafeTensors::open(t2a_test::nn_data("resnet_ref.safetensors"));
  t2a::io::SafeTensorsWriter w;
  t2a_test::add_generated_weights(ref, w, "vision_encoder.");
  const auto file = t2a_test::to_file(w, "resnet(generated)");
  auto net = ResNet18GN::load(file, "vision_encoder.", false, std::make_shared<t2a::ThreadPool>(2));
  net.set_precision(Precision::automatic);
  EXPECT_EQ(net.precision(), Precision::bf16);
  const auto images = ref.to_float("images");
  const auto expected = ref.to_float("embedding");
  for (int i = 0; i < 2; ++i) {
    std::vector<float> emb(512);
    net.forward(images.data() + static_cast<std::size_t>(i) * 3 * 128 * 128, 128, 128, emb.data());
    const std::vector<float> e(expected.begin() + i * 512, expected.begin() + (i + 1) * 512);
    expect_close("ResNet18-GN embedding " + std::to_string(i), emb.data(), e, 1e-2);
  }
}

TEST(Precision, ParsesItsNamesAndRefusesOthers) {
  EXPECT_EQ(parse_precision("fp32"), Precision::fp32);
  EXPECT_EQ(parse_precision("bf16"), Precision::bf16);
  EXPECT_EQ(parse_precision("auto"), Precision::automatic);
  try {
    parse_precision("fp16");
    FAIL();
  } catch (const t2a::InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("'fp16'"), std::string::npos);
  }
  EXPECT_EQ(resolve_precision(Precision::fp32), Precision::fp32);
  EXPECT_EQ(resolve_precision(Precision::automatic), cpu_supports_bf16() ? Precision::bf16 : Precision::fp32);
}

}  // namespace
