// The samplers step by step against Gaussian data, whose optimal denoiser is known in closed form (issue #42).
// Every element of x0 is N(mu, s^2) (mu = 0.3, s = 0.5). With x_t = sqrt(ab) x0 + sqrt(1 - ab) eps,
// x_t ~ N(sqrt(ab) mu, ab s^2 + 1 - ab) and the optimal noise prediction is the linear regression
//   E[eps | x_t] = sqrt(1 - ab) (x_t - sqrt(ab) mu) / (ab s^2 + 1 - ab).
// The samplers get exactly this denoiser (and, for the learned-range variance, a fixed v pattern in [-1, 1]). The
// denoiser records every x_t it is called with, so each step the library took, x_t -> x_{t-1}, is checked against
// an update written here from the textbook formulas in double (ᾱ computed here from the linear betas, the eps the
// library was given, the noise tensors we supplied), not with the library's Schedule or sampler code:
//   x0 = (x - sqrt(1 - ab) eps) / sqrt(ab) throughout;
//   DDIM (Song et al.):  x_{t-1} = sqrt(ab') x0 + sqrt(1 - ab' - sigma^2) eps + sigma z,
//                        sigma = eta sqrt((1 - ab') / (1 - ab)) sqrt(1 - ab / ab');
//   DDPM (Ho et al., IDDPM variances): beta = 1 - ab / ab', mean = beta sqrt(ab') / (1 - ab) x0
//                        + (1 - ab') sqrt(1 - beta) / (1 - ab) x, variance beta (1 - ab') / (1 - ab) (fixed small),
//                        beta (fixed large) or exp(f log beta + (1 - f) log small), f = (v + 1) / 2; no noise at the
//                        last step;
//   DPM-Solver++ (Lu et al. 2022, multistep, data prediction): lambda = log(sqrt(ab) / sqrt(1 - ab)),
//                        h = lambda_t - lambda_s, x_t = sigma_t / sigma_s x_s - alpha_t (e^{-h} - 1) D with D = x0
//                        (first order) or D = (1 + 1/(2r)) x0 - 1/(2r) x0_prev, r = h_prev / h (second order).
// ab' is the next grid point's ᾱ (1 after the last). Tolerances: the library updates in float, so a step is
// checked to kStepTolerance absolute on O(1) values; the DDIM endpoint to kEndpointTolerance relative.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <track2act/diffusion/samplers.hpp>
#include <track2act/diffusion/schedule.hpp>

namespace t2a_test_sampler_gaussian {

using t2a::MatrixRowF;
using t2a::diffusion::NoiseTensors;
using t2a::diffusion::SampleProblem;
using t2a::diffusion::SamplerKind;
using t2a::diffusion::SamplerOptions;
using t2a::diffusion::VarianceType;

constexpr int kGaussC = 6;  // channels 0 and 1 are pinned to the query points; 2..5 carry the checked values
constexpr int kGaussP = 5;
constexpr int kGaussS = 2;  // two samples per call, each with its own noise
constexpr double kMu = 0.3, kSd = 0.5;
// One float update of O(1) values: the largest error seen is 2e-7 .. 5e-7 (1.8e-6 for DPM-Solver++ on the uneven
// "7,3" grid, whose 1/(2r) weights are large); x0 = x / sqrt(ab) - ... magnifies the float rounding by up to ~160
// at t = 999, and the next step scales it back by sqrt(ab').
constexpr double kStepTolerance = 1e-5;
constexpr double kEndpointTolerance = 1e-4;  // relative, the whole DDIM run against its closed form

constexpr std::size_t kCP = static_cast<std::size_t>(kGaussC) * kGaussP;

// ᾱ(t) of the linear schedule of 1000 training steps (betas 1e-4 .. 0.02), computed here in double.
double alpha_bar(int t) {
  static const std::vector<double> table = [] {
    std::vector<double> ab(1000);
    double prod = 1.0;
    for (int i = 0; i < 1000; ++i) {
      prod *= 1.0 - (1e-4 + i * (0.02 - 1e-4) / 999.0);
      ab[static_cast<std::size_t>(i)] = prod;
    }
    return ab;
  }();
  return table.at(static_cast<std::size_t>(t));
}

// The optimal eps prediction for Gaussian data (see the top).
double optimal_eps(double x, double ab) {
  return std::sqrt(1.0 - ab) * (x - std::sqrt(ab) * kMu) / (ab * kSd * kSd + 1.0 - ab);
}

// The learned-range variance channels: a fixed pattern in [-1, 1] that does not depend on x or t.
double v_pattern(std::size_t j) { return std::sin(1.3 * static_cast<double>(j) + 0.4); }

double query_point(int row, int p) { return row == 0 ? -0.8 + 0.35 * p : 0.6 - 0.25 * p; }

const char* variance_name(VarianceType v) {
  return v == VarianceType::kFixedSmall   ? "fixed small"
         : v == VarianceType::kFixedLarge ? "fixed large"
                                          : "learned range";
}

bool pinned(std::size_t j) { return j < 2 * static_cast<std::size_t>(kGaussP); }

// One model call as the sampler made it: the original timestep, x (S, C, P) and what the denoiser returned.
struct Call {
  int t = 0;
  std::vector<float> x, out;
};

struct SamplerRun {
  std::vector<Call> calls;
  std::vector<MatrixRowF> result;
  NoiseTensors noise;
  int out_channels = kGaussC;
};

NoiseTensors make_noise(std::uint64_t seed, int steps) {
  const auto gen = t2a::diffusion::seeded_noise(seed, kGaussC, kGaussP);
  NoiseTensors nt;
  for (int s = 0; s < kGaussS; ++s) {
    nt.initial.emplace_back(kCP);
    gen(s, -1, nt.initial.back().data());
    nt.steps.emplace_back();
    for (int k = 0; k < steps; ++k) {
      nt.steps.back().emplace_back(kCP);
      gen(s, k, nt.steps.back().back().data());
    }
  }
  return nt;
}

SamplerRun run_sampler(const SamplerOptions& options, int out_channels, const NoiseTensors& noise) {
  SamplerRun run;
  run.noise = noise;
  run.out_channels = out_channels;
  auto calls = std::make_shared<std::vector<Call>>();
  const t2a::diffusion::ModelFn model = [calls, out_channels](float t, int samples, int points, const float* x,
                                                              float* out) {
    EXPECT_EQ(samples, kGaussS);
    EXPECT_EQ(points, kGaussP);
    Call c;
    c.t = static_cast<int>(t);
    EXPECT_EQ(static_cast<float>(c.t), t);
    const double ab = alpha_bar(c.t);
    const std::size_t ocp = static_cast<std::size_t>(out_channels) * kGaussP;
    c.x.assign(x, x + kGaussS * kCP);
    for (int s = 0; s < samples; ++s) {
      float* os = out + static_cast<std::size_t>(s) * ocp;
      for (std::size_t j = 0; j < kCP; ++j) {
        os[j] = static_cast<float>(optimal_eps(x[static_cast<std::size_t>(s) * kCP + j], ab));
      }
      for (std::size_t j = kCP; j < ocp; ++j) os[j] = static_cast<float>(v_pattern(j - kCP));
    }
    c.out.assign(out, out + kGaussS * ocp);
    calls->push_back(std::move(c));
  };
  SampleProblem problem;
  problem.channels = kGaussC;
  problem.out_channels = out_channels;
  problem.samples = kGaussS;
  problem.points.resize(2, kGaussP);
  for (int r = 0; r < 2; ++r)
    for (int p = 0; p < kGaussP; ++p) problem.points(r, p) = static_cast<float>(query_point(r, p));
  run.result = t2a::diffusion::sample(model, problem, options, t2a::diffusion::tensor_noise(noise, kGaussC, kGaussP));
  run.calls = *calls;
  return run;
}

// What the library left after step k of sample s: the x of the next model call, or the result after the last.
std::vector<double> library_after(const SamplerRun& run, std::size_t k, int s) {
  std::vector<double> x(kCP);
  if (k + 1 < run.calls.size()) {
    const float* src = run.calls[k + 1].x.data() + static_cast<std::size_t>(s) * kCP;
    std::copy(src, src + kCP, x.begin());
  } else {
    const MatrixRowF& m = run.result[static_cast<std::size_t>(s)];
    std::copy(m.data(), m.data() + kCP, x.begin());
  }
  return x;
}

// The state a reference step needs: x_t, the library's eps (and v) at it, the step noise, ᾱ now and next.
struct StepInput {
  std::vector<double> x, eps, v, z;
  double ab = 0, ab_next = 1;
  bool last = false;
};

StepInput step_input(const SamplerRun& run, std::size_t k, int s) {
  StepInput in;
  const Call& c = run.calls[k];
  const auto su = static_cast<std::size_t>(s);
  const std::size_t ocp = static_cast<std::size_t>(run.out_channels) * kGaussP;
  in.x.assign(c.x.begin() + static_cast<std::ptrdiff_t>(su * kCP),
              c.x.begin() + static_cast<std::ptrdiff_t>((su + 1) * kCP));
  in.eps.assign(c.out.begin() + static_cast<std::ptrdiff_t>(su * ocp),
                c.out.begin() + static_cast<std::ptrdiff_t>(su * ocp + kCP));
  in.v.assign(kCP, 0.0);
  if (ocp == 2 * kCP) {
    in.v.assign(c.out.begin() + static_cast<std::ptrdiff_t>(su * ocp + kCP),
                c.out.begin() + static_cast<std::ptrdiff_t>((su + 1) * ocp));
  }
  const auto& z = run.noise.steps[su][k];
  in.z.assign(z.begin(), z.end());
  in.ab = alpha_bar(c.t);
  in.last = k + 1 == run.calls.size();
  in.ab_next = in.last ? 1.0 : alpha_bar(run.calls[k + 1].t);
  return in;
}

std::vector<double> x0_of(const StepInput& in) {
  std::vector<double> x0(kCP);
  for (std::size_t j = 0; j < kCP; ++j) x0[j] = (in.x[j] - std::sqrt(1.0 - in.ab) * in.eps[j]) / std::sqrt(in.ab);
  return x0;
}

std::vector<double> ddim_step(const StepInput& in, double eta) {
  const double ab = in.ab, abn = in.ab_next;
  const double sigma = eta * std::sqrt((1.0 - abn) / (1.0 - ab)) * std::sqrt(1.0 - ab / abn);
  const std::vector<double> x0 = x0_of(in);
  std::vector<double> out(kCP);
  for (std::size_t j = 0; j < kCP; ++j) {
    out[j] =
        std::sqrt(abn) * x0[j] + std::sqrt(1.0 - abn - sigma * sigma) * in.eps[j] + (in.last ? 0.0 : sigma * in.z[j]);
  }
  return out;
}

std::vector<double> ddpm_step(const StepInput& in, VarianceType variance) {
  const double ab = in.ab, abn = in.ab_next, beta = 1.0 - ab / abn;
  const double coef1 = beta * std::sqrt(abn) / (1.0 - ab), coef2 = (1.0 - abn) * std::sqrt(1.0 - beta) / (1.0 - ab);
  const double small = beta * (1.0 - abn) / (1.0 - ab);
  const std::vector<double> x0 = x0_of(in);
  std::vector<double> out(kCP);
  for (std::size_t j = 0; j < kCP; ++j) {
    const double mean = coef1 * x0[j] + coef2 * in.x[j];
    double var = 0.0;
    if (!in.last) {
      switch (variance) {
        case VarianceType::kFixedSmall: var = small; break;
        case VarianceType::kFixedLarge: var = beta; break;
        case VarianceType::kLearnedRange: {
          const double f = (in.v[j] + 1.0) / 2.0;
          var = std::exp(f * std::log(beta) + (1.0 - f) * std::log(small));
          break;
        }
      }
    }
    out[j] = mean + std::sqrt(var) * in.z[j];
  }
  return out;
}

// DPM-Solver++ from s = the current grid point to t = the next; d is D (x0 for first order).
std::vector<double> dpmpp_step(const StepInput& in, const std::vector<double>& d) {
  const double lam_s = std::log(std::sqrt(in.ab) / std::sqrt(1.0 - in.ab));
  const double lam_t = std::log(std::sqrt(in.ab_next) / std::sqrt(1.0 - in.ab_next));
  const double h = lam_t - lam_s;
  const double alpha_t = std::sqrt(in.ab_next), sigma_t = std::sqrt(1.0 - in.ab_next), sigma_s = std::sqrt(1.0 - in.ab);
  std::vector<double> out(kCP);
  for (std::size_t j = 0; j < kCP; ++j) out[j] = sigma_t / sigma_s * in.x[j] - alpha_t * (std::exp(-h) - 1.0) * d[j];
  return out;
}

double lambda_of(double ab) { return std::log(std::sqrt(ab) / std::sqrt(1.0 - ab)); }

// Checks one step of sample s: the pinned channels hold the query points exactly, the free ones the reference.
// Returns the largest error on the free channels.
double check_step(const SamplerRun& run, std::size_t k, int s, const std::vector<double>& reference) {
  const std::vector<double> got = library_after(run, k, s);
  double worst = 0.0;
  for (std::size_t j = 0; j < kCP; ++j) {
    if (pinned(j)) {
      const int row = static_cast<int>(j / kGaussP), p = static_cast<int>(j % kGaussP);
      EXPECT_EQ(got[j], static_cast<double>(static_cast<float>(query_point(row, p)))) << "step " << k << " j " << j;
      continue;
    }
    worst = std::max(worst, std::abs(got[j] - reference[j]));
    EXPECT_NEAR(got[j], reference[j], kStepTolerance) << "step " << k << " sample " << s << " element " << j;
  }
  return worst;
}

// The grid and the start: the model sees the original timesteps of the respaced grid in descending order, and
// its first x is the initial noise with channels 0 and 1 replaced by the query points.
void check_grid_and_start(const SamplerRun& run, const SamplerOptions& o) {
  std::vector<int> grid = t2a::diffusion::space_timesteps(o.train_steps, o.effective_spacing());
  std::reverse(grid.begin(), grid.end());
  ASSERT_EQ(run.calls.size(), grid.size());
  for (std::size_t k = 0; k < grid.size(); ++k) EXPECT_EQ(run.calls[k].t, grid[k]) << "call " << k;
  for (int s = 0; s < kGaussS; ++s) {
    for (std::size_t j = 0; j < kCP; ++j) {
      const float got = run.calls[0].x[static_cast<std::size_t>(s) * kCP + j];
      if (pinned(j)) {
        EXPECT_EQ(got, static_cast<float>(query_point(static_cast<int>(j / kGaussP), static_cast<int>(j % kGaussP))));
      } else {
        EXPECT_EQ(got, run.noise.initial[static_cast<std::size_t>(s)][j]);
      }
    }
  }
}

// DDIM with eta = 0, for Gaussian data, in closed form: with z = (x - sqrt(ab) mu) / sd(ab), sd(a)² = a s² + 1 - a,
// one step maps z to rho z with rho = (sqrt(ab ab') s² + sqrt((1 - ab)(1 - ab'))) / (sd(ab) sd(ab')) (put the optimal
// eps into the update), and sd(1) = s; so the endpoint is mu + s z_T prod(rho). The exact probability-flow ODE
// keeps z (the map is mu + s z_T); rho < 1 (Cauchy-Schwarz) is DDIM's discretisation error, which vanishes as the
// grid gets finer.
double ddim_endpoint_factor(const std::vector<int>& descending_grid) {
  const auto sd = [](double a) { return std::sqrt(a * kSd * kSd + 1.0 - a); };
  double prod = 1.0;
  for (std::size_t k = 0; k < descending_grid.size(); ++k) {
    const double ab = alpha_bar(descending_grid[k]);
    const double abn = k + 1 < descending_grid.size() ? alpha_bar(descending_grid[k + 1]) : 1.0;
    prod *= (std::sqrt(ab * abn) * kSd * kSd + std::sqrt((1.0 - ab) * (1.0 - abn))) / (sd(ab) * sd(abn));
  }
  return prod;
}

std::vector<int> grid_of(const SamplerRun& run) {
  std::vector<int> g;
  for (const Call& c : run.calls) g.push_back(c.t);
  return g;
}

// ---- the tests ---------------------------------------------------------------------------------------------------

TEST(SamplersOnGaussianData, TheDenoiserIsTheConditionalMeanOfTheNoise) {
  // E[eps | x_t] for jointly Gaussian (eps, x_t) is Cov(eps, x_t) / Var(x_t) (x_t - E x_t); check the closed form
  // against a Monte Carlo regression, and that it is consistent with the posterior mean of x0.
  const auto gen = t2a::diffusion::seeded_noise(5, 1, 200000);
  std::vector<float> a(200000), b(200000);
  gen(0, 0, a.data());
  gen(0, 1, b.data());
  for (int t : {10, 300, 700, 990}) {
    SCOPED_TRACE(t);
    const double ab = alpha_bar(t);
    double sxe = 0, sxx = 0, sx = 0, se = 0;
    const double n = static_cast<double>(a.size());
    for (std::size_t i = 0; i < a.size(); ++i) {
      const double x0 = kMu + kSd * a[i], eps = b[i], xt = std::sqrt(ab) * x0 + std::sqrt(1.0 - ab) * eps;
      sx += xt;
      se += eps;
      sxe += xt * eps;
      sxx += xt * xt;
    }
    const double slope = (sxe / n - sx / n * se / n) / (sxx / n - sx / n * sx / n);
    const double closed_slope = optimal_eps(1.0, ab) - optimal_eps(0.0, ab);
    EXPECT_NEAR(slope, closed_slope, 0.01);
    EXPECT_NEAR(optimal_eps(std::sqrt(ab) * kMu, ab), 0.0, 1e-15);  // zero at the mean of x_t
    // x0hat = (x - sqrt(1-ab) eps) / sqrt(ab) is the Gaussian posterior mean mu + sqrt(ab) s² (x - sqrt(ab) mu) / var.
    const double x = 0.7, var = ab * kSd * kSd + 1.0 - ab;
    EXPECT_NEAR((x - std::sqrt(1.0 - ab) * optimal_eps(x, ab)) / std::sqrt(ab),
                kMu + std::sqrt(ab) * kSd * kSd * (x - std::sqrt(ab) * kMu) / var, 1e-12);
  }
}

TEST(SamplersOnGaussianData, DdimEta0StepByStepAndItsClosedFormEndpoint) {
  for (const char* spacing : {"10", "ddim25", "7,3"}) {
    SCOPED_TRACE(spacing);
    SamplerOptions o;
    o.kind = SamplerKind::kDDIM;
    o.spacing = spacing;
    o.eta = 0.0;
    const int n = o.schedule().size();
    const SamplerRun run = run_sampler(o, kGaussC, make_noise(21, n));
    check_grid_and_start(run, o);
    double worst = 0.0;
    for (std::size_t k = 0; k < run.calls.size(); ++k)
      for (int s = 0; s < kGaussS; ++s)
        worst = std::max(worst, check_step(run, k, s, ddim_step(step_input(run, k, s), 0.0)));
    std::printf("[ gaussian ] ddim eta 0 \"%s\": max step error %.3g\n", spacing, worst);

    // Deterministic: other step noise, the same result bit for bit.
    NoiseTensors other = make_noise(99, n);
    other.initial = run.noise.initial;
    const SamplerRun again = run_sampler(o, kGaussC, other);
    for (int s = 0; s < kGaussS; ++s)
      EXPECT_EQ(again.result[static_cast<std::size_t>(s)], run.result[static_cast<std::size_t>(s)]);

    // The endpoint: the closed form from the initial noise alone (no library state in between).
    const std::vector<int> grid = grid_of(run);
    const double factor = ddim_endpoint_factor(grid);
    EXPECT_LT(factor, 1.0);
    const double ab_T = alpha_bar(grid.front());
    const double sd_T = std::sqrt(ab_T * kSd * kSd + 1.0 - ab_T);
    double worst_rel = 0.0;
    for (int s = 0; s < kGaussS; ++s) {
      // The same in double, step by step with the exact denoiser, confirms the closed form's algebra.
      std::vector<double> chain(run.noise.initial[static_cast<std::size_t>(s)].begin(),
                                run.noise.initial[static_cast<std::size_t>(s)].end());
      for (std::size_t k = 0; k < grid.size(); ++k) {
        StepInput in;
        in.x = chain;
        in.ab = alpha_bar(grid[k]);
        in.last = k + 1 == grid.size();
        in.ab_next = in.last ? 1.0 : alpha_bar(grid[k + 1]);
        in.eps.resize(kCP);
        in.z.assign(kCP, 0.0);  // eta = 0 draws none
        for (std::size_t j = 0; j < kCP; ++j) in.eps[j] = optimal_eps(chain[j], in.ab);
        chain = ddim_step(in, 0.0);
      }
      for (std::size_t j = 0; j < kCP; ++j) {
        if (pinned(j)) continue;
        const double z_T = (run.noise.initial[static_cast<std::size_t>(s)][j] - std::sqrt(ab_T) * kMu) / sd_T;
        const double closed = kMu + kSd * z_T * factor;
        EXPECT_NEAR(chain[j], closed, 1e-12);
        const double got = run.result[static_cast<std::size_t>(s)].data()[j];
        const double rel = std::abs(got - closed) / std::max(1.0, std::abs(closed));
        worst_rel = std::max(worst_rel, rel);
        EXPECT_LT(rel, kEndpointTolerance) << "sample " << s << " element " << j;
      }
    }
    std::printf("[ gaussian ] ddim eta 0 \"%s\": endpoint factor %.6f, max relative error %.3g\n", spacing, factor,
                worst_rel);
  }
}

TEST(SamplersOnGaussianData, DdimEta0ApproachesTheExactProbabilityFlowMap) {
  // The exact flow maps the initial noise to mu + s z_T; DDIM lands on mu + s z_T prod(rho), and 1 - prod(rho)
  // falls as 1 / N (first order): N (1 - prod(rho)) is 2.8 .. 3.0 for N = 10 .. 1000 on this schedule.
  for (int steps : {10, 50, 250, 1000}) {
    SCOPED_TRACE(steps);
    SamplerOptions o;
    o.kind = SamplerKind::kDDIM;
    o.steps = steps;
    const SamplerRun run = run_sampler(o, kGaussC, make_noise(3, steps));
    const int t_T = run.calls.front().t;
    const double ab_T = alpha_bar(t_T), sd_T = std::sqrt(ab_T * kSd * kSd + 1.0 - ab_T);
    double worst_gap = 0.0;  // |DDIM - flow| / |flow - mu|, over the elements with |z_T| >= 0.1
    for (int s = 0; s < kGaussS; ++s) {
      for (std::size_t j = 0; j < kCP; ++j) {
        const double z_T = (run.noise.initial[static_cast<std::size_t>(s)][j] - std::sqrt(ab_T) * kMu) / sd_T;
        if (pinned(j) || std::abs(z_T) < 0.1) continue;
        const double flow = kMu + kSd * z_T;
        const double got = run.result[static_cast<std::size_t>(s)].data()[j];
        worst_gap = std::max(worst_gap, std::abs(got - flow) / (kSd * std::abs(z_T)));
      }
    }
    std::printf("[ gaussian ] ddim-%d against the exact flow: relative gap %.3g (1 - factor %.6f)\n", steps, worst_gap,
                1.0 - ddim_endpoint_factor(grid_of(run)));
    EXPECT_GT(worst_gap * steps, 2.5);
    EXPECT_LT(worst_gap * steps, 3.5);
  }
}

TEST(SamplersOnGaussianData, DdimEta1StepByStepWithSuppliedNoise) {
  for (const char* spacing : {"10", "ddim25"}) {
    SCOPED_TRACE(spacing);
    SamplerOptions o;
    o.kind = SamplerKind::kDDIM;
    o.spacing = spacing;
    o.eta = 1.0;
    const int n = o.schedule().size();
    const SamplerRun run = run_sampler(o, kGaussC, make_noise(22, n));
    check_grid_and_start(run, o);
    double worst = 0.0, noise_effect = 0.0;
    for (std::size_t k = 0; k < run.calls.size(); ++k) {
      for (int s = 0; s < kGaussS; ++s) {
        const StepInput in = step_input(run, k, s);
        const std::vector<double> ref = ddim_step(in, 1.0), deterministic = ddim_step(in, 0.0);
        worst = std::max(worst, check_step(run, k, s, ref));
        if (!in.last) {
          for (std::size_t j = 0; j < kCP; ++j)
            if (!pinned(j)) noise_effect = std::max(noise_effect, std::abs(ref[j] - deterministic[j]));
        }
      }
    }
    EXPECT_GT(noise_effect, 100 * kStepTolerance);  // eta = 1 is distinguishable from eta = 0 at this tolerance
    std::printf("[ gaussian ] ddim eta 1 \"%s\": max step error %.3g\n", spacing, worst);
  }
}

TEST(SamplersOnGaussianData, DdpmStepByStepForEachVariance) {
  const VarianceType all_variances[3] = {VarianceType::kFixedSmall, VarianceType::kFixedLarge,
                                         VarianceType::kLearnedRange};
  for (VarianceType variance : all_variances) {
    for (const char* spacing : {"10", "ddim25"}) {
      SCOPED_TRACE(std::string(spacing) + " " + variance_name(variance));
      SamplerOptions o;
      o.kind = SamplerKind::kDDPM;
      o.spacing = spacing;
      o.variance = variance;
      // 2C outputs in every case: the fixed variances must ignore the v channels.
      const SamplerRun run = run_sampler(o, 2 * kGaussC, make_noise(23, o.schedule().size()));
      check_grid_and_start(run, o);
      double worst = 0.0, apart[3] = {0.0, 0.0, 0.0};
      for (std::size_t k = 0; k < run.calls.size(); ++k) {
        for (int s = 0; s < kGaussS; ++s) {
          const StepInput in = step_input(run, k, s);
          worst = std::max(worst, check_step(run, k, s, ddpm_step(in, variance)));
          // The three variances differ by more than the tolerance before the last step.
          if (in.last) continue;
          const std::vector<double> mine = ddpm_step(in, variance);
          for (std::size_t o2 = 0; o2 < 3; ++o2) {
            const std::vector<double> theirs = ddpm_step(in, all_variances[o2]);
            for (std::size_t j = 0; j < kCP; ++j)
              if (!pinned(j)) apart[o2] = std::max(apart[o2], std::abs(mine[j] - theirs[j]));
          }
        }
      }
      for (std::size_t o2 = 0; o2 < 3; ++o2) {
        if (all_variances[o2] == variance) continue;
        EXPECT_GT(apart[o2], 100 * kStepTolerance) << "against " << variance_name(all_variances[o2]);
      }
      std::printf("[ gaussian ] ddpm \"%s\" %s: max step error %.3g\n", spacing, variance_name(variance), worst);
      // No noise at the last step: the result is the posterior mean at ab' = 1, i.e. the last x0 estimate, and does
      // not change with the last step's noise tensor (which must still be supplied).
      for (int s = 0; s < kGaussS; ++s) {
        const std::vector<double> x0 = x0_of(step_input(run, run.calls.size() - 1, s));
        for (std::size_t j = 0; j < kCP; ++j) {
          if (pinned(j)) continue;
          EXPECT_NEAR(run.result[static_cast<std::size_t>(s)].data()[j], x0[j], kStepTolerance);
        }
      }
      NoiseTensors other = run.noise;
      for (auto& per_sample : other.steps)
        for (float& z : per_sample.back()) z = -3.0f * z + 1.0f;
      const SamplerRun again = run_sampler(o, 2 * kGaussC, other);
      for (int s = 0; s < kGaussS; ++s)
        EXPECT_EQ(again.result[static_cast<std::size_t>(s)], run.result[static_cast<std::size_t>(s)]);
    }
  }
}

// DPM-Solver++(2M): first order at the first step and, with lower_order_final and fewer than 15 steps, at the
// last update (to the grid's last point); second order in between; then the last model call returns x0.
void check_dpmpp(const char* spacing, bool lower_order_final) {
  SCOPED_TRACE(std::string(spacing) + (lower_order_final ? " lower_order_final" : " second order to the end"));
  SamplerOptions o;
  o.kind = SamplerKind::kDPMSolverPP2M;
  o.spacing = spacing;
  o.lower_order_final = lower_order_final;
  const int n = o.schedule().size();
  const SamplerRun run = run_sampler(o, kGaussC, make_noise(24, n));
  check_grid_and_start(run, o);
  const std::size_t calls = run.calls.size();
  double worst = 0.0, order_effect = 0.0;
  int first_order_steps = 0, second_order_steps = 0;
  for (int s = 0; s < kGaussS; ++s) {
    std::vector<double> x0_prev;
    double h_prev = 0.0;
    for (std::size_t k = 0; k < calls; ++k) {
      const StepInput in = step_input(run, k, s);
      const std::vector<double> x0 = x0_of(in);
      if (in.last) {
        worst = std::max(worst, check_step(run, k, s, x0));
        continue;
      }
      const double h = lambda_of(in.ab_next) - lambda_of(in.ab);
      EXPECT_GT(h, 0.0);
      const bool final_update = k + 2 == calls;
      const bool second = k > 0 && !(final_update && lower_order_final && n < 15);
      const std::vector<double> first_ref = dpmpp_step(in, x0);
      std::vector<double> ref = first_ref;
      if (second) {
        const double r = h_prev / h;
        std::vector<double> d(kCP);
        for (std::size_t j = 0; j < kCP; ++j) d[j] = (1.0 + 1.0 / (2.0 * r)) * x0[j] - 1.0 / (2.0 * r) * x0_prev[j];
        ref = dpmpp_step(in, d);
        for (std::size_t j = 0; j < kCP; ++j)
          if (!pinned(j)) order_effect = std::max(order_effect, std::abs(ref[j] - first_ref[j]));
      }
      if (s == 0) ++(second ? second_order_steps : first_order_steps);
      worst = std::max(worst, check_step(run, k, s, ref));
      x0_prev = x0;
      h_prev = h;
    }
  }
  EXPECT_EQ(first_order_steps + second_order_steps, n - 1);
  EXPECT_EQ(first_order_steps, lower_order_final && n < 15 ? 2 : 1);
  EXPECT_GT(order_effect, 100 * kStepTolerance);  // second order is distinguishable from first at this tolerance
  std::printf(
      "[ gaussian ] dpmpp \"%s\" lower_order_final %d: %d first-, %d second-order updates, max step error %.3g\n",
      spacing, lower_order_final ? 1 : 0, first_order_steps, second_order_steps, worst);

  // It draws no noise: other step noise, the same result bit for bit.
  NoiseTensors other = make_noise(77, n);
  other.initial = run.noise.initial;
  const SamplerRun again = run_sampler(o, kGaussC, other);
  for (int s = 0; s < kGaussS; ++s)
    EXPECT_EQ(again.result[static_cast<std::size_t>(s)], run.result[static_cast<std::size_t>(s)]);
}

TEST(SamplersOnGaussianData, DpmSolverPP2MStepByStep) {
  check_dpmpp("10", true);
  check_dpmpp("10", false);
  check_dpmpp("7,3", true);  // uneven steps in log-SNR: r far from 1
  check_dpmpp("14", true);   // the last grid size with the first-order final update
  check_dpmpp("15", true);   // the first without
  check_dpmpp("ddim25", true);
}

}  // namespace t2a_test_sampler_gaussian
