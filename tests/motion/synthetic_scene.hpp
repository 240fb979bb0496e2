// A synthetic RGB-D scene with known object motion for the tests of Algorithm 1 and smoothing:
// a 256x256 camera (f = 256) looking at a static background plane 1.2 m away and a stepped object
// (two faces, 0.6 m and 0.8 m away), tracks of a 20x20 grid, a second rigid group (a "hand") on the
// background, outlier tracks, 1 px track noise and depth noise.
#pragma once

#include <track2act/core/tracks.hpp>
#include <track2act/geometry/camera.hpp>
#include <track2act/geometry/se3.hpp>
#include <track2act/io/image.hpp>

#include <random>
#include <vector>

#include "../test_random.hpp"

namespace t2a::test {

enum class Motion { kDrawerPull, kDoorSwing, kLiftAndPour };

inline geometry::Se3d motion_at(Motion m, double s) {  // s in [0, 1]
  using geometry::Se3d;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  switch (m) {
    case Motion::kDrawerPull:  // straight out towards the camera and a little sideways
      t = s * Eigen::Vector3d(0.03, 0.0, -0.15);
      break;
    case Motion::kDoorSwing: {  // about a vertical axis through the object's left edge (x = -0.18, z = 0.6)
      const Eigen::Vector3d pivot(-0.18, 0.0, 0.6);
      R = Eigen::AngleAxisd(-s * 60.0 * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
      t = pivot - R * pivot;
      break;
    }
    case Motion::kLiftAndPour: {  // up (image -y), then tilt about the optical axis
      const double lift = std::min(1.0, 2.0 * s), pour = std::max(0.0, 2.0 * s - 1.0);
      const Eigen::Vector3d centre(0.0, -0.12 * lift, 0.7);
      R = Eigen::AngleAxisd(pour * 50.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      t = centre - R * Eigen::Vector3d(0.0, 0.0, 0.7);
      break;
    }
  }
  return Se3d(R, t);
}

struct SyntheticScene {
  geometry::PinholeCamera camera{256.0, 256.0, 128.0, 128.0};
  io::BasicImage<float> depth;
  Tracks tracks;
  std::vector<geometry::Se3d> truth;  // per step
  std::vector<int> object, hand, outliers, background;
};

struct SceneOptions {
  Motion motion = Motion::kDrawerPull;
  int horizon = 8;
  double outlier_fraction = 0.3;  // of the object's tracks
  double track_noise = 1.0;       // px
  double depth_noise = 0.002;     // m
  bool with_hand = true;
  int grid = 32;  // query points: grid x grid over the image
  unsigned seed = 1;
};

inline double object_depth(double x_over_z, double y_over_z) {
  // Face A: x in [-0.18, 0] at z = 0.6; face B: x in [0, 0.18] at z = 0.8; y in [-0.14, 0.14].
  for (double z : {0.6, 0.8}) {
    const double x = x_over_z * z, y = y_over_z * z;
    const bool on_a = z == 0.6 && x >= -0.18 && x < 0.0, on_b = z == 0.8 && x >= 0.0 && x <= 0.18;
    if ((on_a || on_b) && std::abs(y) <= 0.14) return z;
  }
  return 0.0;
}

inline SyntheticScene make_scene(const SceneOptions& o) {
  SyntheticScene s;
  std::mt19937 rng(o.seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 256.0);
  s.depth = io::BasicImage<float>(256, 256, 1);
  for (int v = 0; v < 256; ++v)
    for (int u = 0; u < 256; ++u) {
      const double xn = (u + 0.5 - 128.0) / 256.0, yn = (v + 0.5 - 128.0) / 256.0;
      const double z = object_depth(xn, yn);
      s.depth.at(u, v) = static_cast<float>((z > 0 ? z : 1.2) + o.depth_noise * noise(rng));
    }
  for (int t = 0; t < o.horizon; ++t) s.truth.push_back(motion_at(o.motion, static_cast<double>(t) / (o.horizon - 1)));
  const Points2f grid = default_query_grid({256, 256}, o.grid);
  s.tracks = Tracks(static_cast<int>(grid.rows()), o.horizon, {256, 256});
  for (int p = 0; p < grid.rows(); ++p) {
    const Eigen::Vector2d px = grid.row(p).cast<double>().transpose();
    const Eigen::Vector2d xn = s.camera.normalize(px);
    const double z = object_depth(xn.x(), xn.y());
    const Eigen::Vector3d X0(xn.x() * (z > 0 ? z : 1.2), xn.y() * (z > 0 ? z : 1.2), z > 0 ? z : 1.2);
    const bool on_object = z > 0;
    const bool on_hand = !on_object && o.with_hand && px.x() < 60 && px.y() > 190;
    (on_object ? s.object : on_hand ? s.hand : s.background).push_back(p);
    for (int t = 0; t < o.horizon; ++t) {
      Eigen::Vector3d Xt = X0;
      if (on_object) Xt = s.truth[static_cast<size_t>(t)] * X0;
      if (on_hand) Xt = X0 + Eigen::Vector3d(0.12, -0.05, 0.0) * (static_cast<double>(t) / (o.horizon - 1));
      Eigen::Vector2d uv = s.camera.project(Xt);
      if (t > 0) uv += o.track_noise * t2a_test::draw2(noise, rng);
      s.tracks.set_point(p, t, uv.cast<float>());
    }
  }
  // Outlier tracks: a fraction of the object's tracks wander to random places after step 0.
  std::shuffle(s.object.begin(), s.object.end(), rng);
  const size_t n_out = static_cast<size_t>(o.outlier_fraction * static_cast<double>(s.object.size()));
  s.outliers.assign(s.object.begin(), s.object.begin() + static_cast<std::ptrdiff_t>(n_out));
  s.object.erase(s.object.begin(), s.object.begin() + static_cast<std::ptrdiff_t>(n_out));
  for (int p : s.outliers)
    for (int t = 1; t < o.horizon; ++t) s.tracks.set_point(p, t, t2a_test::draw2(uniform, rng).cast<float>());
  return s;
}

inline double rotation_error_deg(const geometry::Se3d& a, const geometry::Se3d& b) {
  return geometry::rotation_angle_between(a.rotation(), b.rotation()) * 180.0 / M_PI;
}
inline double translation_error(const geometry::Se3d& a, const geometry::Se3d& b) {
  return (a.translation() - b.translation()).norm();
}

}  // namespace t2a::test
