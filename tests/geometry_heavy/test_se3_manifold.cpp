// Se3Manifold (geometry/ceres_se3.hpp) against Ceres' own manifold invariants (ceres/manifold_test_utils.h):
// Plus(x, 0) = x, Minus(x, x) = 0, Minus(Plus(x, d), x) = d, Plus(x, Minus(y, x)) = y, and the Plus / Minus
// Jacobians (and RightMultiplyByPlusJacobian) against numeric differentiation, at random poses and steps.
#include <track2act/geometry/ceres_se3.hpp>
#include <track2act/geometry/se3.hpp>

#include <ceres/manifold_test_utils.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <random>

namespace {

using t2a::geometry::Se3d;

Se3d random_pose(std::mt19937& rng, double scale) {
  std::normal_distribution<double> n(0.0, scale);
  Eigen::Matrix<double, 6, 1> xi;
  for (int i = 0; i < 6; ++i) xi[i] = n(rng);
  return Se3d::exp(xi);
}

ceres::Vector ambient(const Se3d& T) {
  ceres::Vector x(7);
  t2a::geometry::se3_to_block(T, x.data());
  return x;
}

}  // namespace

TEST(Se3Manifold, SatisfiesCeresManifoldInvariants) {
  using namespace ceres;  // the invariant matchers and the Vector type the macro names
  const t2a::geometry::Se3Manifold manifold;
  ASSERT_EQ(manifold.AmbientSize(), 7);
  ASSERT_EQ(manifold.TangentSize(), 6);
  std::mt19937 rng(17);
  for (int trial = 0; trial < 10; ++trial) {
    const Vector x = ambient(random_pose(rng, 0.8));
    // y within the tangent chart around x (rotation well below pi away), as Minus is defined there.
    const Vector y = ambient(t2a::geometry::se3_from_block<double>(x.data()) * random_pose(rng, 0.4));
    std::normal_distribution<double> n(0.0, 0.3);
    Vector delta(6);
    for (int i = 0; i < 6; ++i) delta[i] = n(rng);
    EXPECT_THAT_MANIFOLD_INVARIANTS_HOLD(manifold, x, delta, y, 1e-9);
  }
}
