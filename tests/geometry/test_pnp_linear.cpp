#include <track2act/geometry/pnp_linear.hpp>

#include <gtest/gtest.h>

#include "pnp_problems.hpp"

namespace {

using namespace t2a::geometry;
using namespace t2a::geometry::testing;

std::vector<Eigen::Vector3d> bearings_of(const Problem& p) {
  const PinholeCamera cam = test_camera();
  std::vector<Eigen::Vector3d> b;
  for (const auto& px : p.pixels) b.push_back(cam.bearing(px));
  return b;
}

double best_error(const std::vector<Se3d>& poses, const Se3d& truth) {
  double best = 1e9;
  for (const Se3d& P : poses) best = std::min(best, rotation_error_deg(P, truth) + 100.0 * translation_error(P, truth));
  return best;
}

TEST(PnpDlt, ExactOnNoiseFreeGeneralScenes) {
  std::mt19937_64 rng(21);
  for (int n : {6, 7, 20, 200}) {
    const Problem p = make_problem(rng, n, 0.0, 0.0);
    std::vector<Se3d> poses;
    ASSERT_EQ(pnp_dlt(bearings_of(p), p.points, &poses), 1) << n;
    EXPECT_LT(best_error(poses, p.truth), 1e-6) << n;
  }
}

TEST(PnpDlt, CloseOnNoisyData) {
  std::mt19937_64 rng(22);
  const Problem p = make_problem(rng, 200, 0.0, 1.0);
  std::vector<Se3d> poses;
  ASSERT_EQ(pnp_dlt(bearings_of(p), p.points, &poses), 1);
  EXPECT_LT(rotation_error_deg(poses[0], p.truth), 3.0);
  EXPECT_LT(translation_error(poses[0], p.truth), 0.03);
}

TEST(PnpDlt, RefusesPlanarAndTooSmallInputs) {
  std::mt19937_64 rng(23);
  const Problem planar = make_problem(rng, 50, 0.0, 0.0, true);
  std::vector<Se3d> poses;
  EXPECT_EQ(pnp_dlt(bearings_of(planar), planar.points, &poses), 0);
  const Problem tiny = make_problem(rng, 5, 0.0, 0.0);
  EXPECT_EQ(pnp_dlt(bearings_of(tiny), tiny.points, &poses), 0);
}

TEST(PnpPlanar, OneOfTheTwoPosesIsExactOnNoiseFreePlanes) {
  std::mt19937_64 rng(24);
  for (int n : {4, 5, 10, 100}) {
    const Problem p = make_problem(rng, n, 0.0, 0.0, true);
    std::vector<Se3d> poses;
    ASSERT_EQ(pnp_planar(bearings_of(p), p.points, &poses), 2) << n;
    EXPECT_LT(best_error(poses, p.truth), 1e-6) << n;
  }
}

TEST(PnpPlanar, RefusesCollinearPoints) {
  std::vector<Eigen::Vector3d> pts, b;
  for (int i = 0; i < 6; ++i) {
    pts.emplace_back(0.1 * i, 0.0, 1.0);
    b.push_back(pts.back().normalized());
  }
  std::vector<Se3d> poses;
  EXPECT_EQ(pnp_planar(b, pts, &poses), 0);
  EXPECT_EQ(pnp_linear(b, pts, &poses), 0);
}

TEST(PnpLinear, PicksTheSolverByShape) {
  std::mt19937_64 rng(25);
  const Problem planar = make_problem(rng, 30, 0.0, 0.0, true);
  std::vector<Se3d> poses;
  EXPECT_EQ(pnp_linear(bearings_of(planar), planar.points, &poses), 2);
  EXPECT_LT(best_error(poses, planar.truth), 1e-6);
  poses.clear();
  const Problem general = make_problem(rng, 30, 0.0, 0.0);
  EXPECT_GE(pnp_linear(bearings_of(general), general.points, &poses), 1);
  EXPECT_LT(best_error(poses, general.truth), 1e-6);
  EXPECT_GT(point_cloud_shape(general.points).flatness(), 0.2);
  EXPECT_LT(point_cloud_shape(planar.points).flatness(), 1e-9);
}

}  // namespace
