// The samplers as an algorithm reference, against a denoiser known in closed form. When the data is one point x*,
// the optimal noise prediction is exact: x_t = sqrt(ab_t) x* + sqrt(1 - ab_t) eps gives
// eps(x_t, t) = (x_t - sqrt(ab_t) x*) / sqrt(1 - ab_t). With it every step's x0 estimate is x* itself, so DDIM and
// DPM-Solver++ must return x*, and so must DDPM whatever its noise: its last step is the posterior mean at
// ab_prev = 1, which is x0 alone. The fixed variances are checked against their formulas (IDDPM's).
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include <track2act/diffusion/samplers.hpp>
#include <track2act/diffusion/schedule.hpp>

namespace {

using namespace t2a::diffusion;
using t2a::MatrixRowF;

constexpr int kChannels = 16, kPoints = 7;

// x* (C, P): channels 0 and 1 are the query points (the samplers pin them), the rest a fixed pattern in (-1, 1).
MatrixRowF data_point() {
  MatrixRowF x(kChannels, kPoints);
  for (int c = 0; c < kChannels; ++c)
    for (int p = 0; p < kPoints; ++p) x(c, p) = static_cast<float>(0.8 * std::sin(0.7 * c + 1.3 * p + 0.2));
  return x;
}

// The exact eps of the one-point data (and v = 0 for the learned-variance channels), at the original timestep t.
ModelFn one_point_denoiser(const MatrixRowF& target, int out_channels) {
  const Schedule base = Schedule::from_betas(make_betas(BetaSchedule::kLinear, 1000));
  return [target, out_channels, base](float t, int samples, int points, const float* x, float* out) {
    const double ab = base.alphas_cumprod[static_cast<std::size_t>(t)];
    const double a = std::sqrt(ab), b = std::sqrt(1.0 - ab);
    for (int s = 0; s < samples; ++s) {
      const float* xs = x + static_cast<std::size_t>(s) * kChannels * points;
      float* os = out + static_cast<std::size_t>(s) * out_channels * points;
      for (int c = 0; c < out_channels; ++c)
        for (int p = 0; p < points; ++p) {
          os[c * points + p] = c < kChannels ? static_cast<float>((xs[c * points + p] - a * target(c, p)) / b) : 0.0f;
        }
    }
  };
}

double max_abs_difference(const MatrixRowF& a, const MatrixRowF& b) { return (a - b).cwiseAbs().maxCoeff(); }

SampleProblem one_point_problem(const MatrixRowF& target, int out_channels, int samples) {
  SampleProblem problem;
  problem.channels = kChannels;
  problem.out_channels = out_channels;
  problem.points = target.topRows(2);
  problem.samples = samples;
  return problem;
}

}  // namespace

TEST(SamplersAgainstAnAnalyticDenoiser, EverySamplerReturnsTheOneDataPoint) {
  const MatrixRowF target = data_point();
  struct Case {
    SamplerKind kind;
    int steps;
    VarianceType variance;
    double eta;
  };
  for (const Case& c : {Case{SamplerKind::kDDPM, 250, VarianceType::kLearnedRange, 0.0},
                        Case{SamplerKind::kDDPM, 50, VarianceType::kFixedSmall, 0.0},
                        Case{SamplerKind::kDDPM, 50, VarianceType::kFixedLarge, 0.0},
                        Case{SamplerKind::kDDIM, 20, VarianceType::kLearnedRange, 0.0},
                        Case{SamplerKind::kDDIM, 20, VarianceType::kLearnedRange, 1.0},
                        Case{SamplerKind::kDPMSolverPP2M, 10, VarianceType::kLearnedRange, 0.0}}) {
    SamplerOptions o;
    o.kind = c.kind;
    o.steps = c.steps;
    o.variance = c.variance;
    o.eta = c.eta;
    SCOPED_TRACE(std::string(sampler_name(c.kind)) + "-" + std::to_string(c.steps) + " eta " + std::to_string(c.eta));
    const auto out = sample(one_point_denoiser(target, 2 * kChannels), one_point_problem(target, 2 * kChannels, 3), o,
                            seeded_noise(11, kChannels, kPoints));
    ASSERT_EQ(out.size(), 3u);
    // Float rounding only: x0 = x / sqrt(ab) - sqrt(1/ab - 1) eps magnifies it by up to ~160 at large t.
    for (const auto& x : out) EXPECT_LT(max_abs_difference(x, target), 2e-4);
  }
}

TEST(SamplersAgainstAnAnalyticDenoiser, AWrongDenoiserDoesNotReturnThePoint) {
  // The same run with the denoiser of another point lands on that point: the check above can fail.
  const MatrixRowF target = data_point();
  MatrixRowF other = target;
  other.bottomRows(kChannels - 2).array() += 0.25f;
  SamplerOptions o;
  o.kind = SamplerKind::kDDIM;
  o.steps = 20;
  const auto out = sample(one_point_denoiser(other, 2 * kChannels), one_point_problem(target, 2 * kChannels, 1), o,
                          seeded_noise(11, kChannels, kPoints));
  EXPECT_GT(max_abs_difference(out[0], target), 0.2);
  EXPECT_LT(max_abs_difference(out[0], other), 2e-4);
}

TEST(Schedules, FixedVariancesAndPosteriorCoefficientsMatchTheirFormulas) {
  for (const char* spacing : {"1000", "250", "ddim20"}) {
    SCOPED_TRACE(spacing);
    const Schedule s = Schedule::respaced(make_betas(BetaSchedule::kLinear, 1000), spacing);
    ASSERT_GT(s.size(), 1);
    for (int i = 0; i < s.size(); ++i) {
      const auto u = static_cast<std::size_t>(i);
      const double ab = s.alphas_cumprod[u], ab_prev = i == 0 ? 1.0 : s.alphas_cumprod[u - 1];
      const double beta = s.betas[u];
      EXPECT_NEAR(s.alphas_cumprod_prev[u], ab_prev, 1e-15);
      // Posterior q(x_{t-1} | x_t, x_0): variance beta (1 - ab_prev) / (1 - ab), mean coef1 x_0 + coef2 x_t.
      EXPECT_NEAR(s.posterior_variance[u], beta * (1.0 - ab_prev) / (1.0 - ab), 1e-15);
      EXPECT_NEAR(s.posterior_mean_coef1[u], beta * std::sqrt(ab_prev) / (1.0 - ab), 1e-12);
      EXPECT_NEAR(s.posterior_mean_coef2[u], (1.0 - ab_prev) * std::sqrt(1.0 - beta) / (1.0 - ab), 1e-12);
      // Clipped log variance and the "fixed large" choice: step 0 borrows step 1's posterior variance
      // (the posterior variance there is 0); fixed large is beta elsewhere.
      const double clipped = i == 0 ? s.posterior_variance[1] : s.posterior_variance[u];
      EXPECT_NEAR(s.posterior_log_variance_clipped[u], std::log(clipped), 1e-12);
      EXPECT_NEAR(s.fixed_large_log_variance[u], std::log(i == 0 ? s.posterior_variance[1] : beta), 1e-12);
    }
  }
}
