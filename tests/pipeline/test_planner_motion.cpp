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
#include <string>

namespace planner_motion_test {  // named: the tests build as one unity translation unit

using t2a::Pose;
using t2a_test::TabletopScene;

constexpr double kDeg = M_PI / 180.0;

using t2a::policy::MotionModel;

t2a::policy::TrackPlan plan(const TabletopScene& scene, MotionModel motion) {
  t2a::policy::TrackPlannerOptions o;
  o.motion = motion;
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

// A lift of `lift` m with a tilt of 12 degrees about x and a turn of 10 degrees about z, about the box's centre,
// which also moves 1 cm along x.
Pose lift_tilt_turn(const TabletopScene& scene, double lift) {
  Pose m = Pose::Identity();
  m.linear() = (Eigen::AngleAxisd(10.0 * kDeg, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(12.0 * kDeg, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  m.translation() = scene.box_centre - m.linear() * scene.box_centre + Eigen::Vector3d(0.01, 0.0, lift);
  return m;
}

// kAuto's evidence, for failure messages.
std::string describe(const t2a::policy::MotionModelEvidence& e) {
  return "step " + std::to_string(e.step) + ", lift " + std::to_string(e.lift) + " m, tilt " +
         std::to_string(e.tilt / kDeg) + " deg, lowest " + std::to_string(e.lowest) + " m, tracks " +
         std::to_string(e.full_rms_px) + " px from the full motion and " + std::to_string(e.planar_rms_px) +
         " px from the planar refit";
}

}  // namespace planner_motion_test

using planner_motion_test::angle_deg;
using planner_motion_test::kDeg;
using planner_motion_test::motion_in_base;
using planner_motion_test::plan;
using planner_motion_test::planar;
using t2a::Pose;
using t2a::policy::MotionModel;
using t2a_test::TabletopScene;

TEST(PlannerMotion, APlanarTurnAndASubCentimetreShiftAreRecoveredByThePlanarRefit) {
  TabletopScene scene;
  scene.box_half = 0.05;  // 10 cm: 30 px across, about fifty queries on its top
  scene.box_motion = planar(20.0, 0.007, -0.004);
  scene.track_noise_px = 0.3;
  const auto p = plan(scene, MotionModel::kPlanar);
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
  const Pose motion = planner_motion_test::lift_tilt_turn(scene, 0.04);
  scene.box_motion = motion;
  const auto full = plan(scene, MotionModel::kFull);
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
  const auto flat = plan(scene, MotionModel::kPlanar);
  ASSERT_TRUE(flat.ok) << flat.message;
  const Pose grasp = flat.waypoints[2].ee_in_base, last = flat.steps.back().ee_in_base;
  EXPECT_NEAR(last.translation().z(), grasp.translation().z(), 1e-9);
  EXPECT_GT(full.steps.back().ee_in_base.translation().z() - grasp.translation().z(), 0.03);
  const auto yaw = t2a::geometry::planar_part(flat.motions.back(), scene.camera_to_base, flat.object_centre_in_camera);
  EXPECT_NEAR(yaw.yaw / kDeg, 10.0, 1.5);
  EXPECT_EQ(full.motion_model, MotionModel::kFull);
  EXPECT_EQ(flat.motion_model, MotionModel::kPlanar);
  EXPECT_FALSE(full.motion_evidence.tested || flat.motion_evidence.tested);  // only kAuto tests
}

TEST(PlannerMotion, AutoKeepsTheFullMotionOfALiftAndTheRefitOfASlide) {
  // A lift of 8 cm with the tilt and turn of the test above, from exact tracks: seen from straight above only as
  // the box's top growing and foreshortening (about a pixel at its edges), which the planar refit cannot follow
  // and the full motion can.
  TabletopScene lift;
  lift.box_half = 0.05;
  lift.box_motion = planner_motion_test::lift_tilt_turn(lift, 0.08);
  const auto lifted = plan(lift, MotionModel::kAuto);
  ASSERT_TRUE(lifted.ok) << lifted.message;
  const auto& e = lifted.motion_evidence;
  ASSERT_TRUE(e.tested);
  EXPECT_TRUE(e.leaves_support) << planner_motion_test::describe(e);
  EXPECT_EQ(lifted.motion_model, MotionModel::kFull);
  const auto full = plan(lift, MotionModel::kFull);
  ASSERT_EQ(lifted.motions.size(), full.motions.size());
  for (size_t t = 0; t < full.motions.size(); ++t)
    EXPECT_LT((lifted.motions[t].isometry().matrix() - full.motions[t].isometry().matrix()).norm(), 1e-12);
  EXPECT_GT(lifted.steps.back().ee_in_base.translation().z() - lifted.waypoints[2].ee_in_base.translation().z(), 0.07);

  // A pour: the box tipped 40 degrees about its bottom edge (its +x side rises), which keeps its footprint on the
  // table at the edge and above it elsewhere.
  TabletopScene pour;
  pour.box_half = 0.05;
  const Eigen::Vector3d edge(0.5 - pour.box_half, 0.0, 0.0);
  Pose tip = Pose::Identity();
  tip.linear() = Eigen::AngleAxisd(-40.0 * kDeg, Eigen::Vector3d::UnitY()).toRotationMatrix();
  tip.translation() = edge - tip.linear() * edge;
  pour.box_motion = tip;
  const auto poured = plan(pour, MotionModel::kAuto);
  ASSERT_TRUE(poured.ok) << poured.message;
  const auto& pe = poured.motion_evidence;
  EXPECT_TRUE(pe.leaves_support) << planner_motion_test::describe(pe);
  EXPECT_EQ(poured.motion_model, MotionModel::kFull);
  EXPECT_GT(pe.lowest, -0.01);

  // A turn and a slide with track noise of 0.3 and 1.5 px: whatever lift PnP reads into the noise, the planar refit
  // explains the tracks as well, and auto plans what kPlanar plans.
  for (const double noise : {0.3, 1.5}) {
    SCOPED_TRACE(noise);
    TabletopScene slide;
    slide.box_half = 0.05;
    slide.box_motion = planar(20.0, 0.03, -0.02);
    slide.track_noise_px = noise;
    const auto slid = plan(slide, MotionModel::kAuto);
    ASSERT_TRUE(slid.ok) << slid.message;
    const auto& s = slid.motion_evidence;
    EXPECT_TRUE(s.tested);
    EXPECT_FALSE(s.leaves_support) << planner_motion_test::describe(s);
    EXPECT_EQ(slid.motion_model, MotionModel::kPlanar);
    const auto flat = plan(slide, MotionModel::kPlanar);
    ASSERT_EQ(slid.steps.size(), flat.steps.size());
    EXPECT_LT((slid.steps.back().ee_in_base.matrix() - flat.steps.back().ee_in_base.matrix()).norm(), 1e-12);
  }
}

TEST(PlannerMotion, AutoDoesNotFollowAMotionIntoTheTable) {
  // Exact tracks of the box sinking 8 cm while it slides: its footprint ends 8 cm below the table, its top 2 cm. The
  // full motion fits them and the refit does not, but no object goes through its support: the error is the
  // tracks', and auto plans the planar motion.
  TabletopScene scene;
  scene.box_half = 0.05;
  Pose motion = Pose::Identity();
  motion.translation() = Eigen::Vector3d(0.03, 0.0, -0.08);
  scene.box_motion = motion;
  const auto p = plan(scene, MotionModel::kAuto);
  ASSERT_TRUE(p.ok) << p.message;
  const auto& e = p.motion_evidence;
  EXPECT_FALSE(e.leaves_support);
  EXPECT_EQ(p.motion_model, MotionModel::kPlanar);
  EXPECT_LT(e.lowest, -0.01);  // the step it reports: the deepest into the table, the last
  EXPECT_EQ(e.step, scene.steps - 1);
  EXPECT_LT(e.lift, -0.07);
  EXPECT_GT(e.planar_rms_px, 1.5 * e.full_rms_px + 0.25);
  // Without the support test it would have kept the dive.
  t2a::policy::TrackPlannerOptions o;
  o.motion = MotionModel::kAuto;
  o.rigid.min_motion = 0.005;
  o.motion_test.max_sink = 1.0;
  const auto dive = t2a::policy::plan_from_tracks(scene.tracks(), scene.depth(), scene.camera, scene.camera_to_base,
                                                  TabletopScene::e0(), 1.0, o);
  EXPECT_EQ(dive.motion_model, MotionModel::kFull);
}

TEST(PlannerMotion, AutoRefusesATestThatCannotDecide) {
  TabletopScene scene;
  t2a::policy::TrackPlannerOptions o;
  o.motion = MotionModel::kAuto;
  o.motion_test.min_gain_ratio = 0.5;  // a planar refit "worse" than the full motion by less than nothing
  EXPECT_THROW(t2a::policy::plan_from_tracks(scene.tracks(), scene.depth(), scene.camera, scene.camera_to_base,
                                             TabletopScene::e0(), 1.0, o),
               t2a::InvalidArgument);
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
  o.motion = t2a::policy::MotionModel::kPlanar;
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
