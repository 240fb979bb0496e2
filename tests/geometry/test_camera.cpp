#include <track2act/geometry/camera.hpp>

#include <gtest/gtest.h>

namespace {

using t2a::geometry::PinholeCamera;

TEST(PinholeCamera, ProjectAndBackProjectAreInverse) {
  const PinholeCamera cam(300.0, 280.0, 120.0, 100.0);
  const Eigen::Vector3d X(0.2, -0.1, 1.7);
  const Eigen::Vector2d px = cam.project<double>(X);
  EXPECT_NEAR(px.x(), 300.0 * 0.2 / 1.7 + 120.0, 1e-12);
  EXPECT_NEAR(px.y(), 280.0 * -0.1 / 1.7 + 100.0, 1e-12);
  EXPECT_LT((cam.bearing(px) - X.normalized()).norm(), 1e-14);
  EXPECT_LT((cam.denormalize(cam.normalize(px)) - px).norm(), 1e-12);
}

TEST(PinholeCamera, FromMatrixRoundTripsAndRejectsBadMatrices) {
  Eigen::Matrix3d K;
  K << 256, 0, 128, 0, 250, 127, 0, 0, 1;
  const PinholeCamera cam = PinholeCamera::from_matrix(K);
  EXPECT_EQ(cam.matrix(), K);
  Eigen::Matrix3d skew = K;
  skew(0, 1) = 0.5;
  EXPECT_THROW(PinholeCamera::from_matrix(skew), t2a::InvalidArgument);
  Eigen::Matrix3d negative = K;
  negative(1, 1) = -3.0;
  EXPECT_THROW(PinholeCamera::from_matrix(negative), t2a::InvalidArgument);
  Eigen::Matrix3d scaled = 2.0 * K;
  EXPECT_THROW(PinholeCamera::from_matrix(scaled), t2a::InvalidArgument);
  EXPECT_FALSE(PinholeCamera(0.0, 1.0, 0.0, 0.0).is_valid());
  EXPECT_FALSE(PinholeCamera(1.0, 1.0, std::nan(""), 0.0).is_valid());
}

}  // namespace
