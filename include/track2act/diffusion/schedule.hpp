// Diffusion schedules as the reference's IDDPM code defines them (docs/design.md §3): linear betas (1e-4 .. 0.02,
// scaled by 1000/T), cosine ("squaredcos_cap_v2"), the `space_timesteps` respacing rule (section counts such as
// "250" or "10,20,30", and "ddimN"), respaced betas 1 - ᾱ[t_i] / ᾱ[t_{i-1}], and every derived quantity in
// double. The model is always called with the original timestep index (timestep_map).
#pragma once

#include <track2act/core/error.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <set>
#include <string>
#include <vector>

namespace t2a::diffusion {

enum class BetaSchedule { kLinear, kCosine };

// np.linspace(scale * 1e-4, scale * 0.02, T) with scale = 1000 / T (i * step + start, last = stop).
inline std::vector<double> linear_betas(int num_steps) {
  if (num_steps < 1) throw InvalidArgument("linear_betas: need at least 1 step, got " + std::to_string(num_steps));
  const double scale = 1000.0 / num_steps;
  const double start = scale * 0.0001, stop = scale * 0.02;
  std::vector<double> b(static_cast<std::size_t>(num_steps));
  if (num_steps == 1) {
    b[0] = start;
    return b;
  }
  const double step = (stop - start) / (num_steps - 1);
  for (int i = 0; i < num_steps; ++i) {
    volatile double prod = static_cast<double>(i) * step;  // two roundings, as NumPy (no fused multiply-add)
    b[static_cast<std::size_t>(i)] = prod + start;
  }
  b.back() = stop;
  return b;
}

// betas_for_alpha_bar with ᾱ(t) = cos((t + 0.008) / 1.008 * π / 2)², beta_i = min(1 - ᾱ((i+1)/T) / ᾱ(i/T), max_beta).
inline std::vector<double> cosine_betas(int num_steps, double max_beta = 0.999) {
  if (num_steps < 1) throw InvalidArgument("cosine_betas: need at least 1 step, got " + std::to_string(num_steps));
  const double pi = 3.14159265358979311600;  // math.pi
  const auto f = [&](double t) {
    const double c = std::cos((t + 0.008) / 1.008 * pi / 2);
    return c * c;
  };
  std::vector<double> b(static_cast<std::size_t>(num_steps));
  for (int i = 0; i < num_steps; ++i) {
    const double t1 = static_cast<double>(i) / num_steps, t2 = static_cast<double>(i + 1) / num_steps;
    b[static_cast<std::size_t>(i)] = std::min(1 - f(t2) / f(t1), max_beta);
  }
  return b;
}

inline std::vector<double> make_betas(BetaSchedule schedule, int num_steps) {
  return schedule == BetaSchedule::kLinear ? linear_betas(num_steps) : cosine_betas(num_steps);
}

// The IDDPM rule: which of `num_timesteps` original steps to keep, ascending. `spacing` is "ddimN" (the smallest
// integer stride giving exactly N steps of range(0, T, stride)) or comma-separated section counts: the steps are
// cut into equal sections (the first T % sections one longer) and each section i keeps count_i steps at
// round(k * (size - 1) / (count - 1)) (Python's round: halves to even).
inline std::vector<int> space_timesteps(int num_timesteps, const std::string& spacing) {
  const std::string what = "space_timesteps(" + std::to_string(num_timesteps) + ", \"" + spacing + "\"): ";
  if (num_timesteps < 1) throw InvalidArgument(what + "need at least 1 timestep");
  const auto parse_int = [&](const std::string& s) {
    if (s.empty() || s.find_first_not_of("0123456789") != std::string::npos || s.size() > 9) {
      throw InvalidArgument(what + "'" + s + "' is not a positive integer");
    }
    return std::stoi(s);
  };
  if (spacing.rfind("ddim", 0) == 0) {
    const int want = parse_int(spacing.substr(4));
    for (int stride = 1; stride < num_timesteps; ++stride) {
      if ((num_timesteps + stride - 1) / stride == want) {
        std::vector<int> out;
        for (int t = 0; t < num_timesteps; t += stride) out.push_back(t);
        return out;
      }
    }
    throw InvalidArgument(what + "cannot create exactly " + std::to_string(want) + " steps with an integer stride");
  }
  std::vector<int> counts;
  std::size_t begin = 0;
  while (true) {
    const std::size_t comma = spacing.find(',', begin);
    counts.push_back(parse_int(spacing.substr(begin, comma == std::string::npos ? std::string::npos : comma - begin)));
    if (comma == std::string::npos) break;
    begin = comma + 1;
  }
  const int sections = static_cast<int>(counts.size());
  const int size_per = num_timesteps / sections, extra = num_timesteps % sections;
  std::set<int> steps;
  int start = 0;
  for (int i = 0; i < sections; ++i) {
    const int size = size_per + (i < extra ? 1 : 0);
    const int count = counts[static_cast<std::size_t>(i)];
    if (size < count) {
      throw InvalidArgument(what + "cannot divide a section of " + std::to_string(size) + " steps into " +
                            std::to_string(count));
    }
    const double stride = count <= 1 ? 1.0 : static_cast<double>(size - 1) / (count - 1);
    double cur = 0.0;
    for (int k = 0; k < count; ++k) {
      steps.insert(start + static_cast<int>(std::nearbyint(cur)));  // default rounding: halves to even
      cur += stride;
    }
    start += size;
  }
  return {steps.begin(), steps.end()};
}

// All quantities of a (possibly respaced) Gaussian diffusion of N = betas.size() steps, in double, named as in
// IDDPM's GaussianDiffusion. timestep_map[i] is the original index the model receives at step i.
struct Schedule {
  std::vector<int> timestep_map;
  std::vector<double> betas, log_betas, alphas_cumprod, alphas_cumprod_prev, sqrt_recip_alphas_cumprod,
      sqrt_recipm1_alphas_cumprod, posterior_variance, posterior_log_variance_clipped, posterior_mean_coef1,
      posterior_mean_coef2, fixed_large_log_variance;

  int size() const { return static_cast<int>(betas.size()); }

  static Schedule from_betas(std::vector<double> betas, std::vector<int> timestep_map = {}) {
    const std::size_t n = betas.size();
    if (n < 1) throw InvalidArgument("diffusion::Schedule: no betas");
    for (double b : betas) {
      if (!(b > 0.0 && b <= 1.0))
        throw InvalidArgument("diffusion::Schedule: betas must lie in (0, 1], got " + std::to_string(b));
    }
    if (timestep_map.empty()) {
      for (std::size_t i = 0; i < n; ++i) timestep_map.push_back(static_cast<int>(i));
    }
    if (timestep_map.size() != n) throw ShapeError("diffusion::Schedule: timestep_map and betas differ in length");
    Schedule s;
    s.timestep_map = std::move(timestep_map);
    s.betas = std::move(betas);
    s.log_betas.resize(n);
    s.alphas_cumprod.resize(n);
    s.alphas_cumprod_prev.resize(n);
    s.sqrt_recip_alphas_cumprod.resize(n);
    s.sqrt_recipm1_alphas_cumprod.resize(n);
    s.posterior_variance.resize(n);
    s.posterior_log_variance_clipped.resize(n);
    s.posterior_mean_coef1.resize(n);
    s.posterior_mean_coef2.resize(n);
    s.fixed_large_log_variance.resize(n);
    double ac = 1.0;
    for (std::size_t i = 0; i < n; ++i) {
      s.alphas_cumprod_prev[i] = ac;
      ac *= 1.0 - s.betas[i];
      s.alphas_cumprod[i] = ac;
    }
    for (std::size_t i = 0; i < n; ++i) {
      const double b = s.betas[i], a = 1.0 - b, acp = s.alphas_cumprod_prev[i];
      ac = s.alphas_cumprod[i];
      s.log_betas[i] = std::log(b);
      s.sqrt_recip_alphas_cumprod[i] = std::sqrt(1.0 / ac);
      s.sqrt_recipm1_alphas_cumprod[i] = std::sqrt(1.0 / ac - 1);
      s.posterior_variance[i] = b * (1.0 - acp) / (1.0 - ac);
      s.posterior_mean_coef1[i] = b * std::sqrt(acp) / (1.0 - ac);
      s.posterior_mean_coef2[i] = (1.0 - acp) * std::sqrt(a) / (1.0 - ac);
    }
    // log(append(posterior_variance[1], posterior_variance[1:])): step 0's variance is 0, so it borrows step 1's.
    for (std::size_t i = 0; i < n; ++i) {
      const double v = (i == 0 && n > 1) ? s.posterior_variance[1] : s.posterior_variance[i];
      s.posterior_log_variance_clipped[i] = std::log(v);
      s.fixed_large_log_variance[i] = std::log(i == 0 && n > 1 ? s.posterior_variance[1] : s.betas[i]);
    }
    return s;
  }

  // The respaced diffusion keeping space_timesteps(base.size(), spacing) of base_betas.
  static Schedule respaced(const std::vector<double>& base_betas, const std::string& spacing) {
    const std::vector<int> use = space_timesteps(static_cast<int>(base_betas.size()), spacing);
    std::vector<double> betas;
    double ac = 1.0, last = 1.0;
    std::size_t k = 0;
    for (std::size_t i = 0; i < base_betas.size() && k < use.size(); ++i) {
      ac *= 1.0 - base_betas[i];
      if (static_cast<int>(i) == use[k]) {
        betas.push_back(1.0 - ac / last);
        last = ac;
        ++k;
      }
    }
    return from_betas(std::move(betas), use);
  }
};

}  // namespace t2a::diffusion
