// geometry/planar_motion.hpp: the planar part of a motion, and the planar fit to pixels (an oblique camera above a
// table, a small box's corners, as in the simulated tasks).
#include <track2act/geometry/planar_motion.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace {

using t2a::Pose;
using t2a::geometry::fit_planar_motion;
using t2a::geometry::PinholeCamera;
using t2a::geometry::planar_part;
using t2a::geometry::PlanarMotion;
using t2a::geometry::Se3d;

// A camera 0.5 m behind and 0.45 m above the table's origin, looking at it (x right, y down, z forward).
Pose oblique_camera_to_base() {
  const Eigen::Vector3d eye(-0.5, 0.0, 0.45), target(0.05, 0.0, 0.0);
  const Eigen::Vector3d z = (target - eye).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Pose c = Pose::Identity();
  c.linear().col(0) = x;
  c.linear().col(1) = y;
  c.linear().col(2) = z;
  c.translation() = eye;
  return c;
}

const PinholeCamera kCamera(220.0, 220.0, 128.0, 128.0);

// The corners and face centres of a 6 x 4 x 4 cm box on the table at (0.05, 0.02), in the camera frame.
std::vector<Eigen::Vector3d> box_points(const Pose& camera_to_base) {
  std::vector<Eigen::Vector3d> out;
  for (double x : {-0.03, 0.0, 0.03}) {
    for (double y : {-0.02, 0.0, 0.02}) {
      for (double z : {0.0, 0.02, 0.04})
        out.push_back(camera_to_base.inverse() * Eigen::Vector3d(0.05 + x, 0.02 + y, z));
    }
  }
  return out;
}

Eigen::Vector3d centre_in_camera(const Pose& camera_to_base) {
  return camera_to_base.inverse() * Eigen::Vector3d(0.05, 0.02, 0.02);
}

std::vector<Eigen::Vector2d> project(const std::vector<Eigen::Vector3d>& points, const Se3d& motion) {
  std::vector<Eigen::Vector2d> px;
  for (const auto& X : points) px.push_back(kCamera.project(Eigen::Vector3d(motion * X)));
  return px;
}

TEST(PlanarMotion, ThePlanarPartOfAPlanarMotionIsItself) {
  const Pose c = oblique_camera_to_base();
  const PlanarMotion m{0.3, 0.07, -0.04};
  const Se3d in_camera = m.in_camera(c, centre_in_camera(c));
  const PlanarMotion back = planar_part(in_camera, c, centre_in_camera(c));
  EXPECT_NEAR(back.yaw, 0.3, 1e-12);
  EXPECT_NEAR(back.x, 0.07, 1e-12);
  EXPECT_NEAR(back.y, -0.04, 1e-12);
  // The pivot moves horizontally by (x, y) and keeps its height.
  const Eigen::Vector3d pivot = c * centre_in_camera(c);
  const Eigen::Vector3d moved = c * (in_camera * centre_in_camera(c));
  EXPECT_NEAR((moved - pivot - Eigen::Vector3d(0.07, -0.04, 0.0)).norm(), 0.0, 1e-12);
}

TEST(PlanarMotion, ThePlanarPartDropsTheLiftRollAndPitch) {
  const Pose c = oblique_camera_to_base();
  const Eigen::Vector3d pivot = c * centre_in_camera(c);
  // In the base frame: yaw 0.2 and a tilt of 0.1 about x, about the pivot, then a shift with a 3 cm lift.
  Pose m = Pose::Identity();
  m.linear() = (Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  m.translation() = pivot - m.linear() * pivot + Eigen::Vector3d(0.05, 0.01, 0.03);
  const Se3d in_camera = Se3d::from_isometry(c.inverse() * m * c);
  const PlanarMotion p = planar_part(in_camera, c, centre_in_camera(c));
  EXPECT_NEAR(p.yaw, 0.2, 0.01);
  EXPECT_NEAR(p.x, 0.05, 1e-12);
  EXPECT_NEAR(p.y, 0.01, 1e-12);
}

TEST(PlanarMotion, TheFitRecoversAPlanarMotionFromExactPixels) {
  const Pose c = oblique_camera_to_base();
  const auto points = box_points(c);
  const PlanarMotion truth{-0.4, 0.12, 0.06};
  const auto pixels = project(points, truth.in_camera(c, centre_in_camera(c)));
  const auto fit = fit_planar_motion(points, pixels, kCamera, c, centre_in_camera(c), PlanarMotion{0.0, 0.08, 0.0});
  EXPECT_TRUE(fit.converged);
  EXPECT_NEAR(fit.motion.yaw, truth.yaw, 1e-6);
  EXPECT_NEAR(fit.motion.x, truth.x, 1e-6);
  EXPECT_NEAR(fit.motion.y, truth.y, 1e-6);
  EXPECT_LT(fit.rms_px, 1e-4);
}

// A quarter of the pixels are wrong by up to 15 px and the rest carry 1 px of noise: the Huber-weighted fit, started
// from no motion, stays within 5 mm and 0.05 rad.
TEST(PlanarMotion, TheFitIsRobustToNoiseAndOutliers) {
  const Pose c = oblique_camera_to_base();
  const auto points = box_points(c);
  const PlanarMotion truth{0.25, -0.1, 0.08};
  auto pixels = project(points, truth.in_camera(c, centre_in_camera(c)));
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::uniform_real_distribution<double> wrong(-15.0, 15.0);
  for (size_t i = 0; i < pixels.size(); ++i) {
    if (i % 4 == 0) {
      const double dx = wrong(rng), dy = wrong(rng);
      pixels[i] += Eigen::Vector2d(dx, dy);
    } else {
      const double dx = noise(rng), dy = noise(rng);
      pixels[i] += Eigen::Vector2d(dx, dy);
    }
  }
  const auto fit = fit_planar_motion(points, pixels, kCamera, c, centre_in_camera(c), PlanarMotion{});
  EXPECT_NEAR(fit.motion.yaw, truth.yaw, 0.05);
  EXPECT_NEAR(fit.motion.x, truth.x, 0.005);
  EXPECT_NEAR(fit.motion.y, truth.y, 0.005);
}

TEST(PlanarMotion, BadInputIsRefused) {
  const Pose c = oblique_camera_to_base();
  const auto points = box_points(c);
  std::vector<Eigen::Vector2d> pixels(points.size() - 1, Eigen::Vector2d::Zero());
  EXPECT_THROW(fit_planar_motion(points, pixels, kCamera, c, centre_in_camera(c), PlanarMotion{}),
               t2a::InvalidArgument);
  EXPECT_THROW(
      fit_planar_motion({points[0]}, {Eigen::Vector2d::Zero()}, kCamera, c, centre_in_camera(c), PlanarMotion{}),
      t2a::InvalidArgument);
}

}  // namespace
