// A build without the bf16 kernel (T2A_NN_NO_BF16, as on a compiler or processor without it): asking for bf16 is
// an error that says what is missing, automatic falls back to fp32, and the fp32 path is untouched.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include <track2act/nn/dit.hpp>
#include <track2act/policy/residual_policy.hpp>
#include "nn_test_util.hpp"

#ifndef T2A_NN_NO_BF16
#error "this test is compiled with T2A_NN_NO_BF16"
#endif

namespace {

using namespace t2a::nn;

TEST(Bf16Unsupported, AskingForBf16SaysWhatIsMissing) {
  EXPECT_FALSE(cpu_supports_bf16());
  try {
    resolve_precision(Precision::bf16);
    FAIL() << "bf16 resolved without a kernel";
  } catch (const t2a::UnsupportedError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("bf16 inference needs"), std::string::npos) << m;
    EXPECT_NE(m.find("AVX-512"), std::string::npos) << m;
  }
  EXPECT_EQ(resolve_precision(Precision::automatic), Precision::fp32);
}

TEST(Bf16Unsupported, ModelsRefuseBf16AtLoadAndRunFp32OnAutomatic) {
  const auto weights = t2a::io::SafeTensors::open(t2a_test::nn_data("dit_small.safetensors"));
  DiTOptions opt;
  opt.num_threads = 1;
  opt.precision = Precision::bf16;
  EXPECT_THROW(DiT::load(weights, opt), t2a::UnsupportedError);
  opt.precision = Precision::automatic;
  DiT model = DiT::load(weights, opt);
  EXPECT_EQ(model.precision(), Precision::fp32);
  Linear l;
  std::vector<float> w(6, 0.5f);
  l.set(w.data(), nullptr, 3, 2);
  EXPECT_THROW(l.set_precision(Precision::bf16), t2a::UnsupportedError);
}

}  // namespace
