// SE(3) for Ceres 2.1: a 7-number parameter block [qx, qy, qz, qw, tx, ty, tz] (Eigen's quaternion
// storage order, then translation) with the ceres::Manifold x [+] (v, w) = x * exp(v, w) (right
// perturbation, tangent order (v, w) as in se3.hpp), and helpers between blocks and Se3.
#pragma once

#include <track2act/geometry/se3.hpp>

#include <ceres/manifold.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace t2a::geometry {

constexpr int kSe3BlockSize = 7;

inline void se3_to_block(const Se3d& T, double* block) {
  const Eigen::Quaterniond q(T.rotation());
  block[0] = q.x(), block[1] = q.y(), block[2] = q.z(), block[3] = q.w();
  block[4] = T.translation().x(), block[5] = T.translation().y(), block[6] = T.translation().z();
}

template <typename Scalar>
Se3<Scalar> se3_from_block(const Scalar* block) {
  const Eigen::Quaternion<Scalar> q(block[3], block[0], block[1], block[2]);  // (w, x, y, z)
  return Se3<Scalar>(q.toRotationMatrix(), Vector3<Scalar>(block[4], block[5], block[6]));
}

namespace detail {

// A block as a pose with its quaternion normalised. Minus uses it, so it depends on a block only through the pose
// it stands for and its derivative along the quaternion's own direction is 0, as the analytic MinusJacobian (the
// left inverse of PlusJacobian) says; Ceres' manifold invariants check exactly that. (Plus, which the solver
// calls on blocks that are on the manifold, is left as it was, bit for bit.)
inline Se3d unit_block_pose(const double* block) {
  const Eigen::Quaterniond q = Eigen::Quaterniond(block[3], block[0], block[1], block[2]).normalized();
  return Se3d(q.toRotationMatrix(), Eigen::Vector3d(block[4], block[5], block[6]));
}

}  // namespace detail

class Se3Manifold final : public ceres::Manifold {
 public:
  int AmbientSize() const override { return 7; }
  int TangentSize() const override { return 6; }

  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override {
    const Se3d T = se3_from_block(x) * Se3d::exp(Eigen::Map<const Vector6<double>>(delta));
    se3_to_block(T, x_plus_delta);
    return true;
  }

  // d Plus(x, delta) / d delta at delta = 0 (7 x 6, row-major).
  bool PlusJacobian(const double* x, double* jacobian) const override {
    Eigen::Map<Eigen::Matrix<double, 7, 6, Eigen::RowMajor>> J(jacobian);
    J.setZero();
    const Eigen::Vector3d qv(x[0], x[1], x[2]);
    const double qw = x[3];
    // q' = q (x) [w / 2, 1]: d q'.xyz / dw = (qw I + [qv]x) / 2, d q'.w / dw = -qv^T / 2.
    J.block<3, 3>(0, 3) = 0.5 * (qw * Eigen::Matrix3d::Identity() + hat<double>(qv));
    J.block<1, 3>(3, 3) = -0.5 * qv.transpose();
    // t' = t + R v.
    J.block<3, 3>(4, 0) = Eigen::Quaterniond(qw, x[0], x[1], x[2]).toRotationMatrix();
    return true;
  }

  bool Minus(const double* y, const double* x, double* y_minus_x) const override {
    Eigen::Map<Vector6<double>> out(y_minus_x);
    out = (detail::unit_block_pose(x).inverse() * detail::unit_block_pose(y)).log();
    return true;
  }

  // d Minus(y, x) / d y at y = x (6 x 7, row-major): the left inverse of PlusJacobian.
  bool MinusJacobian(const double* x, double* jacobian) const override {
    Eigen::Map<Eigen::Matrix<double, 6, 7, Eigen::RowMajor>> J(jacobian);
    J.setZero();
    const Eigen::Vector3d qv(x[0], x[1], x[2]);
    const double qw = x[3];
    J.block<3, 3>(0, 4) = Eigen::Quaterniond(qw, x[0], x[1], x[2]).toRotationMatrix().transpose();
    J.block<3, 3>(3, 0) = 2.0 * (qw * Eigen::Matrix3d::Identity() - hat<double>(qv));
    J.block<3, 1>(3, 3) = -2.0 * qv;
    return true;
  }
};

}  // namespace t2a::geometry
