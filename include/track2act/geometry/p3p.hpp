// p3p(): the minimal absolute-pose solver, Lambda Twist (Persson and Nordberg, ECCV 2018), written from the paper:
// one real root of a cubic gives a degenerate conic of the pencil, which splits into two lines; each line
// meets a second conic in up to two points; depths are polished by Gauss-Newton. Up to four poses.
// Convention: bearings x_i (camera frame) and object points X_i with lambda_i x_i = R X_i + t, lambda_i > 0.
#pragma once

#include <track2act/geometry/se3.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

namespace t2a::geometry {

namespace detail {

// The largest real root of x^3 + b x^2 + c x + d (one always exists): closed form, then Newton polish.
inline double cubic_largest_root(double b, double c, double d) {
  const double b3 = b / 3.0;
  const double p = c - b * b3;  // depressed cubic y^3 + p y + q, x = y - b/3
  const double q = (2.0 * b3 * b3 - c) * b3 + d;
  const double disc = 0.25 * q * q + p * p * p / 27.0;
  double y;
  if (disc >= 0.0) {
    const double sq = std::sqrt(disc);
    // Avoid cancellation: take the larger-magnitude cube root and derive the other from their product.
    const double u = std::cbrt(-0.5 * q + (q <= 0.0 ? sq : -sq));
    y = (u != 0.0) ? u - p / (3.0 * u) : 0.0;
  } else {
    const double r = std::sqrt(-p / 3.0);
    const double arg = std::clamp(-0.5 * q / (r * r * r), -1.0, 1.0);
    y = 2.0 * r * std::cos(std::acos(arg) / 3.0);
  }
  double x = y - b3;
  for (int i = 0; i < 2; ++i) {
    const double f = ((x + b) * x + c) * x + d;
    const double df = (3.0 * x + 2.0 * b) * x + c;
    if (df != 0.0) x -= f / df;
  }
  return x;
}

// Eigenvector of the symmetric matrix M for the eigenvalue that makes M singular: the largest cross
// product of two rows (rows span the orthogonal complement of the null vector).
inline Eigen::Vector3d null_vector_sym3(const Eigen::Matrix3d& M) {
  const Eigen::Vector3d r0 = M.row(0), r1 = M.row(1), r2 = M.row(2);
  Eigen::Vector3d a = r0.cross(r1), b = r0.cross(r2), c = r1.cross(r2);
  const double na = a.squaredNorm(), nb = b.squaredNorm(), nc = c.squaredNorm();
  if (na >= nb && na >= nc) return a / std::sqrt(na);
  if (nb >= nc) return b / std::sqrt(nb);
  return c / std::sqrt(nc);
}

inline double triple(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  return a.dot(b.cross(c));
}

}  // namespace detail

// Appends up to four candidate poses for three bearing/point pairs to *poses and returns how many it added.
// Bearings need not be unit length (they are normalised here). Degenerate triples (collinear or coincident
// object points, parallel bearings) give 0. Never allocates if poses has capacity for four more.
inline int p3p(const std::array<Eigen::Vector3d, 3>& bearings, const std::array<Eigen::Vector3d, 3>& points,
               std::vector<Se3d>* poses) {
  // Unit bearings (as RANSAC passes them) skip the normalisation.
  auto unit = [](const Eigen::Vector3d& b) -> Eigen::Vector3d {
    const double n2 = b.squaredNorm();
    return std::abs(n2 - 1.0) < 1e-14 ? b : Eigen::Vector3d(b / std::sqrt(n2));
  };
  const Eigen::Vector3d y0 = unit(bearings[0]);
  const Eigen::Vector3d y1 = unit(bearings[1]);
  const Eigen::Vector3d y2 = unit(bearings[2]);
  const Eigen::Vector3d& X0 = points[0];
  const Eigen::Vector3d& X1 = points[1];
  const Eigen::Vector3d& X2 = points[2];

  const Eigen::Vector3d d01 = X0 - X1, d02 = X0 - X2, d12 = X1 - X2;
  const double a01 = d01.squaredNorm(), a02 = d02.squaredNorm(), a12 = d12.squaredNorm();
  const Eigen::Vector3d nX = d01.cross(d02);
  const double nX2 = nX.squaredNorm();
  if (!(nX2 > 1e-20 * a01 * a02) || !(a01 > 0.0) || !(a02 > 0.0)) return 0;  // collinear/coincident/NaN

  // Constraints: l_i^2 + l_j^2 - 2 c_ij l_i l_j = a_ij.
  const double c01 = y0.dot(y1), c02 = y0.dot(y2), c12 = y1.dot(y2);

  // Homogeneous conics D1 = a12 M01 - a01 M12 and D2 = a12 M02 - a02 M12 (both vanish on the solution).
  Eigen::Matrix3d D1, D2;
  D1 << a12, -a12 * c01, 0.0,            //
      -a12 * c01, a12 - a01, a01 * c12,  //
      0.0, a01 * c12, -a01;
  D2 << a12, 0.0, -a12 * c02,  //
      0.0, -a02, a02 * c12,    //
      -a12 * c02, a02 * c12, a12 - a02;

  // det(D1 + g D2) = k3 g^3 + k2 g^2 + k1 g + k0, expanded column by column.
  const Eigen::Vector3d p0 = D1.col(0), p1 = D1.col(1), p2 = D1.col(2);
  const Eigen::Vector3d q0 = D2.col(0), q1 = D2.col(1), q2 = D2.col(2);
  const double k3 = detail::triple(q0, q1, q2);
  const double k2 = detail::triple(p0, q1, q2) + detail::triple(q0, p1, q2) + detail::triple(q0, q1, p2);
  const double k1 = detail::triple(q0, p1, p2) + detail::triple(p0, q1, p2) + detail::triple(p0, p1, q2);
  const double k0 = detail::triple(p0, p1, p2);

  Eigen::Matrix3d D0;
  const double kmax = std::max(std::max(std::abs(k0), std::abs(k1)), std::max(std::abs(k2), std::abs(k3)));
  if (!(kmax > 0.0)) return 0;
  if (std::abs(k3) > 1e-12 * kmax) {
    const double g = detail::cubic_largest_root(k2 / k3, k1 / k3, k0 / k3);
    D0 = D1 + g * D2;
  } else {
    D0 = D2;  // the root at infinity: D2 itself is degenerate
  }

  // D0 = E diag(s1, s2, 0) E^T; it is a pair of real lines iff s1 s2 < 0.
  const Eigen::Vector3d e3 = detail::null_vector_sym3(D0);
  const double tr = D0.trace();
  const double minors = D0(0, 0) * D0(1, 1) - D0(0, 1) * D0(0, 1) + D0(0, 0) * D0(2, 2) - D0(0, 2) * D0(0, 2) +
                        D0(1, 1) * D0(2, 2) - D0(1, 2) * D0(1, 2);
  if (!(minors < 0.0)) return 0;
  const double disc = std::sqrt(std::max(0.0, 0.25 * tr * tr - minors));
  const double s1 = 0.5 * tr + (tr >= 0.0 ? disc : -disc);  // larger magnitude eigenvalue first
  const double s2 = minors / s1;
  const Eigen::Vector3d e1 = detail::null_vector_sym3(D0 - s1 * Eigen::Matrix3d::Identity());
  const Eigen::Vector3d e2 = e3.cross(e1);
  const double s = std::sqrt(-s2 / s1);

  // X frame for recovering R from three camera-frame points.
  Eigen::Matrix3d Xm;
  Xm.col(0) = d01;
  Xm.col(1) = d02;
  Xm.col(2) = nX;
  const Eigen::Matrix3d Xinv = Xm.inverse();

  int found = 0;
  for (int sign = -1; sign <= 1; sign += 2) {
    // Line n . L = 0 with n = e1 + sign s e2; L = l2 (w0 tau + w1, tau, 1).
    const Eigen::Vector3d n = e1 + (sign * s) * e2;
    if (std::abs(n(0)) < 1e-12 * n.lpNorm<Eigen::Infinity>()) continue;
    const double w0 = -n(1) / n(0), w1 = -n(2) / n(0);
    const Eigen::Vector3d u(w0, 1.0, 0.0), v(w1, 0.0, 1.0);
    // Intersect with D1 (a non-degenerate conic of the pencil): A tau^2 + 2 B tau + C = 0.
    const Eigen::Vector3d D1u = D1 * u;
    const double A = u.dot(D1u), B = v.dot(D1u), C = v.dot(D1 * v);
    double taus[2];
    int ntau = 0;
    if (std::abs(A) > 1e-14 * (std::abs(B) + std::abs(C))) {
      const double dq = B * B - A * C;
      if (dq < 0.0) continue;
      const double sq = std::sqrt(dq);
      // Numerically stable pair of roots.
      const double qq = -(B + (B >= 0.0 ? sq : -sq));
      taus[ntau++] = qq / A;
      if (qq != 0.0) taus[ntau++] = C / qq;
    } else if (B != 0.0) {
      taus[ntau++] = -C / (2.0 * B);
    }
    for (int k = 0; k < ntau; ++k) {
      const double tau = taus[k];
      if (!(tau > 0.0)) continue;
      const double den = tau * (tau - 2.0 * c12) + 1.0;
      if (!(den > 0.0)) continue;
      double l2 = std::sqrt(a12 / den);
      double l1 = tau * l2;
      double l0 = (w0 * tau + w1) * l2;
      if (!(l0 > 0.0)) continue;

      // Gauss-Newton on the three distance equations (the linear/quadratic steps lose a few digits); the
      // Jacobian [a b 0; c 0 d; 0 e f] (halved) is solved in closed form.
      const double tol = 1e-13 * (a01 + a02 + a12);
      for (int it = 0; it < 3; ++it) {
        const double r0 = l0 * l0 + l1 * l1 - 2.0 * c01 * l0 * l1 - a01;
        const double r1 = l0 * l0 + l2 * l2 - 2.0 * c02 * l0 * l2 - a02;
        const double r2 = l1 * l1 + l2 * l2 - 2.0 * c12 * l1 * l2 - a12;
        if (std::abs(r0) + std::abs(r1) + std::abs(r2) < tol) break;
        const double ja = l0 - c01 * l1, jb = l1 - c01 * l0, jc = l0 - c02 * l2, jd = l2 - c02 * l0;
        const double je = l1 - c12 * l2, jf = l2 - c12 * l1;
        const double det = -(ja * jd * je + jb * jc * jf);
        if (!(std::abs(det) > 1e-300)) break;
        const double inv = 0.5 / det;
        l0 -= (-jd * je * r0 - jb * jf * r1 + jb * jd * r2) * inv;
        l1 -= (-jc * jf * r0 + ja * jf * r1 - ja * jd * r2) * inv;
        l2 -= (jc * je * r0 - ja * je * r1 - jb * jc * r2) * inv;
      }
      if (!(l0 > 0.0 && l1 > 0.0 && l2 > 0.0)) continue;

      const Eigen::Vector3d Y0 = l0 * y0, Y1 = l1 * y1, Y2 = l2 * y2;
      Eigen::Matrix3d Ym;
      Ym.col(0) = Y0 - Y1;
      Ym.col(1) = Y0 - Y2;
      Ym.col(2) = Ym.col(0).cross(Ym.col(1));
      const Eigen::Matrix3d R = Ym * Xinv;
      const Eigen::Vector3d t = Y0 - R * X0;
      if (!R.allFinite() || !t.allFinite()) continue;
      poses->emplace_back(R, t);
      ++found;
    }
  }
  return found;
}

}  // namespace t2a::geometry
