// geometry::fit_support_plane: the near-horizontal plane most points lie on, the table under the objects.
#include <track2act/geometry/support_plane.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace {

using t2a::geometry::fit_support_plane;
using t2a::geometry::SupportPlaneOptions;

// A table (z = 0.02, tilted by `tilt` about x) seen as a 20 x 20 lattice with 1 mm noise, a box's top 6 cm above
// it, and a wall (the vertical plane x = 1.3) with more points than the table, at random heights (a lattice's rows
// would be horizontal lines, which a plane through a line and a noisy neighbour fits).
std::vector<Eigen::Vector3d> tabletop(double tilt, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.001);
  std::uniform_real_distribution<double> wall_height(0.0, 1.0);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 20; ++i)
    for (int j = 0; j < 20; ++j) {
      const double x = 0.3 + 0.03 * i, y = -0.3 + 0.03 * j;
      points.emplace_back(x, y, 0.02 + std::tan(tilt) * y + noise(rng));  // one draw per point
    }
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j) points.emplace_back(0.5 + 0.01 * i, 0.01 * j, 0.08 + noise(rng));  // one draw
  for (int i = 0; i < 25; ++i)
    for (int j = 0; j < 20; ++j) {
      const double x = 1.3 + noise(rng), z = wall_height(rng);  // sequenced: argument order is unspecified
      points.emplace_back(x, -0.4 + 0.04 * i, z);
    }
  return points;
}

}  // namespace

TEST(SupportPlane, FindsTheTableNotTheWallNorTheBoxTop) {
  for (double tilt : {0.0, 0.1}) {
    const auto plane = fit_support_plane(tabletop(tilt, 3));
    ASSERT_TRUE(plane.found);
    EXPECT_GE(plane.inliers, 390);
    EXPECT_LE(plane.inliers, 420);  // the table's 400 and a few wall points at its height
    // The reweighted refit over 400 points with 1 mm noise: within 0.08 degrees of the table's normal (0.03 here).
    // Mutations it catches: the best RANSAC triple alone (0.27 and 0.49 degrees off; the earlier code kept it
    // wherever its refit counted fewer inliers than the triple, here both times) and a plain least-squares refit
    // (0.095), which the wall's foot pulls: its points within 5 mm of the table's height, 0.5 m beside it.
    const Eigen::Vector3d truth(0, -std::sin(tilt), std::cos(tilt));
    EXPECT_LT(std::atan2(plane.normal.cross(truth).norm(), plane.normal.dot(truth)) * 180.0 / M_PI, 0.08);
    EXPECT_NEAR(plane.height(Eigen::Vector3d(0.5, 0.0, 0.02)), 0.0, 5e-4);
    EXPECT_NEAR(plane.height(Eigen::Vector3d(0.5, 0.0, 0.08)), 0.06, 1e-3);
  }
}

TEST(SupportPlane, IsTheSameForTheSameInput) {
  const auto points = tabletop(0.05, 4);
  const auto a = fit_support_plane(points), b = fit_support_plane(points);
  EXPECT_EQ(a.normal, b.normal);
  EXPECT_EQ(a.offset, b.offset);
}

TEST(SupportPlane, NoPlaneWhereNoneIsNearHorizontalOrTooFewPoints) {
  auto points = tabletop(0.0, 5);
  std::vector<Eigen::Vector3d> wall(points.begin() + 425, points.end());
  EXPECT_FALSE(fit_support_plane(wall).found);
  const auto steep = fit_support_plane(tabletop(0.7, 5));  // a table tilted past max_tilt (0.5 rad)
  EXPECT_FALSE(steep.found && std::abs(steep.normal.z() - std::cos(0.7)) < 1e-2);
  EXPECT_FALSE(fit_support_plane(std::vector<Eigen::Vector3d>(points.begin(), points.begin() + 19)).found);
  EXPECT_FALSE(fit_support_plane({}).found);
}

TEST(SupportPlane, BadInputIsRefusedByName) {
  auto points = tabletop(0.0, 6);
  points[7].z() = NAN;
  try {
    fit_support_plane(points);
    FAIL() << "expected InvalidArgument";
  } catch (const t2a::InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("not finite"), std::string::npos) << e.what();
  }
  SupportPlaneOptions o;
  o.inlier_distance = 0.0;
  EXPECT_THROW(fit_support_plane(tabletop(0.0, 6), o), t2a::InvalidArgument);
  o = {};
  o.min_inliers = 2;
  EXPECT_THROW(fit_support_plane(tabletop(0.0, 6), o), t2a::InvalidArgument);
}
