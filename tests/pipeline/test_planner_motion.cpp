// plan_from_tracks against known motions (issue #42): tracks made from a box's known rigid motion, the planner's
// motions, its planar refit (yaw and shift about the box's centre) and the plan's end-effector displacement
// asserted to tolerances that a zero motion fails; the support plane's fallback where no still table is seen.
// Mutations these catch (each tried by hand): a planar refit that returns its zero start or drops the shift; a plan
// that leaves the end effector at the grasp (a_t = e1); a refit that keeps Algorithm 1's lift; a support fallback
// that keeps no points.
#include "tabletop_scene.hpp"

#include <track2act/geometry/planar_motion.hpp>
#include <track2act/geometry/se3.hpp>
#include <track2act/policy/plan_from_tracks.hpp>

#include <gtest/gtest.h>

#include <cmath>

namespace planner_motion_test {  // named: the tests build as one unity translation unit

using t2a::Pose;
using t2a_test::TabletopScene;

constexpr double kDeg = M_PI / 180.0;

t2a::policy::TrackPlan plan(const TabletopScene& scene, bool planar_motion) {
  t2a::policy::TrackPlannerOptions o;
  o.planar_motion = planar_motion;
  // A point counts as moving from 1.8 px (default 7 px): near the turning box's centre a sub-centimetre shift moves
  // the top's points by 2 to 3 px.
  o.rigid.min_motion = 0.005;
  return t2a::policy::plan_from_tracks(scene.tracks(), scene.depth(), scene.camera, scene.camera_to_base,
                                       TabletopScene::e0(), 1.0, o);
}

// A turn about the box's vertical axis and a horizontal shift (base frame).
Pose planar(double yaw_deg, double dx, double dy) {
  Pose m = Pose::Identity();
  m.linear() = Eigen::AngleAxisd(yaw_deg * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d c = TabletopScene{}.box_centre;
  m.translation() = c - m.linear() * c + Eigen::Vector3d(dx, dy, 0.0);
  return m;
}

// The planner's motion at step t in the base frame.
Pose motion_in_base(const TabletopScene& scene, const t2a::policy::TrackPlan& p, size_t t) {
  return scene.camera_to_base * p.motions[t].isometry() * scene.camera_to_base.inverse();
}

double angle_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return t2a::geometry::rotation_angle_between(a, b) / kDeg;
}

// The last step of the plan against the box's motion applied to the grasp (the plan's closed grasp waypoint).
void expect_plan_carries_the_grasp(const t2a::policy::TrackPlan& p, const Pose& expected, double position_tol,
                                   double angle_tol_deg) {
  ASSERT_TRUE(p.ok) << p.message;
  const Pose grasp = p.waypoints[2].ee_in_base;  // pre-grasp, grasp (open), grasp (closed), moves
  ASSERT_EQ(p.waypoints[2].gripper_opening, 0.0);
  const Pose target = expected * grasp;
  const Pose last = p.steps.back().ee_in_base;
  EXPECT_LT((last.translation() - target.translation()).norm(), position_tol)
      << "last " << last.translation().transpose() << " expected " << target.translation().transpose();
  EXPECT_LT(angle_deg(last.linear(), target.linear()), angle_tol_deg);
  EXPECT_EQ(p.steps.back().gripper_opening, 0.0);
  EXPECT_GT(p.steps.size(), p.waypoints.size());  // densified from e0
}

}  // namespace planner_motion_test

using planner_motion_test::angle_deg;
using planner_motion_test::kDeg;
using planner_motion_test::motion_in_base;
using planner_motion_test::plan;
using planner_motion_test::planar;
using t2a::Pose;
using t2a_test::TabletopScene;

TEST(PlannerMotion, APlanarTurnAndASubCentimetreShiftAreRecoveredByThePlanarRefit) {
  TabletopScene scene;
  scene.box_half = 0.05;  // 10 cm: 30 px across, about fifty queries on its top
  scene.box_motion = planar(20.0, 0.007, -0.004);
  scene.track_noise_px = 0.3;
  const auto p = plan(scene, true);
  ASSERT_TRUE(p.ok) << p.message;
  ASSERT_EQ(p.motions.size(), static_cast<size_t>(scene.steps));
  const Eigen::Vector3d centre = scene.camera_to_base * p.object_centre_in_camera;
  EXPECT_NEAR(centre.x(), 0.5, 0.003);
  EXPECT_NEAR(centre.y(), 0.0, 0.003);
  EXPECT_NEAR(centre.z(), scene.box_top, 0.002);  // the box's top: what the camera sees of it
  for (size_t t = 1; t < p.motions.size(); ++t) {
    const double s = static_cast<double>(t) / (scene.steps - 1);
    const auto fit = t2a::geometry::planar_part(p.motions[t], scene.camera_to_base, p.object_centre_in_camera);
    EXPECT_NEAR(fit.yaw / kDeg, 20.0 * s, 0.3) << "step " << t;
    // The refit's shift is the pivot's (the box's top centre) displacement: the box turns about its own centre.
    const Eigen::Vector3d truth_shift = scene.motion_at(s) * centre - centre;
    EXPECT_NEAR(fit.x, truth_shift.x(), 0.0008) << "step " << t;
    EXPECT_NEAR(fit.y, truth_shift.y(), 0.0008) << "step " << t;
    // The whole motion is planar: no lift, roll or pitch left.
    const Pose m = motion_in_base(scene, p, t);
    EXPECT_NEAR((m * centre).z(), centre.z(), 1e-9);
    EXPECT_NEAR(m.linear()(2, 2), 1.0, 1e-12);
  }
  planner_motion_test::expect_plan_carries_the_grasp(p, scene.box_motion, 0.0015, 0.3);
  // The end effector moves with the box: 20 degrees about the vertical, and the box's top centre's shift.
  const Pose grasp = p.waypoints[2].ee_in_base, last = p.steps.back().ee_in_base;
  EXPECT_NEAR(angle_deg(grasp.linear(), last.linear()), 20.0, 0.3);
}

TEST(PlannerMotion, ALiftAndTiltAreFollowedInFullSe3AndDroppedByThePlanarRefit) {
  TabletopScene scene;
  scene.box_half = 0.05;
  Pose motion = Pose::Identity();  // lift 4 cm, tilt 12 degrees about x and turn 10 degrees about z
  motion.linear() = (Eigen::AngleAxisd(10.0 * kDeg, Eigen::Vector3d::UnitZ()) *
                     Eigen::AngleAxisd(12.0 * kDeg, Eigen::Vector3d::UnitX()))
                        .toRotationMatrix();
  motion.translation() = scene.box_centre - motion.linear() * scene.box_centre + Eigen::Vector3d(0.01, 0.0, 0.04);
  scene.box_motion = motion;
  const auto full = plan(scene, false);
  ASSERT_TRUE(full.ok) << full.message;
  for (size_t t = 1; t < full.motions.size(); ++t) {
    const Pose truth = scene.motion_at(static_cast<double>(t) / (scene.steps - 1));
    const Pose m = motion_in_base(scene, full, t);
    EXPECT_LT(angle_deg(m.linear(), truth.linear()), 0.5) << "step " << t;
    const Eigen::Vector3d c = scene.camera_to_base * full.object_centre_in_camera;
    EXPECT_LT((m * c - truth * c).norm(), 0.002) << "step " << t;
  }
  planner_motion_test::expect_plan_carries_the_grasp(full, motion, 0.003, 0.5);

  // The planar refit keeps the turn about the vertical and the horizontal shift, and drops the lift and the tilt:
  // the end effector stays at the grasp's height (what #40's planner must decide instead of the user).
  const auto flat = plan(scene, true);
  ASSERT_TRUE(flat.ok) << flat.message;
  const Pose grasp = flat.waypoints[2].ee_in_base, last = flat.steps.back().ee_in_base;
  EXPECT_NEAR(last.translation().z(), grasp.translation().z(), 1e-9);
  EXPECT_GT(full.steps.back().ee_in_base.translation().z() - grasp.translation().z(), 0.03);
  const auto yaw = t2a::geometry::planar_part(flat.motions.back(), scene.camera_to_base, flat.object_centre_in_camera);
  EXPECT_NEAR(yaw.yaw / kDeg, 10.0, 1.5);
}

TEST(PlannerMotion, WithoutAStillTableInViewTheGraspCentreKeepsTheWholeGroup) {
  // Queries over the box and the dragged band only: too few still points for a support plane, so the fallback
  // keeps every point of the object's group (the band pulls the centre towards +x) instead of failing or keeping
  // none.
  TabletopScene scene;
  scene.box_motion.translation() = Eigen::Vector3d(0.04, 0.0, 0.0);
  scene.drag_table = true;
  scene.query_min = 120;
  scene.query_max = 144;  // 6 x 6 queries: the box's top (5 x 5), the band (5) and one row of table (6)
  t2a::policy::TrackPlannerOptions o;
  o.planar_motion = true;
  const auto tracks = scene.tracks();
  const auto depth = scene.depth();
  const auto p =
      t2a::policy::plan_from_tracks(tracks, depth, scene.camera, scene.camera_to_base, TabletopScene::e0(), 1.0, o);
  ASSERT_TRUE(p.ok) << p.message;
  const auto moving = p.rigid.moving;
  const auto plane =
      t2a::policy::support_plane_of_still_points(tracks, moving, depth, scene.camera, scene.camera_to_base, o);
  EXPECT_FALSE(plane.found);
  o.support_margin = 0.0;  // the whole group's centroid
  const auto whole =
      t2a::policy::plan_from_tracks(tracks, depth, scene.camera, scene.camera_to_base, TabletopScene::e0(), 1.0, o);
  ASSERT_TRUE(whole.ok) << whole.message;
  EXPECT_LT((p.object_centre_in_camera - whole.object_centre_in_camera).norm(), 1e-12);
  const Eigen::Vector3d centre = scene.camera_to_base * p.object_centre_in_camera;
  EXPECT_GT(centre.x(), 0.503);                  // five band points of thirty, 4.4 cm beside the box's centre
  EXPECT_LT(centre.z(), scene.box_top - 0.005);  // and down at the table's height
}
