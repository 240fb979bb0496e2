#include <track2act/geometry/p3p.hpp>

#include <gtest/gtest.h>

#include <random>

#include "../test_random.hpp"

namespace {

using namespace t2a::geometry;

struct Triple {
  std::array<Eigen::Vector3d, 3> bearings, points;
  Se3d truth;
};

Triple random_triple(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  Triple t;
  const Eigen::Vector3d shift = t2a_test::draw3(U, rng) * 0.5;  // drawn first, as g++ did (test_random.hpp)
  t.truth = Se3d(so3_exp<double>(t2a_test::draw3(U, rng) * 3.0), shift);
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d Xc =
        t2a_test::draw3(U, rng).cwiseProduct(Eigen::Vector3d(0.6, 0.6, 1.0)) + Eigen::Vector3d(0.0, 0.0, 1.5);
    t.points[i] = t.truth.inverse() * Xc;
    t.bearings[i] = Xc.normalized();
  }
  return t;
}

TEST(P3p, RecoversTheTruePoseOnExactData) {
  std::mt19937_64 rng(1);
  std::vector<Se3d> poses;
  poses.reserve(4);
  int total = 0;
  for (int k = 0; k < 5000; ++k) {
    const Triple t = random_triple(rng);
    poses.clear();
    const int n = p3p(t.bearings, t.points, &poses);
    ASSERT_GE(n, 1);
    ASSERT_LE(n, 4);
    ASSERT_EQ(static_cast<int>(poses.size()), n);
    total += n;
    double best = 1e9;
    for (const Se3d& P : poses) {
      best =
          std::min(best, (P.rotation() - t.truth.rotation()).norm() + (P.translation() - t.truth.translation()).norm());
      // Every candidate explains the three correspondences with positive depth.
      for (int i = 0; i < 3; ++i) {
        const Eigen::Vector3d Y = P * t.points[i];
        EXPECT_GT(Y.z(), 0.0);
        EXPECT_LT((Y.normalized() - t.bearings[i]).norm(), 1e-7);
      }
      EXPECT_LT((P.rotation().transpose() * P.rotation() - Eigen::Matrix3d::Identity()).norm(), 1e-7);
    }
    EXPECT_LT(best, 1e-7) << "problem " << k;
  }
  EXPECT_GT(total, 5000);  // more than one candidate on average, as P3P should
}

TEST(P3p, AcceptsBearingsOfAnyLength) {
  std::mt19937_64 rng(2);
  Triple t = random_triple(rng);
  for (auto& b : t.bearings) b *= 7.5;
  std::vector<Se3d> poses;
  ASSERT_GE(p3p(t.bearings, t.points, &poses), 1);
  double best = 1e9;
  for (const Se3d& P : poses) best = std::min(best, (P.matrix() - t.truth.matrix()).norm());
  EXPECT_LT(best, 1e-7);
}

TEST(P3p, DegenerateTriplesGiveNoPose) {
  std::vector<Se3d> poses;
  const std::array<Eigen::Vector3d, 3> b{Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.1, 0, 1).normalized(),
                                         Eigen::Vector3d(0.2, 0, 1).normalized()};
  // Collinear object points.
  EXPECT_EQ(p3p(b, {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, 1), Eigen::Vector3d(2, 0, 1)}, &poses), 0);
  // Coincident object points.
  EXPECT_EQ(p3p(b, {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 1, 1)}, &poses), 0);
  // NaN.
  EXPECT_EQ(p3p(b, {Eigen::Vector3d(0, 0, std::nan("")), Eigen::Vector3d(0, 1, 1), Eigen::Vector3d(1, 1, 1)}, &poses),
            0);
  EXPECT_TRUE(poses.empty());
}

TEST(P3p, DoesNotAllocateWithReservedCapacity) {
  std::mt19937_64 rng(4);
  std::vector<Se3d> poses;
  poses.reserve(4);
  const Se3d* data = poses.data();
  for (int k = 0; k < 100; ++k) {
    poses.clear();
    const Triple t = random_triple(rng);
    p3p(t.bearings, t.points, &poses);
    EXPECT_EQ(poses.data(), data);
  }
}

}  // namespace
