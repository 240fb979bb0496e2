// A box on a table seen by a camera 0.8 m above it looking straight down (f = 220 px, 256 x 256), exact depth, and
// tracks of a 4-px lattice of queries over the middle of the image: the box's points follow a known rigid motion
// (base frame, about the box's centre), the table's stay. For the planner's tests (plan_from_tracks).
#pragma once

#include <track2act/core/pose.hpp>
#include <track2act/core/tracks.hpp>
#include <track2act/geometry/camera.hpp>
#include <track2act/io/image.hpp>

#include <Eigen/Geometry>

#include <cmath>
#include <random>
#include <vector>

namespace t2a_test {

struct TabletopScene {
  static constexpr int kSize = 256;
  static constexpr double kFocal = 220.0, kHeight = 0.8;  // the camera 0.8 m above the table

  double box_top = 0.06, box_half = 0.03;        // a 6 cm box at (0.5, 0) in the base frame
  Eigen::Vector3d box_centre{0.5, 0.0, 0.03};    // its centre (the pivot of `box_motion`)
  t2a::Pose box_motion = t2a::Pose::Identity();  // the box's motion at the last step, about box_centre
  int steps = 8;
  double track_noise_px = 0.0;  // Gaussian, on every step after the first
  unsigned seed = 1;
  // Table points in a 5 cm band in front of the box (+x) that a track model moved along with it (a translation
  // drags them alike): the model's error that the support plane corrects.
  bool drag_table = false;
  int query_min = 66, query_max = 190;  // the lattice's extent in pixels, both axes

  t2a::geometry::PinholeCamera camera{kFocal, kFocal, kSize / 2.0, kSize / 2.0};
  t2a::Pose camera_to_base = [] {
    t2a::Pose p = t2a::Pose::Identity();
    p.linear() = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
    p.translation() = Eigen::Vector3d(0.5, 0.0, kHeight);
    return p;
  }();

  bool on_box(const Eigen::Vector3d& X) const {
    return std::abs(X.x() - 0.5) <= box_half && std::abs(X.y()) <= box_half;
  }
  // The base-frame point a pixel sees: the box's top or the table.
  Eigen::Vector3d seen(double u, double v) const {
    const Eigen::Vector2d xn = camera.normalize(Eigen::Vector2d(u, v));
    const auto at_depth = [&](double d) { return camera_to_base * Eigen::Vector3d(xn.x() * d, xn.y() * d, d); };
    const Eigen::Vector3d top = at_depth(kHeight - box_top);
    return on_box(top) ? top : at_depth(kHeight);
  }
  t2a::io::BasicImage<float> depth() const {
    t2a::io::BasicImage<float> d(kSize, kSize, 1);
    for (int y = 0; y < kSize; ++y)
      for (int x = 0; x < kSize; ++x)
        d.pixels[static_cast<size_t>(y * kSize + x)] = static_cast<float>(kHeight - seen(x + 0.5, y + 0.5).z());
    return d;
  }
  // The box's motion after fraction s of the episode: the screw of box_motion scaled by s (rotation angle and
  // translation alike), about box_centre.
  t2a::Pose motion_at(double s) const {
    const Eigen::AngleAxisd turn(box_motion.linear());
    const Eigen::Vector3d centre_shift = box_motion * box_centre - box_centre;
    t2a::Pose m = t2a::Pose::Identity();
    m.linear() = Eigen::AngleAxisd(s * turn.angle(), turn.axis()).toRotationMatrix();
    m.translation() = box_centre - m.linear() * box_centre + s * centre_shift;
    return m;
  }
  t2a::Tracks tracks() const {
    std::vector<Eigen::Vector2d> queries;
    for (int y = query_min; y < query_max; y += 4)
      for (int x = query_min; x < query_max; x += 4) queries.emplace_back(x, y);
    t2a::Tracks t(static_cast<int>(queries.size()), steps, {kSize, kSize});
    std::mt19937 rng(seed);
    std::normal_distribution<double> noise(0.0, track_noise_px);
    const t2a::Pose base_to_camera = camera_to_base.inverse();
    for (size_t i = 0; i < queries.size(); ++i) {
      const Eigen::Vector3d X = seen(queries[i].x(), queries[i].y());
      const bool dragged =
          drag_table && X.x() > 0.5 + box_half && X.x() <= 0.5 + box_half + 0.05 && std::abs(X.y()) <= box_half;
      for (int s = 0; s < steps; ++s) {
        const double f = s / (steps - 1.0);
        Eigen::Vector3d moved = X;
        if (on_box(X)) moved = motion_at(f) * X;
        if (dragged) moved = X + (motion_at(f) * box_centre - box_centre);
        Eigen::Vector2d px = s == 0 ? queries[i] : camera.project(base_to_camera * moved);
        if (s > 0 && track_noise_px > 0.0) {
          const double dx = noise(rng), dy = noise(rng);  // sequenced: argument order is unspecified
          px += Eigen::Vector2d(dx, dy);
        }
        t.set_point(static_cast<int>(i), s, px.cast<float>());
      }
    }
    return t;
  }
  // The end effector now: 0.3 m above the table at (0.3, 0), pointing down.
  static t2a::Pose e0() {
    t2a::Pose e = t2a::Pose::Identity();
    e.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
    e.translation() = Eigen::Vector3d(0.3, 0.0, 0.3);
    return e;
  }
};

}  // namespace t2a_test
