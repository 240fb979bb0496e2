#include <track2act/geometry/point_cloud.hpp>

#include <gtest/gtest.h>

#include <random>

#include "../test_random.hpp"

namespace {

// Points on the surface of a box with half extents (0.1, 0.05, 0.02), rotated and moved.
std::vector<Eigen::Vector3d> box_surface(const Eigen::Isometry3d& pose, int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_int_distribution<int> face(0, 5);
  const Eigen::Vector3d half(0.1, 0.05, 0.02);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d p = t2a_test::draw3(u, rng);
    const int f = face(rng);
    p[f / 2] = (f % 2) ? 1.0 : -1.0;
    points.push_back(pose * p.cwiseProduct(half));
  }
  return points;
}

Eigen::Isometry3d some_pose() {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  pose.translation() = Eigen::Vector3d(0.1, -0.05, 0.8);
  return pose;
}

}  // namespace

TEST(PointCloud, StatisticalOutlierRemovalDropsIsolatedPointsAndNaNs) {
  auto points = box_surface(some_pose(), 400, 1);
  points.push_back(Eigen::Vector3d(0.1, -0.05, 1.5));  // flying pixel behind the object
  points.push_back(Eigen::Vector3d(0.6, 0.3, 0.8));
  points.push_back(Eigen::Vector3d(NAN, 0, 0));
  const auto result = t2a::geometry::remove_statistical_outliers(points);
  EXPECT_EQ(result.inliers.size() + result.removed.size(), points.size());
  for (int outlier : {400, 401, 402}) {
    EXPECT_NE(std::find(result.removed.begin(), result.removed.end(), outlier), result.removed.end()) << outlier;
  }
  EXPECT_GT(result.inliers.size(), 380u);  // the surface itself stays
  EXPECT_THROW(t2a::geometry::remove_statistical_outliers(points, {0, 2.0}), t2a::InvalidArgument);
  // Too few points to judge: only non-finite ones go.
  const auto few = t2a::geometry::remove_statistical_outliers({Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(5, 5, 5)});
  EXPECT_EQ(few.inliers.size(), 2u);
}

TEST(PointCloud, CentroidIsTheMean) {
  EXPECT_TRUE(
      t2a::geometry::centroid({Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(2, 4, 6)}).isApprox(Eigen::Vector3d(1, 2, 3)));
  EXPECT_THROW(t2a::geometry::centroid({}), t2a::InvalidArgument);
}

TEST(PointCloud, OrientedBoundingBoxRecoversABoxPose) {
  const Eigen::Isometry3d pose = some_pose();
  const auto points = box_surface(pose, 600, 2);
  const auto box = t2a::geometry::oriented_bounding_box(points);
  EXPECT_LT((box.center() - pose.translation()).norm(), 0.005);
  std::array<double, 3> got{box.half_extents[0], box.half_extents[1], box.half_extents[2]};
  std::sort(got.begin(), got.end());
  EXPECT_NEAR(got[0], 0.02, 0.003);
  EXPECT_NEAR(got[1], 0.05, 0.003);
  EXPECT_NEAR(got[2], 0.1, 0.003);
  for (const auto& p : points) EXPECT_TRUE(box.contains(p, 1e-6));
  EXPECT_TRUE(box.pose.linear().isUnitary(1e-9));
  // Same points, same seed: the same box.
  const auto again = t2a::geometry::oriented_bounding_box(points);
  EXPECT_TRUE(again.pose.isApprox(box.pose, 1e-12));
  EXPECT_THROW(t2a::geometry::oriented_bounding_box({Eigen::Vector3d(0, 0, 0)}), t2a::InvalidArgument);
}
