// SO(3)/SE(3) helpers: hat/vee, exp/log (with small-angle and near-pi branches), left/right Jacobians,
// the rigid transform `Se3<Scalar>` (composition, inverse, action, adjoint, interpolation).
// Convention: a pose maps object/world to camera, X_cam = R X + t (so pixels are x ~ K (R X + t)).
// Storage: rotation matrix R (3x3) and translation t. Tangent order (v, w): translation part first,
// rotation part second (as Sophus); exp(xi) = [exp(w^), V(w) v]. Scalar is a template parameter so
// ceres::Jet works: only +,-,*,/, sqrt, sin, cos, atan2 and comparisons are used.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cmath>

namespace t2a::geometry {

template <typename Scalar>
using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
template <typename Scalar>
using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
template <typename Scalar>
using Vector6 = Eigen::Matrix<Scalar, 6, 1>;
template <typename Scalar>
using Matrix6 = Eigen::Matrix<Scalar, 6, 6>;

// Skew-symmetric matrix w^ such that hat(w) * x == w.cross(x).
template <typename Scalar>
Matrix3<Scalar> hat(const Vector3<Scalar>& w) {
  Matrix3<Scalar> m;
  const Scalar zero(0);
  m << zero, -w.z(), w.y(),  //
      w.z(), zero, -w.x(),   //
      -w.y(), w.x(), zero;
  return m;
}

// Inverse of hat (reads the skew part; the symmetric part is ignored).
template <typename Scalar>
Vector3<Scalar> vee(const Matrix3<Scalar>& m) {
  return Vector3<Scalar>(m(2, 1) - m(1, 2), m(0, 2) - m(2, 0), m(1, 0) - m(0, 1)) * Scalar(0.5);
}

namespace detail {
// Below this squared angle exp/log/Jacobians switch to Taylor series (error well under 1e-16 there).
inline constexpr double kSmallAngle2 = 1e-10;
// Above this angle log() reads the axis from the symmetric part of R instead of its skew part.
inline constexpr double kNearPi = 3.14159265358979323846 - 1e-3;
}  // namespace detail

// Rodrigues: rotation by |w| about w/|w|.
template <typename Scalar>
Matrix3<Scalar> so3_exp(const Vector3<Scalar>& w) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  const Scalar theta2 = w.squaredNorm();
  const Matrix3<Scalar> W = hat(w);
  Scalar a, b;  // sin(theta)/theta, (1 - cos(theta))/theta^2
  if (theta2 < Scalar(detail::kSmallAngle2)) {
    a = Scalar(1) - theta2 / Scalar(6);
    b = Scalar(0.5) - theta2 / Scalar(24);
  } else {
    const Scalar theta = sqrt(theta2);
    a = sin(theta) / theta;
    b = (Scalar(1) - cos(theta)) / theta2;
  }
  return Matrix3<Scalar>::Identity() + a * W + b * (W * W);
}

// Rotation vector of R, angle in [0, pi]. R must be a rotation (orthonormal, det +1).
template <typename Scalar>
Vector3<Scalar> so3_log(const Matrix3<Scalar>& R) {
  using std::atan2;
  using std::sqrt;
  const Vector3<Scalar> s = vee(R);  // sin(theta) * axis
  Scalar c = (R.trace() - Scalar(1)) * Scalar(0.5);
  if (c > Scalar(1)) c = Scalar(1);
  if (c < Scalar(-1)) c = Scalar(-1);
  const Scalar s2 = s.squaredNorm();
  if (s2 < Scalar(detail::kSmallAngle2) && c > Scalar(0)) {
    // theta / sin(theta) = 1 + theta^2 / 6 + ..., theta^2 ~ |s|^2 here.
    return s * (Scalar(1) + s2 / Scalar(6));
  }
  const Scalar sin_theta = sqrt(s2);
  const Scalar theta = atan2(sin_theta, c);
  if (theta < Scalar(detail::kNearPi)) return s * (theta / sin_theta);
  // Near pi the skew part vanishes; the symmetric part is cos(theta) I + (1 - cos(theta)) a a^T.
  const Matrix3<Scalar> B = (R + R.transpose()) * Scalar(0.5) - c * Matrix3<Scalar>::Identity();
  int k = 0;
  if (B(1, 1) > B(k, k)) k = 1;
  if (B(2, 2) > B(k, k)) k = 2;
  Vector3<Scalar> axis = B.col(k);
  axis /= sqrt(axis.squaredNorm());
  if (axis.dot(s) < Scalar(0)) axis = -axis;  // the skew part still carries the sign
  return axis * theta;
}

// Left Jacobian J_l(w) = V(w): exp(w + d) ~= exp(J_l(w) d) exp(w); also the translation map of SE(3) exp.
template <typename Scalar>
Matrix3<Scalar> so3_left_jacobian(const Vector3<Scalar>& w) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  const Scalar theta2 = w.squaredNorm();
  const Matrix3<Scalar> W = hat(w);
  Scalar b, c;  // (1 - cos)/theta^2, (theta - sin)/theta^3
  if (theta2 < Scalar(detail::kSmallAngle2)) {
    b = Scalar(0.5) - theta2 / Scalar(24);
    c = Scalar(1.0 / 6.0) - theta2 / Scalar(120);
  } else {
    const Scalar theta = sqrt(theta2);
    b = (Scalar(1) - cos(theta)) / theta2;
    c = (theta - sin(theta)) / (theta2 * theta);
  }
  return Matrix3<Scalar>::Identity() + b * W + c * (W * W);
}

// Inverse of the left Jacobian (defined for |w| < 2 pi).
template <typename Scalar>
Matrix3<Scalar> so3_left_jacobian_inverse(const Vector3<Scalar>& w) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  const Scalar theta2 = w.squaredNorm();
  const Matrix3<Scalar> W = hat(w);
  Scalar d;  // 1/theta^2 - cot(theta/2) / (2 theta)
  if (theta2 < Scalar(detail::kSmallAngle2)) {
    d = Scalar(1.0 / 12.0) + theta2 / Scalar(720);
  } else {
    const Scalar theta = sqrt(theta2);
    const Scalar half = theta * Scalar(0.5);
    d = Scalar(1) / theta2 - cos(half) / (Scalar(2) * theta * sin(half));
  }
  return Matrix3<Scalar>::Identity() - Scalar(0.5) * W + d * (W * W);
}

// Right Jacobian J_r(w) = J_l(-w): exp(w + d) ~= exp(w) exp(J_r(w) d).
template <typename Scalar>
Matrix3<Scalar> so3_right_jacobian(const Vector3<Scalar>& w) {
  return so3_left_jacobian<Scalar>(-w);
}

// Projects a near-rotation matrix (drifted by round-off, or a float cast) back onto SO(3).
template <typename Scalar>
Matrix3<Scalar> so3_normalize(const Matrix3<Scalar>& R) {
  // Gram-Schmidt on the columns: cheap, keeps the first column's direction, works for Jets.
  using std::sqrt;
  Vector3<Scalar> x = R.col(0);
  x /= sqrt(x.squaredNorm());
  Vector3<Scalar> y = R.col(1) - x * x.dot(R.col(1));
  y /= sqrt(y.squaredNorm());
  Matrix3<Scalar> out;
  out.col(0) = x;
  out.col(1) = y;
  out.col(2) = x.cross(y);
  return out;
}

// Rigid transform X -> R X + t.
template <typename Scalar>
class Se3 {
 public:
  using Tangent = Vector6<Scalar>;  // (v, w)

  Se3() : R_(Matrix3<Scalar>::Identity()), t_(Vector3<Scalar>::Zero()) {}
  Se3(const Matrix3<Scalar>& R, const Vector3<Scalar>& t) : R_(R), t_(t) {}

  static Se3 identity() { return Se3(); }

  // exp of a tangent vector (v, w).
  static Se3 exp(const Tangent& xi) {
    const Vector3<Scalar> v = xi.template head<3>();
    const Vector3<Scalar> w = xi.template tail<3>();
    return Se3(so3_exp<Scalar>(w), so3_left_jacobian<Scalar>(w) * v);
  }

  // Tangent vector (v, w) with exp(log(T)) == T; rotation angle in [0, pi].
  Tangent log() const {
    const Vector3<Scalar> w = so3_log<Scalar>(R_);
    Tangent xi;
    xi.template head<3>() = so3_left_jacobian_inverse<Scalar>(w) * t_;
    xi.template tail<3>() = w;
    return xi;
  }

  const Matrix3<Scalar>& rotation() const { return R_; }
  const Vector3<Scalar>& translation() const { return t_; }
  Matrix3<Scalar>& rotation() { return R_; }
  Vector3<Scalar>& translation() { return t_; }

  Eigen::Matrix<Scalar, 4, 4> matrix() const {
    Eigen::Matrix<Scalar, 4, 4> m = Eigen::Matrix<Scalar, 4, 4>::Identity();
    m.template topLeftCorner<3, 3>() = R_;
    m.template topRightCorner<3, 1>() = t_;
    return m;
  }

  // Conversions for Eigen users (the robot interface and the plan hold poses as Eigen::Isometry3d, t2a::Pose).
  Eigen::Transform<Scalar, 3, Eigen::Isometry> isometry() const {
    Eigen::Transform<Scalar, 3, Eigen::Isometry> T = Eigen::Transform<Scalar, 3, Eigen::Isometry>::Identity();
    T.linear() = R_;
    T.translation() = t_;
    return T;
  }
  // From an isometry; its linear part is taken as the rotation (re-orthonormalise first if it may have drifted).
  static Se3 from_isometry(const Eigen::Transform<Scalar, 3, Eigen::Isometry>& T) {
    return Se3(T.linear(), T.translation());
  }

  Se3 inverse() const {
    const Matrix3<Scalar> Rt = R_.transpose();
    return Se3(Rt, -(Rt * t_));
  }

  Se3 operator*(const Se3& other) const { return Se3(R_ * other.R_, R_ * other.t_ + t_); }
  Vector3<Scalar> operator*(const Vector3<Scalar>& X) const { return R_ * X + t_; }

  // Adjoint in (v, w) order: T exp(xi) T^-1 == exp(Ad_T xi).
  Matrix6<Scalar> adjoint() const {
    Matrix6<Scalar> ad;
    ad.template topLeftCorner<3, 3>() = R_;
    ad.template topRightCorner<3, 3>() = hat<Scalar>(t_) * R_;
    ad.template bottomLeftCorner<3, 3>().setZero();
    ad.template bottomRightCorner<3, 3>() = R_;
    return ad;
  }

  // d(exp(xi) T X)/d xi at xi = 0 (left perturbation), 3x6 in (v, w) order: [I, -(T X)^].
  Eigen::Matrix<Scalar, 3, 6> action_jacobian(const Vector3<Scalar>& X) const {
    Eigen::Matrix<Scalar, 3, 6> J;
    J.template leftCols<3>().setIdentity();
    J.template rightCols<3>() = -hat<Scalar>(R_ * X + t_);
    return J;
  }

  template <typename Other>
  Se3<Other> cast() const {
    return Se3<Other>(R_.template cast<Other>(), t_.template cast<Other>());
  }

  // Re-orthonormalises R (after many compositions, or after a float cast).
  void normalize() { R_ = so3_normalize<Scalar>(R_); }

 private:
  Matrix3<Scalar> R_;
  Vector3<Scalar> t_;
};

using Se3d = Se3<double>;
using Se3f = Se3<float>;

// Geodesic interpolation a * exp(s * log(a^-1 b)): s = 0 gives a, s = 1 gives b.
template <typename Scalar>
Se3<Scalar> interpolate(const Se3<Scalar>& a, const Se3<Scalar>& b, Scalar s) {
  const typename Se3<Scalar>::Tangent xi = (a.inverse() * b).log();
  return a * Se3<Scalar>::exp(xi * s);
}

// Rotation angle of R_a^T R_b in radians (in [0, pi]): the usual rotation error between two poses.
template <typename Scalar>
Scalar rotation_angle_between(const Matrix3<Scalar>& Ra, const Matrix3<Scalar>& Rb) {
  using std::atan2;
  using std::sqrt;
  const Matrix3<Scalar> D = Ra.transpose() * Rb;
  // atan2 of the skew and trace parts stays accurate at small angles where acos would not.
  const Scalar s = sqrt(vee<Scalar>(D).squaredNorm());
  const Scalar c = (D.trace() - Scalar(1)) * Scalar(0.5);
  return atan2(s, c);
}

}  // namespace t2a::geometry
