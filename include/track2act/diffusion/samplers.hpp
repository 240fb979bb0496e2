// Point-conditioned samplers of the track diffusion (docs/design.md §3).
//
// - Ancestral (DDPM) sampler of the reference: eps prediction; learned-range variance
//   log σ² = f log β_t + (1 - f) log σ̃²_t(clipped), f = (v + 1) / 2 (or fixed small / fixed large); x0 from eps,
//   optional clipping of x0 to [-1, 1] (off by default); posterior mean; no noise at the last step.
// - DDIM (eta): x_{t-1} = √ᾱ_prev x0 + √(1 - ᾱ_prev - σ²) eps + σ z, σ = eta √((1-ᾱ_prev)/(1-ᾱ)) √(1 - ᾱ/ᾱ_prev).
// - DPM-Solver++(2M) on the respaced grid: data prediction, λ = log(√ᾱ / √(1-ᾱ)), second-order multistep
//   update, first order at the first step and, below 15 steps, at the last update (lower_order_final); the last
//   model call is at original timestep 0 (ᾱ = 1 - β_0) and its update goes to ᾱ = 1, which is the x0 prediction.
//   It draws no noise (per-step noise is accepted and ignored).
// Point conditioning: channels 0 and 1 (the query points' x and y) are set to the normalised query points before
// the loop and after every step, and the noise of those channels is zero.
// Arithmetic mirrors the reference: schedule values are double, cast to float where they meet the sample, and the
// sample is updated in float. Randomness: the initial tensor and one tensor per step in sampling order (also at
// the last step, where the ancestral sampler does not use it), from a NoiseFn: caller-supplied tensors or the
// counter-based seeded generator (each value depends only on seed, sample, tensor and element: the same seed
// gives the same result on any thread count).
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/random.hpp>
#include <track2act/core/types.hpp>
#include <track2act/diffusion/schedule.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace t2a::diffusion {

enum class SamplerKind { kDDPM, kDDIM, kDPMSolverPP2M };
enum class VarianceType { kLearnedRange, kFixedSmall, kFixedLarge };

inline const char* sampler_name(SamplerKind k) {
  switch (k) {
    case SamplerKind::kDDPM: return "ddpm";
    case SamplerKind::kDDIM: return "ddim";
    case SamplerKind::kDPMSolverPP2M: return "dpmpp";
  }
  return "?";
}

inline SamplerKind parse_sampler(const std::string& s) {
  if (s == "ddpm") return SamplerKind::kDDPM;
  if (s == "ddim") return SamplerKind::kDDIM;
  if (s == "dpmpp" || s == "dpm++" || s == "dpmpp2m") return SamplerKind::kDPMSolverPP2M;
  throw InvalidArgument("unknown sampler '" + s + "' (expected ddpm, ddim or dpmpp)");
}

struct SamplerOptions {
  SamplerKind kind = SamplerKind::kDDPM;
  int steps = 250;      // respaced steps, used when `spacing` is empty (spacing = "<steps>")
  std::string spacing;  // IDDPM spacing string ("250", "10,20,30", "ddim50"); overrides steps
  VarianceType variance = VarianceType::kLearnedRange;  // DDPM only
  bool clip_x0 = false;
  double eta = 0.0;  // DDIM only
  // DPM-Solver++ only: with fewer than 15 steps the last update (to ᾱ_0) is first order. It is by far the
  // longest step in log-SNR, where extrapolating from the previous x0 is least accurate; DPM-Solver's and
  // diffusers' multistep samplers do the same. false: second order to the end (the behaviour before 2026-12-18).
  bool lower_order_final = true;
  int train_steps = 1000;
  BetaSchedule beta_schedule = BetaSchedule::kLinear;

  std::string effective_spacing() const { return spacing.empty() ? std::to_string(steps) : spacing; }
  Schedule schedule() const { return Schedule::respaced(make_betas(beta_schedule, train_steps), effective_spacing()); }
};

// model(t, S, P, x (S, C, P), out (S, OC, P)): the network at original timestep t for S samples at once.
// OC = 2C with learned variance (eps, then v), or C.
using ModelFn = std::function<void(float t, int samples, int points, const float* x, float* out)>;
// noise(sample, index, out): fills C*P standard-normal values; index -1 is the initial tensor, 0..N-1 the steps
// in sampling order.
using NoiseFn = std::function<void(int sample, int index, float* out)>;
// progress(steps done, total steps) after every step.
using ProgressFn = std::function<void(int done, int total)>;

// ---- the seeded generator -------------------------------------------------------------------------------------

namespace detail {
using t2a::splitmix64;  // core/random.hpp
}  // namespace detail

// Standard normal values by Box-Muller from a counter-based hash of (seed, sample, index, element pair).
inline NoiseFn seeded_noise(std::uint64_t seed, int channels, int points) {
  const std::size_t n = static_cast<std::size_t>(channels) * static_cast<std::size_t>(points);
  return [seed, n](int sample, int index, float* out) {
    const std::uint64_t stream = detail::splitmix64(
        detail::splitmix64(seed ^ (static_cast<std::uint64_t>(static_cast<std::uint32_t>(sample)) << 32)) ^
        static_cast<std::uint64_t>(static_cast<std::int64_t>(index) + 1));
    const double two_pi = 6.283185307179586;
    for (std::size_t i = 0; i < n; i += 2) {
      const std::uint64_t a = detail::splitmix64(stream + 2 * i), b = detail::splitmix64(stream + 2 * i + 1);
      const double u1 = (static_cast<double>(a >> 11) + 1.0) * (1.0 / 9007199254740992.0);  // (0, 1]
      const double u2 = static_cast<double>(b >> 11) * (1.0 / 9007199254740992.0);
      const double r = std::sqrt(-2.0 * std::log(u1));
      out[i] = static_cast<float>(r * std::cos(two_pi * u2));
      if (i + 1 < n) out[i + 1] = static_cast<float>(r * std::sin(two_pi * u2));
    }
  };
}

// Caller-supplied noise: initial[s] (C*P values) and steps[s][k] for sample s, step k.
struct NoiseTensors {
  std::vector<std::vector<float>> initial;             // [sample] -> C*P
  std::vector<std::vector<std::vector<float>>> steps;  // [sample][step] -> C*P
};

inline NoiseFn tensor_noise(NoiseTensors tensors, int channels, int points) {
  const std::size_t n = static_cast<std::size_t>(channels) * static_cast<std::size_t>(points);
  auto shared = std::make_shared<NoiseTensors>(std::move(tensors));
  return [shared, n](int sample, int index, float* out) {
    const auto s = static_cast<std::size_t>(sample);
    const std::vector<float>* src = nullptr;
    if (index < 0) {
      if (s < shared->initial.size()) src = &shared->initial[s];
    } else if (s < shared->steps.size() && static_cast<std::size_t>(index) < shared->steps[s].size()) {
      src = &shared->steps[s][static_cast<std::size_t>(index)];
    }
    if (!src) {
      throw NotFoundError("noise: no " +
                          (index < 0 ? std::string("initial tensor") : "tensor for step " + std::to_string(index)) +
                          " of sample " + std::to_string(sample));
    }
    if (src->size() != n) {
      throw ShapeError("noise: tensor " + (index < 0 ? std::string("initial") : "step_" + std::to_string(index)) +
                       " of sample " + std::to_string(sample) + " holds " + std::to_string(src->size()) +
                       " values, expected " + std::to_string(n) + " (C x P)");
    }
    std::copy(src->begin(), src->end(), out);
  };
}

// ---- the samplers ---------------------------------------------------------------------------------------------

struct SampleProblem {
  int channels = 16;      // C = 2H
  int out_channels = 32;  // the model's output channels (2C with learned variance)
  MatrixRowF points;      // (2, P): normalised x (row 0) and y (row 1) of the query points
  int samples = 1;
};

// Runs the sampler; returns S tensors (C, P) of normalised coordinates (rows 0 and 1 = the query points).
inline std::vector<MatrixRowF> sample(const ModelFn& model, const SampleProblem& problem, const SamplerOptions& options,
                                      const NoiseFn& noise, const ProgressFn& progress = {}) {
  const int C = problem.channels, OC = problem.out_channels, S = problem.samples;
  const int P = static_cast<int>(problem.points.cols());
  if (C < 2 || problem.points.rows() != 2 || P < 1 || S < 1) {
    throw InvalidArgument("diffusion::sample: need C >= 2, points (2, P) with P >= 1 and samples >= 1, got C = " +
                          std::to_string(C) + ", points (" + std::to_string(problem.points.rows()) + ", " +
                          std::to_string(P) + "), samples = " + std::to_string(S));
  }
  if (OC != C && OC != 2 * C) {
    throw ShapeError("diffusion::sample: the model gives " + std::to_string(OC) +
                     " channels, expected C or 2C (C = " + std::to_string(C) + ")");
  }
  const bool learned = OC == 2 * C;
  if (options.kind == SamplerKind::kDDPM && options.variance == VarianceType::kLearnedRange && !learned) {
    throw InvalidArgument("diffusion::sample: learned-range variance needs a model with learn_sigma (2C outputs)");
  }
  if (!(options.eta >= 0.0)) throw InvalidArgument("diffusion::sample: eta must be >= 0");
  const Schedule sch = options.schedule();
  const int N = sch.size();
  const std::size_t cp = static_cast<std::size_t>(C) * static_cast<std::size_t>(P);
  const std::size_t ocp = static_cast<std::size_t>(OC) * static_cast<std::size_t>(P);
  const std::size_t Ss = static_cast<std::size_t>(S);
  const std::size_t Ps = static_cast<std::size_t>(P);

  std::vector<float> x(Ss * cp), out(Ss * ocp), z(cp), prev_x0;
  const auto condition = [&]() {
    for (std::size_t s = 0; s < Ss; ++s) {
      float* xs = x.data() + s * cp;
      for (std::size_t i = 0; i < Ps; ++i) {
        xs[i] = problem.points(0, static_cast<Eigen::Index>(i));
        xs[Ps + i] = problem.points(1, static_cast<Eigen::Index>(i));
      }
    }
  };
  for (int s = 0; s < S; ++s) noise(s, -1, x.data() + static_cast<std::size_t>(s) * cp);
  condition();
  if (options.kind == SamplerKind::kDPMSolverPP2M) prev_x0.assign(Ss * cp, 0.0f);
  double prev_h = 0.0;
  bool have_prev = false;

  for (int k = 0; k < N; ++k) {
    const int i = N - 1 - k;
    const auto iu = static_cast<std::size_t>(i);
    model(static_cast<float>(sch.timestep_map[iu]), S, P, x.data(), out.data());
    const float sra = static_cast<float>(sch.sqrt_recip_alphas_cumprod[iu]);
    const float srm1 = static_cast<float>(sch.sqrt_recipm1_alphas_cumprod[iu]);
    const double ab = sch.alphas_cumprod[iu], abp = sch.alphas_cumprod_prev[iu];
    // DPM-Solver++ step coefficients (shared by all samples).
    double h = 0.0, cx = 0.0, cd = 0.0, r = 0.0;
    if (options.kind == SamplerKind::kDPMSolverPP2M && i != 0) {
      const double lam_s = 0.5 * std::log(ab / (1 - ab)), lam_t = 0.5 * std::log(abp / (1 - abp));
      h = lam_t - lam_s;
      cx = std::sqrt(1 - abp) / std::sqrt(1 - ab);
      cd = -std::sqrt(abp) * std::expm1(-h);
      r = have_prev ? prev_h / h : 0.0;
    }
    const bool second_order = have_prev && !(i == 1 && options.lower_order_final && N < 15);
    for (int s = 0; s < S; ++s) {
      float* xs = x.data() + static_cast<std::size_t>(s) * cp;
      const float* eps = out.data() + static_cast<std::size_t>(s) * ocp;
      const float* v = eps + cp;
      noise(s, k, z.data());
      for (std::size_t j = 0; j < 2 * Ps; ++j) z[j] = 0.0f;
      switch (options.kind) {
        case SamplerKind::kDDPM: {
          const float c1 = static_cast<float>(sch.posterior_mean_coef1[iu]);
          const float c2 = static_cast<float>(sch.posterior_mean_coef2[iu]);
          const float max_log = static_cast<float>(sch.log_betas[iu]);
          const float min_log = static_cast<float>(sch.posterior_log_variance_clipped[iu]);
          const float fixed_log =
              static_cast<float>(options.variance == VarianceType::kFixedSmall ? sch.posterior_log_variance_clipped[iu]
                                                                               : sch.fixed_large_log_variance[iu]);
          for (std::size_t j = 0; j < cp; ++j) {
            float x0 = sra * xs[j] - srm1 * eps[j];
            if (options.clip_x0) x0 = std::min(1.0f, std::max(-1.0f, x0));
            const float mean = c1 * x0 + c2 * xs[j];
            if (i == 0) {
              xs[j] = mean;
              continue;
            }
            float log_var = fixed_log;
            if (options.variance == VarianceType::kLearnedRange) {
              const float frac = (v[j] + 1.0f) / 2.0f;
              log_var = frac * max_log + (1.0f - frac) * min_log;
            }
            xs[j] = mean + std::exp(0.5f * log_var) * z[j];
          }
          break;
        }
        case SamplerKind::kDDIM: {
          const double sigma = options.eta * std::sqrt((1 - abp) / (1 - ab)) * std::sqrt(1 - ab / abp);
          const float ca = static_cast<float>(std::sqrt(abp));
          const float ce = static_cast<float>(std::sqrt(std::max(1 - abp - sigma * sigma, 0.0)));
          const float cs = static_cast<float>(sigma);
          for (std::size_t j = 0; j < cp; ++j) {
            float x0 = sra * xs[j] - srm1 * eps[j];
            if (options.clip_x0) x0 = std::min(1.0f, std::max(-1.0f, x0));
            const float e = (sra * xs[j] - x0) / srm1;
            const float mean = x0 * ca + ce * e;
            xs[j] = i == 0 ? mean : mean + cs * z[j];
          }
          break;
        }
        case SamplerKind::kDPMSolverPP2M: {
          float* px0 = prev_x0.data() + static_cast<std::size_t>(s) * cp;
          const float fx = static_cast<float>(cx), fd = static_cast<float>(cd);
          const float a1 = second_order ? static_cast<float>(1 + 0.5 / r) : 1.0f;
          const float a2 = second_order ? static_cast<float>(0.5 / r) : 0.0f;
          for (std::size_t j = 0; j < cp; ++j) {
            float x0 = sra * xs[j] - srm1 * eps[j];
            if (options.clip_x0) x0 = std::min(1.0f, std::max(-1.0f, x0));
            if (i == 0) {
              xs[j] = x0;
              continue;
            }
            const float d = second_order ? a1 * x0 - a2 * px0[j] : x0;
            xs[j] = fx * xs[j] + fd * d;
            px0[j] = x0;
          }
          break;
        }
      }
    }
    if (options.kind == SamplerKind::kDPMSolverPP2M && i != 0) {
      prev_h = h;
      have_prev = true;
    }
    condition();
    if (progress) progress(k + 1, N);
  }
  std::vector<MatrixRowF> result;
  for (int s = 0; s < S; ++s) {
    MatrixRowF m(C, P);
    std::copy(x.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(s) * cp),
              x.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(s + 1) * cp), m.data());
    for (Eigen::Index j = 0; j < m.size(); ++j) {
      if (!std::isfinite(m.data()[j]))
        throw Error("diffusion::sample: the sampler produced a non-finite value (bad weights?)");
    }
    result.push_back(std::move(m));
  }
  return result;
}

}  // namespace t2a::diffusion
