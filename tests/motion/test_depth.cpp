#include <track2act/geometry/depth.hpp>

#include <gtest/gtest.h>

using t2a::geometry::back_project;
using t2a::geometry::DepthStatus;
using t2a::geometry::PinholeCamera;

namespace {
const PinholeCamera camera(100.0, 100.0, 10.0, 10.0);
}

TEST(Depth, BackProjectsAlongTheViewingRay) {
  t2a::io::BasicImage<float> depth(20, 20, 1, 2.0f);
  const auto b = back_project(depth, camera, Eigen::Vector2d(15.0, 5.0));
  EXPECT_EQ(b.status, DepthStatus::kValid);
  EXPECT_TRUE(b.point.isApprox(Eigen::Vector3d(0.1, -0.1, 2.0)));
  EXPECT_TRUE(camera.project(b.point).isApprox(Eigen::Vector2d(15.0, 5.0)));
}

TEST(Depth, ReadsUint16WithItsScale) {
  t2a::io::Image16 depth(20, 20, 1, 1500);
  t2a::geometry::DepthOptions options;
  options.metres_per_unit = 0.001;
  EXPECT_NEAR(back_project(depth, camera, Eigen::Vector2d(3, 3), options).depth, 1.5, 1e-12);
}

TEST(Depth, FillsAHoleFromTheNearestValidDepthOrDropsIt) {
  t2a::io::BasicImage<float> depth(20, 20, 1, 0.0f);
  depth.at(12, 10) = 1.0f;  // two pixels right of the hole
  depth.at(10, 16) = 3.0f;  // farther away
  auto b = back_project(depth, camera, Eigen::Vector2d(10.5, 10.5));
  EXPECT_EQ(b.status, DepthStatus::kFilled);
  EXPECT_EQ(b.depth, 1.0);
  depth.at(12, 10) = std::nanf("");
  b = back_project(depth, camera, Eigen::Vector2d(10.5, 10.5));
  EXPECT_EQ(b.status, DepthStatus::kHole);  // 3.0 lies beyond the search radius of 4
  EXPECT_TRUE(b.point.isZero());
}

TEST(Depth, DropsFlyingPixelsButKeepsObjectEdges) {
  t2a::io::BasicImage<float> depth(20, 20, 1, 2.0f);
  for (int y = 0; y < 20; ++y)
    for (int x = 0; x < 10; ++x) depth.at(x, y) = 1.0f;  // an object edge at x = 10
  depth.at(10, 10) = 1.5f;                               // a mixed (flying) pixel on the edge
  EXPECT_EQ(back_project(depth, camera, Eigen::Vector2d(10.5, 10.5)).status, DepthStatus::kFlying);
  EXPECT_EQ(back_project(depth, camera, Eigen::Vector2d(9.5, 5.5)).status, DepthStatus::kValid);   // object edge
  EXPECT_EQ(back_project(depth, camera, Eigen::Vector2d(10.5, 5.5)).status, DepthStatus::kValid);  // background edge
}

TEST(Depth, PixelsOutsideTheImageAreDropped) {
  t2a::io::BasicImage<float> depth(20, 20, 1, 2.0f);
  EXPECT_EQ(back_project(depth, camera, Eigen::Vector2d(20.0, 3.0)).status, DepthStatus::kOutside);
  EXPECT_EQ(back_project(depth, camera, Eigen::Vector2d(-0.5, 3.0)).status, DepthStatus::kOutside);
  EXPECT_EQ(back_project(depth, camera, Eigen::Vector2d(NAN, 3.0)).status, DepthStatus::kOutside);
  EXPECT_THROW(back_project(t2a::io::BasicImage<float>(), camera, Eigen::Vector2d(1, 1)), t2a::InvalidArgument);
}
