#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include <track2act/diffusion/schedule.hpp>
#include <track2act/io/safetensors.hpp>

namespace {

using namespace t2a::diffusion;

t2a::io::SafeTensors ref() {
  return t2a::io::SafeTensors::open(std::string(T2A_TEST_DATA_DIR) + "/diffusion/schedule_ref.safetensors");
}

// max |a - b| / |b| over entries (absolute where b is 0).
double rel_diff(const std::vector<double>& a, const std::vector<double>& b) {
  EXPECT_EQ(a.size(), b.size());
  double m = 0;
  for (std::size_t i = 0; i < a.size() && i < b.size(); ++i) {
    const double d = std::abs(a[i] - b[i]) / (b[i] == 0 ? 1.0 : std::abs(b[i]));
    m = std::max(m, d);
  }
  return m;
}

TEST(Schedule, LinearBetasMatchNumPyLinspace) {
  const auto f = ref();
  EXPECT_EQ(linear_betas(1000), f.to_double("linear1000.betas"));  // bit for bit
  EXPECT_EQ(linear_betas(100), f.to_double("linear100.betas"));
  EXPECT_LT(rel_diff(cosine_betas(1000), f.to_double("cosine1000.betas")), 1e-12);
}

TEST(Schedule, DerivedQuantitiesOf1000LinearSteps) {
  const auto f = ref();
  const Schedule s = Schedule::from_betas(linear_betas(1000));
  const std::vector<std::pair<std::string, const std::vector<double>*>> q = {
      {"alphas_cumprod", &s.alphas_cumprod},
      {"alphas_cumprod_prev", &s.alphas_cumprod_prev},
      {"sqrt_recip_alphas_cumprod", &s.sqrt_recip_alphas_cumprod},
      {"sqrt_recipm1_alphas_cumprod", &s.sqrt_recipm1_alphas_cumprod},
      {"posterior_variance", &s.posterior_variance},
      {"posterior_log_variance_clipped", &s.posterior_log_variance_clipped},
      {"posterior_mean_coef1", &s.posterior_mean_coef1},
      {"posterior_mean_coef2", &s.posterior_mean_coef2}};
  for (const auto& [name, values] : q) {
    EXPECT_LT(rel_diff(*values, f.to_double("linear1000." + name)), 1e-14) << name;
  }
  EXPECT_EQ(s.alphas_cumprod, f.to_double("linear1000.alphas_cumprod"));  // the same sequential product
}

TEST(Schedule, RespacedTimestepSetsMatchThePythonRuleExactly) {
  const auto f = ref();
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"s250", "250"}, {"s25", "25"}, {"ddim50", "ddim50"}, {"s10_20_30", "10,20,30"}};
  for (const auto& [name, spacing] : cases) {
    const auto expected = f.to_int64("timesteps." + name);
    const auto got = space_timesteps(1000, spacing);
    ASSERT_EQ(got.size(), expected.size()) << spacing;
    for (std::size_t i = 0; i < got.size(); ++i) EXPECT_EQ(got[i], expected[i]) << spacing << " #" << i;
    const Schedule r = Schedule::respaced(linear_betas(1000), spacing);
    EXPECT_LT(rel_diff(r.betas, f.to_double("respaced_betas." + name)), 1e-13) << spacing;
    EXPECT_LT(
        rel_diff(r.posterior_log_variance_clipped, f.to_double("respaced_posterior_log_variance_clipped." + name)),
        1e-13)
        << spacing;
    EXPECT_EQ(r.timestep_map, got);
  }
}

TEST(Schedule, BadSpacingIsRefused) {
  EXPECT_THROW(space_timesteps(1000, "ddim999"), t2a::InvalidArgument);  // no integer stride gives 999
  EXPECT_THROW(space_timesteps(1000, "2000"), t2a::InvalidArgument);
  EXPECT_THROW(space_timesteps(1000, "10,,3"), t2a::InvalidArgument);
  EXPECT_THROW(space_timesteps(1000, "abc"), t2a::InvalidArgument);
  EXPECT_THROW(space_timesteps(1000, ""), t2a::InvalidArgument);
  EXPECT_EQ(space_timesteps(1000, "1"), std::vector<int>{0});
  EXPECT_EQ(space_timesteps(10, "10").size(), 10u);
}

}  // namespace
