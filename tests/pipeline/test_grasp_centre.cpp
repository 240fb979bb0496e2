// plan_from_tracks' grasp centre with planar_motion: a track model that moves the table beside an object along with
// it puts table points into the object's rigid group (a translation moves both alike); the centre leaves out the
// group's points on the support plane, which it fits to the depth of the points that stay still.
#include <track2act/policy/plan_from_tracks.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

namespace grasp_centre_test {  // named: the tests build as one unity translation unit

using t2a::Pose;
using t2a::Tracks;

constexpr int kSize = 256, kSteps = 8;
constexpr double kFocal = 220.0, kHeight = 0.8;  // the camera 0.8 m above the table, looking straight down
constexpr double kBoxTop = 0.06, kHalf = 0.03;   // a 6 cm box at (0.5, 0) in the base frame
constexpr double kShift = 0.04;                  // it moves 4 cm along +x

struct Scene {
  t2a::geometry::PinholeCamera camera{kFocal, kFocal, kSize / 2.0, kSize / 2.0};
  Pose camera_to_base = [] {
    Pose p = Pose::Identity();
    p.linear() = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
    p.translation() = Eigen::Vector3d(0.5, 0.0, kHeight);
    return p;
  }();

  static bool on_box(const Eigen::Vector3d& X) { return std::abs(X.x() - 0.5) <= kHalf && std::abs(X.y()) <= kHalf; }
  // The base-frame point a pixel sees: the box's top or the table.
  Eigen::Vector3d seen(double u, double v) const {
    const Eigen::Vector2d xn = camera.normalize(Eigen::Vector2d(u, v));
    const auto at_depth = [&](double d) { return camera_to_base * Eigen::Vector3d(xn.x() * d, xn.y() * d, d); };
    const Eigen::Vector3d top = at_depth(kHeight - kBoxTop);
    return on_box(top) ? top : at_depth(kHeight);
  }
  t2a::io::BasicImage<float> depth() const {
    t2a::io::BasicImage<float> d(kSize, kSize, 1);
    for (int y = 0; y < kSize; ++y)
      for (int x = 0; x < kSize; ++x)
        d.pixels[static_cast<size_t>(y * kSize + x)] = static_cast<float>(kHeight - seen(x + 0.5, y + 0.5).z());
    return d;
  }
  // A 4-px lattice of queries over the middle of the image; the box's points move with it, and so do the table's
  // in a 5 cm band in front of it when `drag_table` (the model's error).
  Tracks tracks(bool drag_table) const {
    std::vector<Eigen::Vector2d> queries;
    for (int y = 66; y < 190; y += 4)
      for (int x = 66; x < 190; x += 4) queries.emplace_back(x, y);
    Tracks t(static_cast<int>(queries.size()), kSteps, {kSize, kSize});
    for (size_t i = 0; i < queries.size(); ++i) {
      const Eigen::Vector3d X = seen(queries[i].x(), queries[i].y());
      const bool dragged = drag_table && X.x() > 0.5 + kHalf && X.x() <= 0.5 + kHalf + 0.05 && std::abs(X.y()) <= kHalf;
      for (int s = 0; s < kSteps; ++s) {
        const Eigen::Vector3d moved =
            X + (on_box(X) || dragged ? Eigen::Vector3d(kShift * s / (kSteps - 1.0), 0, 0) : Eigen::Vector3d::Zero());
        const Eigen::Vector2d px = s == 0 ? queries[i] : camera.project(camera_to_base.inverse() * moved);
        t.set_point(static_cast<int>(i), s, px.cast<float>());
      }
    }
    return t;
  }
  Eigen::Vector3d grasp_centre(bool drag_table, double support_margin) const {
    t2a::policy::TrackPlannerOptions o;
    o.planar_motion = true;
    o.support_margin = support_margin;
    Pose e0 = Pose::Identity();
    e0.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
    e0.translation() = Eigen::Vector3d(0.3, 0.0, 0.3);
    const auto plan = t2a::policy::plan_from_tracks(tracks(drag_table), depth(), camera, camera_to_base, e0, 1.0, o);
    EXPECT_TRUE(plan.ok) << plan.message;
    return camera_to_base * plan.object_centre_in_camera;
  }
};

}  // namespace grasp_centre_test

using grasp_centre_test::kBoxTop;
using grasp_centre_test::Scene;

TEST(GraspCentre, TablePointsDraggedWithTheObjectDoNotPullTheGraspOffIt) {
  const Scene scene;
  const Eigen::Vector3d whole_group = scene.grasp_centre(true, 0.0);
  EXPECT_GT(whole_group.x(), 0.515);  // the dragged band pulls the centroid towards +x and down to the table
  EXPECT_LT(whole_group.z(), 0.045);
  const Eigen::Vector3d off_support = scene.grasp_centre(true, 0.01);
  EXPECT_NEAR(off_support.x(), 0.5, 0.004);
  EXPECT_NEAR(off_support.y(), 0.0, 0.004);
  EXPECT_NEAR(off_support.z(), kBoxTop, 0.003);
}

TEST(GraspCentre, ExactTracksKeepTheirCentre) {
  const Scene scene;
  const Eigen::Vector3d a = scene.grasp_centre(false, 0.0), b = scene.grasp_centre(false, 0.01);
  EXPECT_LT((a - b).norm(), 1e-9);  // the box's top stands 6 cm off the table: nothing is left out
  EXPECT_NEAR(a.x(), 0.5, 0.004);
}

TEST(GraspCentre, ANegativeOrNanSupportMarginIsRefusedByName) {
  const Scene scene;
  for (double bad : {-0.01, std::nan(""), std::numeric_limits<double>::infinity()}) {
    try {
      scene.grasp_centre(true, bad);
      ADD_FAILURE() << "support_margin " << bad << " was accepted";
    } catch (const t2a::InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find("support_margin"), std::string::npos) << e.what();
    }
  }
}
