// Robust losses for iteratively reweighted least squares, as template parameters of the PnP refinement
// (no virtual calls in the inner loop). Each takes the squared residual s = r^2 (pixels^2) and gives the
// cost rho(s) and the IRLS weight rho'(s); rho(s) ~= s for small s (as in Ceres, without the 1/2).
// Every function also takes an Eigen array of squared residuals (SIMD lanes), element-wise.
#pragma once

#include <Eigen/Core>

#include <cmath>

namespace t2a::geometry {

namespace detail {
// 1 where x > 0, else 0, without comparisons (Eigen 3.4 does not vectorise select()): x * 1e300 clamped to
// [0, 1]. Values in (0, 1e-300) give fractions, which never matter for residuals in pixels^2.
template <int N>
Eigen::Array<double, N, 1> positive_indicator(const Eigen::Array<double, N, 1>& x) {
  return (x * 1e300).max(0.0).min(1.0);
}
}  // namespace detail

// Plain least squares; the scale is ignored.
struct TrivialLoss {
  explicit TrivialLoss(double /*scale*/ = 1.0) {}
  double cost(double s) const { return s; }
  double weight(double /*s*/) const { return 1.0; }
  template <int N>
  Eigen::Array<double, N, 1> cost(const Eigen::Array<double, N, 1>& s) const {
    return s;
  }
  template <int N>
  Eigen::Array<double, N, 1> weight(const Eigen::Array<double, N, 1>& /*s*/) const {
    return Eigen::Array<double, N, 1>::Ones();
  }
};

// Quadratic up to |r| = scale, linear beyond.
struct HuberLoss {
  explicit HuberLoss(double scale = 1.0) : c(scale), c2(scale * scale) {}
  double cost(double s) const { return s <= c2 ? s : 2.0 * c * std::sqrt(s) - c2; }
  double weight(double s) const { return s <= c2 ? 1.0 : c / std::sqrt(s); }
  // With r = sqrt(s) and m = min(r, c): rho = m^2 + 2 c (r - m), weight = c / max(r, c).
  template <int N>
  Eigen::Array<double, N, 1> cost(const Eigen::Array<double, N, 1>& s) const {
    const Eigen::Array<double, N, 1> r = s.sqrt(), m = r.min(c);
    return m * m + 2.0 * c * (r - m);
  }
  template <int N>
  Eigen::Array<double, N, 1> weight(const Eigen::Array<double, N, 1>& s) const {
    return c / s.sqrt().max(c);
  }
  double c, c2;
};

// c^2 log(1 + r^2 / c^2): weights fall off as 1 / r^2.
struct CauchyLoss {
  explicit CauchyLoss(double scale = 1.0) : c2(scale * scale), inv_c2(1.0 / (scale * scale)) {}
  double cost(double s) const { return c2 * std::log1p(s * inv_c2); }
  double weight(double s) const { return 1.0 / (1.0 + s * inv_c2); }
  template <int N>
  Eigen::Array<double, N, 1> cost(const Eigen::Array<double, N, 1>& s) const {
    return c2 * (s * inv_c2).log1p();
  }
  template <int N>
  Eigen::Array<double, N, 1> weight(const Eigen::Array<double, N, 1>& s) const {
    return (1.0 + s * inv_c2).inverse();
  }
  double c2, inv_c2;
};

// min(r^2, c^2): MSAC's score; residuals beyond the scale get no weight.
struct TruncatedLoss {
  explicit TruncatedLoss(double scale = 1.0) : c2(scale * scale) {}
  double cost(double s) const { return s < c2 ? s : c2; }
  double weight(double s) const { return s < c2 ? 1.0 : 0.0; }
  template <int N>
  Eigen::Array<double, N, 1> cost(const Eigen::Array<double, N, 1>& s) const {
    return s.min(c2);
  }
  template <int N>
  Eigen::Array<double, N, 1> weight(const Eigen::Array<double, N, 1>& s) const {
    return detail::positive_indicator<N>(c2 - s);
  }
  double c2;
};

}  // namespace t2a::geometry
