// LM refinement: analytic normal equations against finite differences, SIMD and scalar paths agree,
// convergence, robustness of the losses.
#include <track2act/geometry/pnp_refine.hpp>

#include <gtest/gtest.h>

#include "pnp_problems.hpp"

namespace {

using namespace t2a::geometry;
using namespace t2a::geometry::testing;

PnpData data_of(const Problem& p) {
  const PinholeCamera cam = test_camera();
  PnpData d;
  d.resize(p.points.size());
  d.fx = cam.fx;
  d.fy = cam.fy * 1.1;  // distinct fx, fy so a swapped scale would show
  for (std::size_t i = 0; i < p.points.size(); ++i) d.set(i, p.points[i], cam.normalize(p.pixels[i]));
  return d;
}

template <typename Loss>
void check_gradient(const Loss& loss) {
  std::mt19937_64 rng(31);
  const Problem p = make_problem(rng, 37, 0.2, 1.0);  // 37: SIMD blocks plus a scalar tail
  const PnpData d = data_of(p);
  const Se3d pose = Se3d::exp(Se3d::Tangent::Constant(0.002)) * p.truth;
  Matrix6<double> H;
  Vector6<double> g;
  detail::pnp_normal_equations(d, nullptr, d.size(), pose, loss, &H, &g);
  const double h = 1e-7;
  Vector6<double> numeric;
  for (int k = 0; k < 6; ++k) {
    const Se3d::Tangent dk = Se3d::Tangent::Unit(k) * h;
    const double cp = detail::pnp_normal_equations(d, nullptr, d.size(), Se3d::exp(dk) * pose, loss, nullptr, nullptr);
    const double cm = detail::pnp_normal_equations(d, nullptr, d.size(), Se3d::exp(-dk) * pose, loss, nullptr, nullptr);
    numeric(k) = (cp - cm) / (2 * h);
  }
  // d cost / d xi = 2 J^T W r = 2 g.
  EXPECT_LT((numeric - 2.0 * g).norm(), 1e-4 * (1.0 + g.norm())) << numeric.transpose() << "\n" << 2 * g.transpose();
  EXPECT_LT((H - H.transpose()).norm(), 1e-12);
}

TEST(RefinePnp, GradientMatchesFiniteDifferencesForEveryLoss) {
  check_gradient(TrivialLoss());
  check_gradient(HuberLoss(2.0));
  check_gradient(CauchyLoss(2.0));
  check_gradient(TruncatedLoss(5.0));
}

TEST(RefinePnp, GaussNewtonMatrixMatchesNumericJacobian) {
  std::mt19937_64 rng(32);
  const Problem p = make_problem(rng, 20, 0.0, 1.0);
  const PnpData d = data_of(p);
  const Se3d pose = p.truth;
  Matrix6<double> H;
  Vector6<double> g;
  detail::pnp_normal_equations(d, nullptr, d.size(), pose, TrivialLoss(), &H, &g);
  auto residuals = [&](const Se3d& T) {
    Eigen::VectorXd r(2 * d.size());
    for (std::size_t i = 0; i < d.size(); ++i) {
      const Eigen::Vector3d q = T * d.point(i);
      r(2 * i) = d.fx * (q.x() / q.z() - d.u[i]);
      r(2 * i + 1) = d.fy * (q.y() / q.z() - d.v[i]);
    }
    return r;
  };
  Eigen::MatrixXd J(2 * d.size(), 6);
  for (int k = 0; k < 6; ++k) {
    const Se3d::Tangent dk = Se3d::Tangent::Unit(k) * 1e-7;
    J.col(k) = (residuals(Se3d::exp(dk) * pose) - residuals(Se3d::exp(-dk) * pose)) / 2e-7;
  }
  const Eigen::MatrixXd Hn = J.transpose() * J;
  EXPECT_LT((Hn - H).norm(), 1e-5 * H.norm());
  EXPECT_LT((J.transpose() * residuals(pose) - g).norm(), 1e-5 * (1.0 + g.norm()));
}

TEST(RefinePnp, SimdAndIndexedPathsAgree) {
  std::mt19937_64 rng(33);
  const Problem p = make_problem(rng, 45, 0.3, 1.0);
  const PnpData d = data_of(p);
  std::vector<std::uint32_t> all(d.size());
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = static_cast<std::uint32_t>(i);
  Matrix6<double> H1, H2;
  Vector6<double> g1, g2;
  const double c1 = detail::pnp_normal_equations(d, nullptr, d.size(), p.truth, HuberLoss(2.0), &H1, &g1);
  const double c2 = detail::pnp_normal_equations(d, all.data(), all.size(), p.truth, HuberLoss(2.0), &H2, &g2);
  EXPECT_NEAR(c1, c2, 1e-9 * c1);
  EXPECT_LT((H1 - H2).norm(), 1e-9 * H1.norm());
  EXPECT_LT((g1 - g2).norm(), 1e-9 * (1.0 + g1.norm()));
}

TEST(RefinePnp, ConvergesToTheExactPoseOnNoiseFreeData) {
  std::mt19937_64 rng(34);
  const Problem p = make_problem(rng, 50, 0.0, 0.0);
  Se3d pose = Se3d::exp((Se3d::Tangent() << 0.02, -0.01, 0.03, 0.05, -0.04, 0.03).finished()) * p.truth;
  const RefineStats stats = refine_pnp(p.points, p.pixels, test_camera(), &pose);
  EXPECT_TRUE(stats.converged);
  EXPECT_LT(stats.final_cost, 1e-12);
  EXPECT_LT(stats.final_cost, stats.initial_cost);
  EXPECT_LT(rotation_error_deg(pose, p.truth), 1e-6);
  EXPECT_LT(translation_error(pose, p.truth), 1e-8);
}

TEST(RefinePnp, RobustLossesResistOutliersThatPullLeastSquaresAway) {
  std::mt19937_64 rng(35);
  const Problem p = make_problem(rng, 200, 0.2, 1.0);
  Se3d ls = p.truth, huber = p.truth, cauchy = p.truth;
  refine_pnp(p.points, p.pixels, test_camera(), &ls, TrivialLoss());
  refine_pnp(p.points, p.pixels, test_camera(), &huber, HuberLoss(2.0));
  refine_pnp(p.points, p.pixels, test_camera(), &cauchy, CauchyLoss(2.0));
  EXPECT_GT(rotation_error_deg(ls, p.truth), 1.0);
  EXPECT_LT(rotation_error_deg(huber, p.truth), rotation_error_deg(ls, p.truth) / 2);
  EXPECT_LT(rotation_error_deg(cauchy, p.truth), 0.5);
}

TEST(RefinePnp, PointsBehindTheCameraGetNoGradientAndAPenalty) {
  PnpData d;
  d.resize(1);
  d.set(0, Eigen::Vector3d(0.0, 0.0, -1.0), Eigen::Vector2d(0.0, 0.0));
  Matrix6<double> H;
  Vector6<double> g;
  const double cost = detail::pnp_normal_equations(d, nullptr, 1, Se3d(), TrivialLoss(), &H, &g);
  EXPECT_EQ(cost, detail::kBehindCameraError2);
  EXPECT_EQ(g.norm(), 0.0);
  EXPECT_TRUE(std::isinf(d.squared_error(Se3d(), 0)));
}

template <typename Loss>
void check_simd_loss(const Loss& loss) {
  Eigen::Array<double, 8, 1> s;
  s << 0.0, 0.5, 1.0, 3.9, 4.0, 4.1, 25.0, 1e6;
  const Eigen::Array<double, 8, 1> c = loss.cost(s), w = loss.weight(s);
  for (int k = 0; k < 8; ++k) {
    EXPECT_NEAR(c(k), loss.cost(s(k)), 1e-12 * (1.0 + c(k))) << k;
    EXPECT_NEAR(w(k), loss.weight(s(k)), 1e-12) << k;
  }
  // rho'(s) is the weight: finite differences.
  for (double x : {0.3, 2.0, 9.0, 30.0}) {
    const double h = 1e-6;
    if (std::abs(x - 4.0) < 0.1 || std::abs(x - 25.0) < 0.1) continue;
    EXPECT_NEAR((loss.cost(x + h) - loss.cost(x - h)) / (2 * h), loss.weight(x), 1e-6) << x;
  }
}

TEST(RobustLoss, SimdAndScalarFormsAgreeAndWeightIsTheDerivative) {
  check_simd_loss(TrivialLoss());
  check_simd_loss(HuberLoss(2.0));
  check_simd_loss(CauchyLoss(2.0));
  check_simd_loss(TruncatedLoss(2.0));
  EXPECT_EQ(TruncatedLoss(2.0).cost(100.0), 4.0);
  EXPECT_EQ(HuberLoss(2.0).cost(9.0), 2.0 * 2.0 * 3.0 - 4.0);
}

}  // namespace
