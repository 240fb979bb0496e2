// Synthetic PnP problems with known truth for the geometry tests (the benchmark's generator, smaller).
#pragma once

#include <track2act/geometry/camera.hpp>
#include <track2act/geometry/se3.hpp>

#include <Eigen/Core>

#include <cmath>
#include <random>
#include <vector>

#include "../test_random.hpp"

namespace t2a::geometry::testing {

inline constexpr double kPi = 3.14159265358979323846;

struct Problem {
  std::vector<Eigen::Vector3d> points;  // object frame
  std::vector<Eigen::Vector2d> pixels;
  std::vector<char> is_inlier;
  Se3d truth;
};

inline PinholeCamera test_camera() { return PinholeCamera(256.0, 256.0, 128.0, 128.0); }

inline Se3d random_pose(std::mt19937_64& rng, double max_angle_deg = 30.0, double max_shift = 0.15) {
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::normal_distribution<double> G(0.0, 1.0);
  const Eigen::Vector3d axis = t2a_test::draw3(G, rng).normalized();
  const double shift_length = U(rng) * max_shift;  // drawn before the direction, as g++ did (test_random.hpp)
  const Eigen::Vector3d shift = t2a_test::draw3(G, rng).normalized() * shift_length;
  return Se3d(so3_exp<double>(axis * (U(rng) * max_angle_deg * kPi / 180.0)), shift);
}

// n points uniform in a cube of side `size` centred `depth` in front of the camera (object frame = camera
// frame at t = 0), moved by a random rigid motion about the cube's centre; noise_px Gaussian pixel noise;
// the first round(outlier_ratio * n) pixels replaced by uniform ones in the 256x256 image.
// planar: the cube is flattened to a square in a tilted plane.
inline Problem make_problem(std::mt19937_64& rng, int n, double outlier_ratio, double noise_px = 1.0,
                            bool planar = false, double size = 0.3) {
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::normal_distribution<double> G(0.0, 1.0);
  const PinholeCamera cam = test_camera();
  Problem p;
  const Eigen::Vector3d centre(0.0, 0.0, 0.6 + 0.6 * U(rng));
  const Se3d motion = random_pose(rng);
  p.truth = Se3d(motion.rotation(), motion.translation() + centre - motion.rotation() * centre);
  const Eigen::Matrix3d tilt = so3_exp<double>(Eigen::Vector3d(0.5, 0.2, 0.0));
  for (int i = 0; i < n; ++i) {
    const double dz = planar ? 0.0 : U(rng) - 0.5;  // last coordinate first, as g++ did (test_random.hpp)
    const double dy = U(rng) - 0.5, dx = U(rng) - 0.5;
    Eigen::Vector3d d(dx, dy, dz);
    if (planar) d = tilt * d;
    const Eigen::Vector3d X = centre + d * size;
    p.points.push_back(X);
    p.pixels.push_back(cam.project<double>(p.truth * X) + noise_px * t2a_test::draw2(G, rng));
    p.is_inlier.push_back(1);
  }
  const int outliers = static_cast<int>(std::lround(outlier_ratio * n));
  for (int i = 0; i < outliers; ++i) {
    p.pixels[i] = 256.0 * t2a_test::draw2(U, rng);
    p.is_inlier[i] = 0;
  }
  return p;
}

inline double rotation_error_deg(const Se3d& a, const Se3d& b) {
  return rotation_angle_between<double>(a.rotation(), b.rotation()) * 180.0 / kPi;
}
inline double translation_error(const Se3d& a, const Se3d& b) { return (a.translation() - b.translation()).norm(); }

}  // namespace t2a::geometry::testing
