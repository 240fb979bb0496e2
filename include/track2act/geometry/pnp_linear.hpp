// Non-minimal PnP solvers for initialisation and small N: pnp_dlt() (DLT on Hartley-normalised points, >= 6
// non-coplanar points), pnp_planar() (IPPE-style, Collins and Bartoli 2014: homography, then the two poses
// that fit its Jacobian at the centroid) and pnp_linear(), which picks by the shape of the point cloud.
// Convention: bearings x_i (camera frame, z > 0) and object points X_i with x_i ~ R X_i + t. Poses are appended.
#pragma once

#include <track2act/geometry/se3.hpp>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

namespace t2a::geometry {

// Centroid, covariance eigen-decomposition and RMS radius of a point set: the shape tests all solvers share.
struct PointCloudShape {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Vector3d eigenvalues = Eigen::Vector3d::Zero();  // of the covariance, ascending
  Eigen::Matrix3d eigenvectors = Eigen::Matrix3d::Identity();
  double rms_radius = 0.0;

  // sqrt(smallest / largest eigenvalue): 0 for coplanar points.
  double flatness() const {
    return eigenvalues(2) > 0.0 ? std::sqrt(std::max(0.0, eigenvalues(0)) / eigenvalues(2)) : 0.0;
  }
  // sqrt(middle / largest eigenvalue): 0 for collinear points.
  double thinness() const {
    return eigenvalues(2) > 0.0 ? std::sqrt(std::max(0.0, eigenvalues(1)) / eigenvalues(2)) : 0.0;
  }
};

inline PointCloudShape point_cloud_shape(const std::vector<Eigen::Vector3d>& points) {
  PointCloudShape shape;
  if (points.empty()) return shape;
  for (const auto& p : points) shape.centroid += p;
  shape.centroid /= static_cast<double>(points.size());
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector3d d = p - shape.centroid;
    C.noalias() += d * d.transpose();
  }
  C /= static_cast<double>(points.size());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
  shape.eigenvalues = es.eigenvalues();
  shape.eigenvectors = es.eigenvectors();
  shape.rms_radius = std::sqrt(std::max(0.0, C.trace()));
  return shape;
}

namespace detail {

// The unit vector x minimising x^T S x for a symmetric positive semi-definite N x N matrix S: the eigenvector of
// its smallest eigenvalue, here V's last column of the SVD S = V diag(s) V^T (singular values in decreasing order).
// Two-sided Jacobi is as accurate as SelfAdjointEigenSolver on these small matrices and, at fixed sizes, far
// lighter to compile: the two eigensolvers this header used cost every file that includes it about 11 s of g++
// time before any code generation.
template <int N>
Eigen::Matrix<double, N, 1> smallest_eigenvector(const Eigen::Matrix<double, N, N>& S) {
  const Eigen::JacobiSVD<Eigen::Matrix<double, N, N>> svd(S, Eigen::ComputeFullV);
  return svd.matrixV().col(N - 1);
}

// Translation minimising the algebraic error u (RX + t)_z - (RX + t)_x = 0 (and likewise v) for fixed R.
inline bool pnp_translation_for_rotation(const std::vector<Eigen::Vector3d>& bearings,
                                         const std::vector<Eigen::Vector3d>& points, const Eigen::Matrix3d& R,
                                         Eigen::Vector3d* t) {
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < points.size(); ++i) {
    const double u = bearings[i].x() / bearings[i].z(), v = bearings[i].y() / bearings[i].z();
    const Eigen::Vector3d p = R * points[i];
    const Eigen::Vector3d ru(1.0, 0.0, -u), rv(0.0, 1.0, -v);
    A.noalias() += ru * ru.transpose() + rv * rv.transpose();
    b += ru * (u * p.z() - p.x()) + rv * (v * p.z() - p.y());
  }
  *t = A.ldlt().solve(b);
  return t->allFinite();
}

}  // namespace detail

// DLT: the 3x4 projection matrix from >= 6 non-coplanar points, projected onto [R | t]. Appends at most one pose.
inline int pnp_dlt(const std::vector<Eigen::Vector3d>& bearings, const std::vector<Eigen::Vector3d>& points,
                   std::vector<Se3d>* poses) {
  const std::size_t n = points.size();
  if (n < 6 || bearings.size() != n) return 0;
  const PointCloudShape shape = point_cloud_shape(points);
  if (!(shape.rms_radius > 0.0) || shape.flatness() < 1e-6) return 0;
  const double scale = shape.rms_radius;
  using Matrix12 = Eigen::Matrix<double, 12, 12>;
  Matrix12 AtA = Matrix12::Zero();
  Eigen::Matrix<double, 12, 1> ra, rb;
  for (std::size_t i = 0; i < n; ++i) {
    if (!(bearings[i].z() > 0.0)) return 0;
    const Eigen::Vector3d X = (points[i] - shape.centroid) / scale;
    const double u = bearings[i].x() / bearings[i].z(), v = bearings[i].y() / bearings[i].z();
    ra << X.x(), X.y(), X.z(), 1.0, 0.0, 0.0, 0.0, 0.0, -u * X.x(), -u * X.y(), -u * X.z(), -u;
    rb << 0.0, 0.0, 0.0, 0.0, X.x(), X.y(), X.z(), 1.0, -v * X.x(), -v * X.y(), -v * X.z(), -v;
    AtA.noalias() += ra * ra.transpose() + rb * rb.transpose();
  }
  const Eigen::Matrix<double, 12, 1> p = detail::smallest_eigenvector<12>(AtA);
  Eigen::Matrix3d M;
  M << p(0), p(1), p(2), p(4), p(5), p(6), p(8), p(9), p(10);
  Eigen::Vector3d m4(p(3), p(7), p(11));
  if (M.determinant() < 0.0) {
    M = -M;
    m4 = -m4;
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d R = svd.matrixU() * svd.matrixV().transpose();
  if (R.determinant() < 0.0) return 0;
  const double s = svd.singularValues().mean();
  if (!(s > 0.0)) return 0;
  // Normalised frame: X_cam / scale = R Xn + m4 / s with Xn = (X - c) / scale.
  const Eigen::Vector3d t = scale * (m4 / s) - R * shape.centroid;
  if (!R.allFinite() || !t.allFinite()) return 0;
  poses->emplace_back(R, t);
  return 1;
}

// Planar scenes (>= 4 coplanar points, not collinear): both IPPE poses, translation re-fitted over all points.
// The points need only be close to a plane; the plane is the least-squares one.
inline int pnp_planar(const std::vector<Eigen::Vector3d>& bearings, const std::vector<Eigen::Vector3d>& points,
                      std::vector<Se3d>* poses) {
  const std::size_t n = points.size();
  if (n < 4 || bearings.size() != n) return 0;
  const PointCloudShape shape = point_cloud_shape(points);
  if (!(shape.rms_radius > 0.0) || shape.thinness() < 1e-6) return 0;
  // Plane frame: rows = largest, middle principal axes and the normal (right-handed).
  Eigen::Matrix3d Rp;
  Rp.row(0) = shape.eigenvectors.col(2).transpose();
  Rp.row(1) = shape.eigenvectors.col(1).transpose();
  Rp.row(2) = shape.eigenvectors.col(2).cross(shape.eigenvectors.col(1)).transpose();
  const double qs = 1.0 / shape.rms_radius;

  // Image normalisation (Hartley).
  Eigen::Vector2d mu = Eigen::Vector2d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    if (!(bearings[i].z() > 0.0)) return 0;
    mu += bearings[i].head<2>() / bearings[i].z();
  }
  mu /= static_cast<double>(n);
  double spread = 0.0;
  for (std::size_t i = 0; i < n; ++i) spread += (bearings[i].head<2>() / bearings[i].z() - mu).norm();
  spread /= static_cast<double>(n);
  const double us = spread > 0.0 ? 1.0 / spread : 1.0;

  using Matrix9 = Eigen::Matrix<double, 9, 9>;
  Matrix9 AtA = Matrix9::Zero();
  Eigen::Matrix<double, 9, 1> ra, rb;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d q = Rp * (points[i] - shape.centroid) * qs;
    const Eigen::Vector2d x = (bearings[i].head<2>() / bearings[i].z() - mu) * us;
    ra << q.x(), q.y(), 1.0, 0.0, 0.0, 0.0, -x.x() * q.x(), -x.x() * q.y(), -x.x();
    rb << 0.0, 0.0, 0.0, q.x(), q.y(), 1.0, -x.y() * q.x(), -x.y() * q.y(), -x.y();
    AtA.noalias() += ra * ra.transpose() + rb * rb.transpose();
  }
  const Eigen::Matrix<double, 9, 1> h = detail::smallest_eigenvector<9>(AtA);
  Eigen::Matrix3d Hn;
  Hn << h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7), h(8);
  // Undo both normalisations: H maps metric plane coordinates (centroid at 0) to normalised image points.
  Eigen::Matrix3d Tu_inv;
  Tu_inv << 1.0 / us, 0.0, mu.x(), 0.0, 1.0 / us, mu.y(), 0.0, 0.0, 1.0;
  const Eigen::Matrix3d H = Tu_inv * Hn * Eigen::Vector3d(qs, qs, 1.0).asDiagonal();
  if (!(std::abs(H(2, 2)) > 0.0)) return 0;
  const Eigen::Vector2d v0(H(0, 2) / H(2, 2), H(1, 2) / H(2, 2));  // image of the centroid
  Eigen::Matrix2d J;
  J << H(0, 0) - H(2, 0) * v0.x(), H(0, 1) - H(2, 1) * v0.x(),  //
      H(1, 0) - H(2, 0) * v0.y(), H(1, 1) - H(2, 1) * v0.y();
  J /= H(2, 2);

  // J = (1/d) [I | -v0] R(:, 0:2). With Rv = [a b that], that = (v0, 1)/|(v0, 1)|, the top 2x2 block of
  // Rv^T R(:, 0:2) is d B^-1 J, B = [I | -v0] [a b]; its largest singular value is 1.
  const Eigen::Vector3d that = Eigen::Vector3d(v0.x(), v0.y(), 1.0).normalized();
  const Eigen::Vector3d a =
      (std::abs(that.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY()).cross(that).normalized();
  const Eigen::Vector3d b = that.cross(a);
  Eigen::Matrix3d Rv;
  Rv.col(0) = a;
  Rv.col(1) = b;
  Rv.col(2) = that;
  Eigen::Matrix2d B;
  B << a.x() - v0.x() * a.z(), b.x() - v0.x() * b.z(),  //
      a.y() - v0.y() * a.z(), b.y() - v0.y() * b.z();
  const Eigen::Matrix2d A = B.inverse() * J;
  const double f2 = A.squaredNorm(), det = A.determinant();
  const double smax = std::sqrt(0.5 * (f2 + std::sqrt(std::max(0.0, f2 * f2 - 4.0 * det * det))));
  if (!(smax > 0.0) || !std::isfinite(smax)) return 0;
  const Eigen::Matrix2d C = A / smax;
  const Eigen::Matrix2d Mb = Eigen::Matrix2d::Identity() - C.transpose() * C;
  const double b0 = std::sqrt(std::max(0.0, Mb(0, 0)));
  double b1 = std::sqrt(std::max(0.0, Mb(1, 1)));
  if (Mb(0, 1) < 0.0) b1 = -b1;

  int found = 0;
  for (int sign = -1; sign <= 1; sign += 2) {
    Eigen::Matrix3d Rc;
    Rc.col(0) = Eigen::Vector3d(C(0, 0), C(1, 0), sign * b0);
    Rc.col(1) = Eigen::Vector3d(C(0, 1), C(1, 1), sign * b1);
    Rc.col(2) = Rc.col(0).cross(Rc.col(1));
    const Eigen::Matrix3d R = so3_normalize<double>(Rv * Rc * Rp);
    Eigen::Vector3d t;
    if (!detail::pnp_translation_for_rotation(bearings, points, R, &t)) continue;
    if (!R.allFinite()) continue;
    poses->emplace_back(R, t);
    ++found;
  }
  return found;
}

// Picks the solver by the shape of the points: planar (flatness < 0.02), general, or both when in between.
// The caller chooses among the candidates (e.g. by reprojection error after refine_pnp).
inline int pnp_linear(const std::vector<Eigen::Vector3d>& bearings, const std::vector<Eigen::Vector3d>& points,
                      std::vector<Se3d>* poses) {
  const PointCloudShape shape = point_cloud_shape(points);
  const double flat = shape.flatness();
  int found = 0;
  if (flat < 0.2) found += pnp_planar(bearings, points, poses);
  if (flat >= 0.02) found += pnp_dlt(bearings, points, poses);
  return found;
}

}  // namespace t2a::geometry
