#include <track2act/policy/open_loop_plan.hpp>

#include <gtest/gtest.h>

using t2a::geometry::Se3d;
using t2a::policy::Pose;

namespace {

Pose camera_to_base() {  // a camera 0.6 m up, looking forward and down at the table
  Pose c = Pose::Identity();
  c.linear() = (Eigen::AngleAxisd(-M_PI / 2 - 0.6, Eigen::Vector3d::UnitX())).toRotationMatrix();
  c.translation() = Eigen::Vector3d(0.0, 0.0, 0.6);
  return c;
}

}  // namespace

TEST(OpenLoopPlan, GraspKeepsTheOrientationAndSitsAtTheObjectCentre) {
  Pose e0 = Pose::Identity();
  e0.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();  // z down
  e0.translation() = Eigen::Vector3d(0.3, 0.1, 0.4);
  const Pose e1 = t2a::policy::grasp_pose(e0, Eigen::Vector3d(0.5, 0.0, 0.05), t2a::ToolFrame::approach_along_z(0.02));
  EXPECT_TRUE(e1.linear().isApprox(e0.linear()));
  EXPECT_TRUE(e1.translation().isApprox(Eigen::Vector3d(0.5, 0.0, 0.07)));  // backed off against z (up)
}

// Spot's hand frame approaches along its x axis: pointing down (x = -z of the base), its tool point 0.2 m along x
// goes to the object and the pre-grasp waits above it. A z-approach tool would put the pre-grasp beside the object,
// across the jaws.
TEST(OpenLoopPlan, AHandThatApproachesAlongXGraspsFromAbove) {
  Pose e0 = Pose::Identity();
  e0.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();  // x down
  ASSERT_TRUE((e0.linear() * Eigen::Vector3d::UnitX()).isApprox(-Eigen::Vector3d::UnitZ()));
  e0.translation() = Eigen::Vector3d(0.3, 0.1, 0.5);
  const Eigen::Vector3d centre(0.6, -0.1, 0.04);
  std::vector<Se3d> motions(2);
  motions[1].translation() = Eigen::Vector3d(0.1, 0.0, 0.0);
  t2a::policy::PlanOptions options;
  options.tool = t2a::ToolFrame::approach_along_x(0.2);
  const auto plan = t2a::policy::open_loop_plan(motions, Pose::Identity(), e0, centre, options);
  ASSERT_EQ(plan.size(), 4u);
  EXPECT_TRUE(options.tool.tool_pose(plan[1].ee_in_base).translation().isApprox(centre, 1e-12));
  EXPECT_TRUE(plan[1].ee_in_base.translation().isApprox(centre + Eigen::Vector3d(0, 0, 0.2), 1e-12));
  EXPECT_TRUE(plan[0].ee_in_base.translation().isApprox(centre + Eigen::Vector3d(0, 0, 0.28), 1e-12));
  EXPECT_TRUE(plan[3].ee_in_base.translation().isApprox(centre + Eigen::Vector3d(0.1, 0, 0.2), 1e-12));
  options.tool = t2a::ToolFrame::approach_along_z(0.2);  // the wrong convention for this hand
  const auto wrong = t2a::policy::open_loop_plan(motions, Pose::Identity(), e0, centre, options);
  EXPECT_NEAR(wrong[0].ee_in_base.translation().z(), wrong[1].ee_in_base.translation().z(), 1e-12);
  EXPECT_GT((wrong[1].ee_in_base.translation() - plan[1].ee_in_base.translation()).norm(), 0.25);
}

TEST(OpenLoopPlan, AnInvalidToolFrameIsRefused) {
  std::vector<Se3d> motions(2);
  t2a::policy::PlanOptions options;
  options.tool.tool_in_ee.linear() = Eigen::Vector3d(1.0, 1.0, 2.0).asDiagonal();  // not a rotation
  EXPECT_THROW(
      t2a::policy::open_loop_plan(motions, Pose::Identity(), Pose::Identity(), Eigen::Vector3d::Zero(), options),
      t2a::InvalidArgument);
}

TEST(OpenLoopPlan, CarriesTheGraspAlongTheObjectMotionInTheBaseFrame) {
  const Pose C = camera_to_base();
  Pose e0 = Pose::Identity();
  e0.translation() = Eigen::Vector3d(0.2, 0.0, 0.3);
  const Eigen::Vector3d centre_base(0.5, 0.05, 0.1);
  const Eigen::Vector3d centre_cam = C.inverse() * centre_base;
  // The object slides 10 cm along base x: in the camera frame that motion is C^-1 (translate x) C.
  Pose slide = Pose::Identity();
  slide.translation() = Eigen::Vector3d(0.1, 0.0, 0.0);
  const Pose in_camera = C.inverse() * slide * C;
  const std::vector<Se3d> motions = {Se3d(), Se3d(in_camera.linear(), in_camera.translation())};
  const auto plan = t2a::policy::open_loop_plan(motions, C, e0, centre_cam);
  ASSERT_EQ(plan.size(), 4u);  // pre-grasp, grasp open, grasp closed, one motion step
  EXPECT_EQ(plan[0].phase, t2a::policy::PlanPhase::kPreGrasp);
  EXPECT_TRUE(plan[1].ee_in_base.translation().isApprox(centre_base, 1e-9));
  EXPECT_EQ(plan[1].gripper_opening, 1.0);
  EXPECT_EQ(plan[2].gripper_opening, 0.0);
  EXPECT_TRUE(plan[3].ee_in_base.translation().isApprox(centre_base + Eigen::Vector3d(0.1, 0, 0), 1e-9));
  EXPECT_TRUE(plan[3].ee_in_base.linear().isApprox(e0.linear(), 1e-9));
  EXPECT_EQ(plan[3].gripper_opening, 0.0);
  // The pre-grasp waits 8 cm back along the approach axis (e0's z).
  EXPECT_TRUE(plan[0].ee_in_base.translation().isApprox(centre_base - 0.08 * e0.linear().col(2), 1e-9));
}

TEST(OpenLoopPlan, RotatingObjectsRotateTheGripperWithThem) {
  const Pose C = Pose::Identity();
  const Eigen::Vector3d centre(0.0, 0.0, 1.0);
  // A door-like turn of 30 degrees about a vertical axis 0.2 m to the left of the grasp.
  const Eigen::Vector3d pivot(-0.2, 0.0, 1.0);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.5236, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const std::vector<Se3d> motions = {Se3d(), Se3d(R, pivot - R * pivot)};
  t2a::policy::PlanOptions options;
  options.pre_grasp_offset = 0.0;
  const auto plan = t2a::policy::open_loop_plan(motions, C, Pose::Identity(), centre, options);
  ASSERT_EQ(plan.size(), 3u);
  EXPECT_TRUE(plan[2].ee_in_base.translation().isApprox(pivot + R * (centre - pivot), 1e-9));
  EXPECT_TRUE(plan[2].ee_in_base.linear().isApprox(R, 1e-9));
}

// A carry raises the object right after the grasp, keeps every motion that high, and lowers it onto the last one.
TEST(OpenLoopPlan, ACarryRaisesTheWholePathAndLowersOntoTheLastPose) {
  const Pose C = Pose::Identity();
  const Eigen::Vector3d centre(0.5, 0.0, 0.05);
  std::vector<Se3d> motions(4);
  for (int t = 1; t < 4; ++t) motions[t].translation() = Eigen::Vector3d(0.03 * t, 0.01 * t, 0.0);
  t2a::policy::PlanOptions options;
  options.pre_grasp_offset = 0.0;
  const auto flat = t2a::policy::open_loop_plan(motions, C, Pose::Identity(), centre, options);
  options.carry_height = 0.01;
  const auto carried = t2a::policy::open_loop_plan(motions, C, Pose::Identity(), centre, options);
  ASSERT_EQ(flat.size(), 5u);     // grasp open, grasp closed, three motions
  ASSERT_EQ(carried.size(), 7u);  // and the lift after the grasp, the lowering at the end
  const Eigen::Vector3d up(0.0, 0.0, 0.01);
  EXPECT_TRUE(carried[2].ee_in_base.translation().isApprox(flat[1].ee_in_base.translation() + up, 1e-12));
  EXPECT_EQ(carried[2].gripper_opening, 0.0);
  for (int t = 0; t < 3; ++t) {
    EXPECT_TRUE(carried[3 + t].ee_in_base.translation().isApprox(flat[2 + t].ee_in_base.translation() + up, 1e-12));
    EXPECT_TRUE(carried[3 + t].ee_in_base.linear().isApprox(flat[2 + t].ee_in_base.linear(), 1e-12));
  }
  EXPECT_TRUE(carried.back().ee_in_base.isApprox(flat.back().ee_in_base, 1e-12));
  EXPECT_EQ(carried.back().phase, t2a::policy::PlanPhase::kMove);
  for (double bad : {-0.01, 1.0, static_cast<double>(NAN)}) {
    options.carry_height = bad;
    EXPECT_THROW(t2a::policy::open_loop_plan(motions, C, Pose::Identity(), centre, options), t2a::InvalidArgument)
        << bad;
  }
}

TEST(OpenLoopPlan, BadInputIsRefused) {
  EXPECT_THROW(t2a::policy::open_loop_plan({}, Pose::Identity(), Pose::Identity(), Eigen::Vector3d::Zero()),
               t2a::InvalidArgument);
  Se3d bad;
  bad.translation().x() = NAN;
  EXPECT_THROW(t2a::policy::open_loop_plan({Se3d(), bad}, Pose::Identity(), Pose::Identity(), Eigen::Vector3d::Zero()),
               t2a::InvalidArgument);
}

TEST(DensifyPlan, StepsStayWithinTheLimitsAndEndOnEveryWaypoint) {
  using t2a::policy::PlanPhase;
  using t2a::policy::PlanStep;
  Pose e0 = Pose::Identity();
  e0.translation() = Eigen::Vector3d(0.3, 0.0, 0.3);
  Pose a = e0;
  a.translation() = Eigen::Vector3d(0.5, 0.1, 0.1);
  Pose b = a;
  b.linear() = Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const std::vector<PlanStep> waypoints = {
      {a, 1.0, PlanPhase::kGrasp}, {a, 0.0, PlanPhase::kGrasp}, {b, 0.0, PlanPhase::kMove}};
  t2a::policy::DensifyOptions o;
  o.max_translation = 0.03;
  o.max_rotation = 0.1;
  o.grasp_dwell_steps = 2;
  const auto steps = t2a::policy::densify_plan(waypoints, e0, 1.0, o);
  // 0.3 m to a: 10 steps; closing: 1 + 2 dwell; the 0.5 rad turn: 5 steps.
  ASSERT_EQ(steps.size(), 10u + 3u + 5u);
  Pose prev = e0;
  for (const auto& s : steps) {
    EXPECT_LE((s.ee_in_base.translation() - prev.translation()).norm(), o.max_translation + 1e-12);
    EXPECT_LE(Eigen::Quaterniond(s.ee_in_base.linear()).angularDistance(Eigen::Quaterniond(prev.linear())),
              o.max_rotation + 1e-12);
    prev = s.ee_in_base;
  }
  EXPECT_TRUE(steps[9].ee_in_base.isApprox(a));
  EXPECT_EQ(steps[8].gripper_opening, 1.0);  // the gripper changes on arrival, then holds for the dwell
  EXPECT_EQ(steps[10].gripper_opening, 0.0);
  EXPECT_EQ(steps[12].gripper_opening, 0.0);
  EXPECT_TRUE(steps[12].ee_in_base.isApprox(a));
  EXPECT_TRUE(steps.back().ee_in_base.isApprox(b));
  EXPECT_EQ(steps.back().phase, PlanPhase::kMove);
  o.max_translation = 0.0;
  EXPECT_THROW(t2a::policy::densify_plan(waypoints, e0, 1.0, o), t2a::InvalidArgument);
}
