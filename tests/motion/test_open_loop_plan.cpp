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
  const Pose e1 = t2a::policy::grasp_pose(e0, Eigen::Vector3d(0.5, 0.0, 0.05), 0.02);
  EXPECT_TRUE(e1.linear().isApprox(e0.linear()));
  EXPECT_TRUE(e1.translation().isApprox(Eigen::Vector3d(0.5, 0.0, 0.07)));  // backed off against z (up)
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

TEST(OpenLoopPlan, BadInputIsRefused) {
  EXPECT_THROW(t2a::policy::open_loop_plan({}, Pose::Identity(), Pose::Identity(), Eigen::Vector3d::Zero()),
               t2a::InvalidArgument);
  Se3d bad;
  bad.translation().x() = NAN;
  EXPECT_THROW(t2a::policy::open_loop_plan({Se3d(), bad}, Pose::Identity(), Pose::Identity(), Eigen::Vector3d::Zero()),
               t2a::InvalidArgument);
}
