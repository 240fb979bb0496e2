// refine_pnp(): Levenberg-Marquardt on SE(3) for the reprojection error, with a robust loss as a template
// parameter (robust_loss.hpp) and analytic Jacobians; PnpData, the structure-of-arrays layout the PnP
// solvers share. Convention: x ~ K (R X + t); the pose is updated by left perturbation T <- exp(d) T, d = (v, w).
#pragma once

#include <track2act/geometry/camera.hpp>
#include <track2act/geometry/robust_loss.hpp>
#include <track2act/geometry/se3.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace t2a::geometry {

// Correspondences as structure-of-arrays: object points (X, Y, Z) and normalised image points (u, v) on the
// z = 1 plane; fx, fy turn normalised residuals into pixels, so costs and thresholds are in pixels.
struct PnpData {
  std::vector<double> X, Y, Z;
  std::vector<double> u, v;
  double fx = 1.0;
  double fy = 1.0;

  std::size_t size() const { return X.size(); }
  void resize(std::size_t n) {
    X.resize(n);
    Y.resize(n);
    Z.resize(n);
    u.resize(n);
    v.resize(n);
  }
  void set(std::size_t i, const Eigen::Vector3d& point, const Eigen::Vector2d& normalized) {
    X[i] = point.x();
    Y[i] = point.y();
    Z[i] = point.z();
    u[i] = normalized.x();
    v[i] = normalized.y();
  }
  Eigen::Vector3d point(std::size_t i) const { return Eigen::Vector3d(X[i], Y[i], Z[i]); }
  // Unit bearing of correspondence i.
  Eigen::Vector3d bearing(std::size_t i) const { return Eigen::Vector3d(u[i], v[i], 1.0).normalized(); }
  // Squared reprojection error in pixels^2 of correspondence i under pose; +inf behind the camera.
  double squared_error(const Se3d& pose, std::size_t i) const {
    const Eigen::Vector3d p = pose * point(i);
    if (!(p.z() > 0.0)) return HUGE_VAL;
    const double ex = fx * (p.x() / p.z() - u[i]), ey = fy * (p.y() / p.z() - v[i]);
    return ex * ex + ey * ey;
  }
};

struct RefineOptions {
  int max_iterations = 25;
  double function_tolerance = 1e-10;  // stop when the relative cost decrease falls below this
  double step_tolerance = 1e-10;      // stop when |d| (radians / object units) falls below this
  double initial_lambda = 1e-6;       // LM damping, relative to diag(J^T W J)
};

struct RefineStats {
  int iterations = 0;
  double initial_cost = 0.0;  // sum of rho(r^2), pixels^2
  double final_cost = 0.0;
  std::size_t num_residuals = 0;
  bool converged = false;
};

namespace detail {

// Horizontal sum of SIMD lanes through memory (Eigen's AVX-512 predux trips a GCC 12 -Wuninitialized).
template <int N>
inline double lane_sum(const Eigen::Array<double, N, 1>& a) {
  double tmp[N];
  Eigen::Map<Eigen::Array<double, N, 1>> lanes(tmp);
  lanes = a;
  double s = 0.0;
  for (int k = 0; k < N; ++k) s += tmp[k];
  return s;
}

// Squared error charged to a point that lands behind the camera (it gets no gradient).
inline constexpr double kBehindCameraError2 = 1e8;

// Cost of the pose and, if H/g are non-null, the IRLS normal equations J^T W J and J^T W r (pixels), over
// correspondences idx[begin..count) (k in [begin, count) when idx is null). Scalar; adds into h, gg.
template <typename Loss>
double pnp_normal_equations_scalar(const PnpData& d, const std::uint32_t* idx, std::size_t begin, std::size_t count,
                                   const Se3d& pose, const Loss& loss, bool with_jacobian, double* h, double* gg) {
  const Matrix3<double>& R = pose.rotation();
  const Vector3<double>& t = pose.translation();
  const double fx = d.fx, fy = d.fy;
  double cost = 0.0;
  for (std::size_t k = begin; k < count; ++k) {
    const std::size_t i = idx ? idx[k] : k;
    const double px = R(0, 0) * d.X[i] + R(0, 1) * d.Y[i] + R(0, 2) * d.Z[i] + t(0);
    const double py = R(1, 0) * d.X[i] + R(1, 1) * d.Y[i] + R(1, 2) * d.Z[i] + t(1);
    const double pz = R(2, 0) * d.X[i] + R(2, 1) * d.Y[i] + R(2, 2) * d.Z[i] + t(2);
    if (!(pz > 1e-12)) {
      cost += loss.cost(kBehindCameraError2);
      continue;
    }
    const double iz = 1.0 / pz;
    const double xn = px * iz, yn = py * iz;
    const double ex = fx * (xn - d.u[i]), ey = fy * (yn - d.v[i]);
    const double s = ex * ex + ey * ey;
    cost += loss.cost(s);
    if (!with_jacobian) continue;
    const double w = loss.weight(s);
    if (w == 0.0) continue;
    // Rows of the 2x6 Jacobian d(ex, ey)/d(v, w) for p <- exp(d) p.
    const double ja[6] = {fx * iz, 0.0, -fx * xn * iz, -fx * xn * yn, fx * (1.0 + xn * xn), -fx * yn};
    const double jb[6] = {0.0, fy * iz, -fy * yn * iz, -fy * (1.0 + yn * yn), fy * xn * yn, fy * xn};
    const double wex = w * ex, wey = w * ey;
    int n = 0;
    for (int r = 0; r < 6; ++r) {
      const double war = w * ja[r], wbr = w * jb[r];
      for (int c = r; c < 6; ++c) h[n++] += war * ja[c] + wbr * jb[c];
      gg[r] += ja[r] * wex + jb[r] * wey;
    }
  }
  return cost;
}

// The same over the first count correspondences, 8 at a time in SIMD lanes, scalar for the remainder.
template <typename Loss>
double pnp_normal_equations_dense(const PnpData& d, std::size_t count, const Se3d& pose, const Loss& loss,
                                  bool with_jacobian, double* h, double* gg) {
  using A8 = Eigen::Array<double, 8, 1>;
  using M8 = Eigen::Map<const A8>;
  const Matrix3<double>& R = pose.rotation();
  const Vector3<double>& t = pose.translation();
  const double fx = d.fx, fy = d.fy;
  const std::size_t n8 = count - count % 8;
  A8 cost = A8::Zero();
  // Non-zero upper-triangle entries of H (H01 is zero), then g.
  A8 h00 = A8::Zero(), h02 = A8::Zero(), h03 = A8::Zero(), h04 = A8::Zero(), h05 = A8::Zero();
  A8 h11 = A8::Zero(), h12 = A8::Zero(), h13 = A8::Zero(), h14 = A8::Zero(), h15 = A8::Zero();
  A8 h22 = A8::Zero(), h23 = A8::Zero(), h24 = A8::Zero(), h25 = A8::Zero(), h33 = A8::Zero();
  A8 h34 = A8::Zero(), h35 = A8::Zero(), h44 = A8::Zero(), h45 = A8::Zero(), h55 = A8::Zero();
  A8 g0 = A8::Zero(), g1 = A8::Zero(), g2 = A8::Zero(), g3 = A8::Zero(), g4 = A8::Zero(), g5 = A8::Zero();
  for (std::size_t i = 0; i < n8; i += 8) {
    const M8 X(&d.X[i]), Y(&d.Y[i]), Z(&d.Z[i]), u(&d.u[i]), v(&d.v[i]);
    const A8 px = R(0, 0) * X + R(0, 1) * Y + R(0, 2) * Z + t(0);
    const A8 py = R(1, 0) * X + R(1, 1) * Y + R(1, 2) * Z + t(1);
    const A8 pz = R(2, 0) * X + R(2, 1) * Y + R(2, 2) * Z + t(2);
    // Behind the camera (pz <= 1e-12): charged kBehindCameraError2, no gradient; no select() (not SIMD in 3.4).
    const A8 front = positive_indicator<8>(pz - 1e-12);
    const A8 iz = front / pz.max(1e-12);
    const A8 xn = px * iz, yn = py * iz;
    const A8 ex = fx * (xn - u), ey = fy * (yn - v);
    const A8 s = front * (ex * ex + ey * ey) + (1.0 - front) * kBehindCameraError2;
    cost += loss.cost(s);
    if (!with_jacobian) continue;
    const A8 w = front * loss.weight(s);
    const A8 a0 = fx * iz, a2 = -fx * xn * iz, a3 = -fx * xn * yn, a4 = fx * (1.0 + xn * xn), a5 = -fx * yn;
    const A8 b1 = fy * iz, b2 = -fy * yn * iz, b3 = -fy * (1.0 + yn * yn), b4 = fy * xn * yn, b5 = fy * xn;
    const A8 wa0 = w * a0, wa2 = w * a2, wa3 = w * a3, wa4 = w * a4, wa5 = w * a5;
    const A8 wb1 = w * b1, wb2 = w * b2, wb3 = w * b3, wb4 = w * b4, wb5 = w * b5;
    h00 += wa0 * a0;
    h02 += wa0 * a2;
    h03 += wa0 * a3;
    h04 += wa0 * a4;
    h05 += wa0 * a5;
    h11 += wb1 * b1;
    h12 += wb1 * b2;
    h13 += wb1 * b3;
    h14 += wb1 * b4;
    h15 += wb1 * b5;
    h22 += wa2 * a2 + wb2 * b2;
    h23 += wa2 * a3 + wb2 * b3;
    h24 += wa2 * a4 + wb2 * b4;
    h25 += wa2 * a5 + wb2 * b5;
    h33 += wa3 * a3 + wb3 * b3;
    h34 += wa3 * a4 + wb3 * b4;
    h35 += wa3 * a5 + wb3 * b5;
    h44 += wa4 * a4 + wb4 * b4;
    h45 += wa4 * a5 + wb4 * b5;
    h55 += wa5 * a5 + wb5 * b5;
    g0 += wa0 * ex;
    g1 += wb1 * ey;
    g2 += wa2 * ex + wb2 * ey;
    g3 += wa3 * ex + wb3 * ey;
    g4 += wa4 * ex + wb4 * ey;
    g5 += wa5 * ex + wb5 * ey;
  }
  if (with_jacobian && n8 > 0) {
    // Order of h[]: (0,0..5), (1,1..5), (2,2..5), (3,3..5), (4,4..5), (5,5).
    const double vals[21] = {lane_sum(h00), 0.0,           lane_sum(h02), lane_sum(h03), lane_sum(h04), lane_sum(h05),
                             lane_sum(h11), lane_sum(h12), lane_sum(h13), lane_sum(h14), lane_sum(h15), lane_sum(h22),
                             lane_sum(h23), lane_sum(h24), lane_sum(h25), lane_sum(h33), lane_sum(h34), lane_sum(h35),
                             lane_sum(h44), lane_sum(h45), lane_sum(h55)};
    for (int k = 0; k < 21; ++k) h[k] += vals[k];
    gg[0] += lane_sum(g0);
    gg[1] += lane_sum(g1);
    gg[2] += lane_sum(g2);
    gg[3] += lane_sum(g3);
    gg[4] += lane_sum(g4);
    gg[5] += lane_sum(g5);
  }
  return lane_sum(cost) + pnp_normal_equations_scalar(d, nullptr, n8, count, pose, loss, with_jacobian, h, gg);
}

template <typename Loss>
double pnp_normal_equations(const PnpData& d, const std::uint32_t* idx, std::size_t count, const Se3d& pose,
                            const Loss& loss, Matrix6<double>* H, Vector6<double>* g) {
  double h[21] = {};
  double gg[6] = {};
  const bool with_jacobian = H != nullptr;
  const double cost = idx ? pnp_normal_equations_scalar(d, idx, 0, count, pose, loss, with_jacobian, h, gg)
                          : pnp_normal_equations_dense(d, count, pose, loss, with_jacobian, h, gg);
  if (with_jacobian) {
    int n = 0;
    for (int r = 0; r < 6; ++r) {
      for (int c = r; c < 6; ++c) {
        (*H)(r, c) = h[n];
        (*H)(c, r) = h[n];
        ++n;
      }
      (*g)(r) = gg[r];
    }
  }
  return cost;
}

}  // namespace detail

// Minimises sum_i rho(|pi(K (R X_i + t)) - x_i|^2) over the correspondences idx[0..count) of data (the first
// count of them when idx is null: that contiguous layout runs in SIMD lanes), starting from *pose. Never allocates. The
// pose is left unchanged unless the cost drops.
template <typename Loss>
RefineStats refine_pnp(const PnpData& data, const std::uint32_t* idx, std::size_t count, const Loss& loss, Se3d* pose,
                       const RefineOptions& options = {}) {
  RefineStats stats;
  stats.num_residuals = count;
  Matrix6<double> H;
  Vector6<double> g;
  double cost = detail::pnp_normal_equations(data, idx, count, *pose, loss, &H, &g);
  stats.initial_cost = cost;
  stats.final_cost = cost;
  if (count < 3 || !std::isfinite(cost)) return stats;
  double lambda = options.initial_lambda;
  Matrix6<double> Hn;
  Vector6<double> gn;
  for (int it = 0; it < options.max_iterations; ++it) {
    stats.iterations = it + 1;
    Matrix6<double> A = H;
    for (int k = 0; k < 6; ++k) A(k, k) += lambda * H(k, k) + 1e-12;
    const Vector6<double> delta = -A.ldlt().solve(g);
    if (!delta.allFinite()) break;
    const Se3d candidate = Se3d::exp(delta) * *pose;
    const double new_cost = detail::pnp_normal_equations(data, idx, count, candidate, loss, &Hn, &gn);
    if (new_cost < cost) {
      const double decrease = cost - new_cost;
      *pose = candidate;
      H = Hn;
      g = gn;
      cost = new_cost;
      lambda = std::max(lambda * 0.1, 1e-12);
      if (decrease <= options.function_tolerance * cost || delta.norm() < options.step_tolerance) {
        stats.converged = true;
        break;
      }
    } else {
      if (delta.norm() < options.step_tolerance) {
        stats.converged = true;
        break;
      }
      lambda *= 10.0;
      if (lambda > 1e8) break;
    }
  }
  pose->normalize();
  stats.final_cost = cost;
  return stats;
}

// Convenience overload on plain correspondences (pixels); for callers outside the RANSAC pipeline.
template <typename Loss = TrivialLoss>
RefineStats refine_pnp(const std::vector<Eigen::Vector3d>& points3d, const std::vector<Eigen::Vector2d>& pixels,
                       const PinholeCamera& camera, Se3d* pose, const Loss& loss = Loss(),
                       const RefineOptions& options = {}) {
  PnpData data;
  const std::size_t n = std::min(points3d.size(), pixels.size());
  data.resize(n);
  data.fx = camera.fx;
  data.fy = camera.fy;
  for (std::size_t i = 0; i < n; ++i) data.set(i, points3d[i], camera.normalize(pixels[i]));
  return refine_pnp(data, nullptr, n, loss, pose, options);
}

}  // namespace t2a::geometry
