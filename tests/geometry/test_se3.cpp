// Property suite for the SO(3)/SE(3) helpers: round trips (incl. near 0 and near pi), Jacobians against
// finite differences, adjoint, interpolation endpoints, ceres::Jet compatibility.
#include <track2act/core/pose.hpp>
#include <track2act/geometry/se3.hpp>

#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "../test_random.hpp"

namespace {

using namespace t2a::geometry;
constexpr double kPi = 3.14159265358979323846;

Eigen::Vector3d random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> G(0.0, 1.0);
  return t2a_test::draw3(G, rng).normalized();
}

// Rotation vectors that exercise every branch: tiny, small, generic, close to pi and at pi.
std::vector<Eigen::Vector3d> test_rotation_vectors() {
  std::mt19937_64 rng(7);
  std::vector<Eigen::Vector3d> out;
  for (double angle :
       {0.0, 1e-12, 1e-9, 1e-6, 1e-4, 1e-2, 0.5, 1.0, 2.0, 3.0, kPi - 1e-2, kPi - 1e-4, kPi - 1e-7, kPi - 1e-10, kPi}) {
    for (int k = 0; k < 6; ++k) out.push_back(random_unit(rng) * angle);
  }
  out.push_back(Eigen::Vector3d(kPi, 0, 0));
  out.push_back(Eigen::Vector3d(0, kPi, 0));
  out.push_back(Eigen::Vector3d(0, 0, -kPi));
  return out;
}

bool same_rotation_vector(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double tol) {
  if ((a - b).norm() < tol) return true;
  // At exactly pi, w and -w are the same rotation.
  return std::abs(a.norm() - kPi) < 1e-6 && (a + b).norm() < tol;
}

TEST(So3, ExpLogRoundTripIncludingNearZeroAndNearPi) {
  for (const Eigen::Vector3d& w : test_rotation_vectors()) {
    const Eigen::Matrix3d R = so3_exp<double>(w);
    EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 1e-14) << w.transpose();
    EXPECT_NEAR(R.determinant(), 1.0, 1e-14);
    const Eigen::Vector3d back = so3_log<double>(R);
    EXPECT_LE(back.norm(), kPi + 1e-12);
    EXPECT_TRUE(same_rotation_vector(back, w, 1e-7 * (1.0 + w.norm()))) << w.transpose() << " -> " << back.transpose();
    EXPECT_LT((so3_exp<double>(back) - R).norm(), 1e-12);
  }
}

TEST(So3, LogOfAngleBeyondPiWrapsToTheShorterRotation) {
  const Eigen::Vector3d axis = Eigen::Vector3d(1, 2, 3).normalized();
  const Eigen::Vector3d w = axis * (kPi + 0.3);
  const Eigen::Vector3d back = so3_log<double>(so3_exp<double>(w));
  EXPECT_NEAR(back.norm(), kPi - 0.3, 1e-12);
  EXPECT_LT((back + axis * (kPi - 0.3)).norm(), 1e-12);
}

TEST(So3, RightJacobianMatchesFiniteDifferences) {
  const double h = 1e-7;
  for (const Eigen::Vector3d& w : test_rotation_vectors()) {
    if (w.norm() > 3.0) continue;  // J_r is singular at 2 pi; finite differences get noisy near pi
    const Eigen::Matrix3d R = so3_exp<double>(w);
    Eigen::Matrix3d numeric;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d dw = Eigen::Vector3d::Unit(k) * h;
      numeric.col(k) = so3_log<double>(R.transpose() * so3_exp<double>(Eigen::Vector3d(w + dw))) / h;
    }
    EXPECT_LT((numeric - so3_right_jacobian<double>(w)).norm(), 1e-6) << w.transpose();
  }
}

TEST(So3, LeftJacobianInverseIsTheInverse) {
  for (const Eigen::Vector3d& w : test_rotation_vectors()) {
    const Eigen::Matrix3d P = so3_left_jacobian<double>(w) * so3_left_jacobian_inverse<double>(w);
    EXPECT_LT((P - Eigen::Matrix3d::Identity()).norm(), 1e-9) << w.transpose();
  }
}

TEST(So3, NormalizeRestoresOrthonormality) {
  Eigen::Matrix3d R = so3_exp<double>(Eigen::Vector3d(0.3, -0.2, 1.1));
  R(0, 1) += 1e-4;
  R(2, 2) -= 2e-4;
  const Eigen::Matrix3d N = so3_normalize<double>(R);
  EXPECT_LT((N.transpose() * N - Eigen::Matrix3d::Identity()).norm(), 1e-14);
  EXPECT_NEAR(N.determinant(), 1.0, 1e-14);
  EXPECT_LT((N - R).norm(), 1e-3);
}

TEST(So3, AngleBetweenIsAccurateForTinyAngles) {
  const Eigen::Matrix3d A = so3_exp<double>(Eigen::Vector3d(0.1, 0.2, 0.3));
  const Eigen::Matrix3d B = A * so3_exp<double>(Eigen::Vector3d(1e-9, 0.0, 0.0));
  EXPECT_NEAR(rotation_angle_between<double>(A, B), 1e-9, 1e-15);
  EXPECT_NEAR(rotation_angle_between<double>(A, A * so3_exp<double>(Eigen::Vector3d(0, 0, 2.5))), 2.5, 1e-12);
}

Se3d random_se3(std::mt19937_64& rng, double angle) {
  std::normal_distribution<double> G(0.0, 1.0);
  const Eigen::Vector3d shift = t2a_test::draw3(G, rng);  // drawn first, as g++ did (test_random.hpp)
  return Se3d(so3_exp<double>(random_unit(rng) * angle), shift);
}

TEST(Se3, ExpLogRoundTrip) {
  std::mt19937_64 rng(11);
  for (const Eigen::Vector3d& w : test_rotation_vectors()) {
    std::normal_distribution<double> G(0.0, 1.0);
    Se3d::Tangent xi;
    xi << G(rng), G(rng), G(rng), w;
    const Se3d T = Se3d::exp(xi);
    const Se3d back = Se3d::exp(T.log());
    EXPECT_LT((back.matrix() - T.matrix()).norm(), 1e-9) << xi.transpose();
    if (w.norm() < kPi - 1e-3) {
      EXPECT_LT((T.log() - xi).norm(), 1e-9 * (1.0 + xi.norm()));
    }
  }
}

TEST(Se3, TangentOrderIsTranslationThenRotation) {
  Se3d::Tangent xi;
  xi << 1.0, 2.0, 3.0, 0.0, 0.0, 0.0;
  const Se3d T = Se3d::exp(xi);
  EXPECT_LT((T.translation() - Eigen::Vector3d(1, 2, 3)).norm(), 1e-15);
  EXPECT_LT((T.rotation() - Eigen::Matrix3d::Identity()).norm(), 1e-15);
}

TEST(Se3, InverseAndCompositionAndAction) {
  std::mt19937_64 rng(3);
  const Se3d A = random_se3(rng, 1.2), B = random_se3(rng, 2.9);
  EXPECT_LT(((A * A.inverse()).matrix() - Eigen::Matrix4d::Identity()).norm(), 1e-14);
  EXPECT_LT(((A * B).matrix() - A.matrix() * B.matrix()).norm(), 1e-14);
  const Eigen::Vector3d X(0.3, -1.0, 2.0);
  EXPECT_LT(((A * B) * X - A * (B * X)).norm(), 1e-14);
  EXPECT_LT((A.inverse() * (A * X) - X).norm(), 1e-14);
}

TEST(Se3, AdjointConjugatesTheExponential) {
  std::mt19937_64 rng(5);
  for (int k = 0; k < 20; ++k) {
    const Se3d T = random_se3(rng, 0.3 * k);
    std::normal_distribution<double> G(0.0, 0.5);
    Se3d::Tangent xi;
    xi << G(rng), G(rng), G(rng), G(rng), G(rng), G(rng);
    const Se3d lhs = T * Se3d::exp(xi) * T.inverse();
    const Se3d rhs = Se3d::exp(T.adjoint() * xi);
    EXPECT_LT((lhs.matrix() - rhs.matrix()).norm(), 1e-12);
  }
}

TEST(Se3, ActionJacobianMatchesFiniteDifferences) {
  std::mt19937_64 rng(9);
  const double h = 1e-7;
  for (int k = 0; k < 10; ++k) {
    const Se3d T = random_se3(rng, 0.3 * k);
    const Eigen::Vector3d X(0.2 * k, -0.4, 1.5);
    Eigen::Matrix<double, 3, 6> numeric;
    for (int j = 0; j < 6; ++j) {
      const Se3d::Tangent d = Se3d::Tangent::Unit(j) * h;
      numeric.col(j) = ((Se3d::exp(d) * T) * X - (Se3d::exp(-d) * T) * X) / (2 * h);
    }
    EXPECT_LT((numeric - T.action_jacobian(X)).norm(), 1e-6);
  }
}

TEST(Se3, InterpolationHitsEndpointsAndHalvesTheMotion) {
  std::mt19937_64 rng(13);
  for (int k = 0; k < 10; ++k) {
    const Se3d a = random_se3(rng, 0.3 * k), b = random_se3(rng, 0.25 * k);
    EXPECT_LT((interpolate(a, b, 0.0).matrix() - a.matrix()).norm(), 1e-12);
    EXPECT_LT((interpolate(a, b, 1.0).matrix() - b.matrix()).norm(), 1e-9);
    const Se3d mid = interpolate(a, b, 0.5);
    // The two halves are the same relative motion.
    EXPECT_LT(((a.inverse() * mid).matrix() - (mid.inverse() * b).matrix()).norm(), 1e-9);
  }
}

TEST(Se3, WorksWithCeresJets) {
  using J = ceres::Jet<double, 3>;
  for (const Eigen::Vector3d& w0 :
       {Eigen::Vector3d(0.1, -0.2, 0.3), Eigen::Vector3d(1e-8, 0, 0), Eigen::Vector3d(0.0, 2.5, 1.0)}) {
    Vector3<J> w;
    for (int k = 0; k < 3; ++k) w(k) = J(w0(k), k);
    // log(exp(w)) is the identity map, so its derivative is the identity matrix.
    const Vector3<J> back = so3_log<J>(so3_exp<J>(w));
    for (int r = 0; r < 3; ++r) {
      EXPECT_NEAR(back(r).a, w0(r), 1e-12);
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(back(r).v(c), r == c ? 1.0 : 0.0, 1e-6);
    }
    const Se3<J> T(so3_exp<J>(w), w);
    const Vector3<J> X = T.inverse() * (T * Vector3<J>(J(1.0), J(2.0), J(3.0)));
    EXPECT_NEAR(X(2).a, 3.0, 1e-12);
  }
}

}  // namespace

TEST(Se3, IsometryConversionsRoundTripAndAgreeOnPoints) {
  Vector6<double> xi;
  xi << 0.3, -0.2, 1.5, 0.4, -0.7, 1.1;
  const Se3d T = Se3d::exp(xi);
  const t2a::Pose iso = T.isometry();
  const Eigen::Vector3d X(0.1, -0.4, 2.0);
  EXPECT_LT((iso * X - (T.rotation() * X + T.translation())).norm(), 1e-15);
  const Se3d back = Se3d::from_isometry(iso);
  EXPECT_LT((back.matrix() - T.matrix()).norm(), 1e-15);
  EXPECT_LT((iso.matrix() - T.matrix()).norm(), 1e-15);
}
