#include <track2act/core/tool_frame.hpp>

#include <gtest/gtest.h>

#include <cmath>

using t2a::Pose;
using t2a::ToolFrame;

namespace {

Pose some_pose() {
  Pose p = Pose::Identity();
  p.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()).toRotationMatrix();
  p.translation() = Eigen::Vector3d(0.4, -0.2, 0.3);
  return p;
}

}  // namespace

TEST(ToolFrame, TheTwoConventionsNameTheirAxes) {
  const ToolFrame z = ToolFrame::approach_along_z(0.06);
  EXPECT_TRUE(z.approach_axis().isApprox(Eigen::Vector3d::UnitZ()));
  EXPECT_TRUE(z.closing_axis().isApprox(Eigen::Vector3d::UnitY()));
  EXPECT_TRUE(z.point().isApprox(Eigen::Vector3d(0, 0, 0.06)));
  const ToolFrame x = ToolFrame::approach_along_x(0.2);  // Spot's hand: out of the gripper along x, jaws along z
  EXPECT_TRUE(x.approach_axis().isApprox(Eigen::Vector3d::UnitX()));
  EXPECT_TRUE(x.closing_axis().isApprox(Eigen::Vector3d::UnitZ()));
  EXPECT_TRUE(x.point().isApprox(Eigen::Vector3d(0.2, 0, 0)));
  EXPECT_NEAR(x.tool_in_ee.linear().determinant(), 1.0, 1e-12);
}

TEST(ToolFrame, ToolAndEndEffectorPosesConvertBothWays) {
  const ToolFrame x = ToolFrame::approach_along_x(0.2);
  const Pose ee = some_pose();
  const Pose tool = x.tool_pose(ee);
  EXPECT_TRUE((ee * Eigen::Vector3d(0.2, 0, 0)).isApprox(tool.translation(), 1e-12));
  EXPECT_TRUE((ee.linear() * Eigen::Vector3d::UnitX()).isApprox(tool.linear().col(2), 1e-12));
  EXPECT_TRUE(x.ee_pose(tool).isApprox(ee, 1e-12));
}

// Two robots whose end-effector poses put their tools at the same pose differ by end_effector_offset.
TEST(ToolFrame, TheOffsetMapsOneRobotsPosesToAnothersForTheSameTool) {
  const ToolFrame spot = ToolFrame::approach_along_x(0.2), sim = ToolFrame::approach_along_z(0.06);
  const Pose hand = some_pose();
  const Pose gripper = hand * t2a::end_effector_offset(spot, sim);
  EXPECT_TRUE(sim.tool_pose(gripper).isApprox(spot.tool_pose(hand), 1e-12));
  EXPECT_TRUE((gripper * t2a::end_effector_offset(sim, spot)).isApprox(hand, 1e-12));
  EXPECT_TRUE(t2a::end_effector_offset(sim, sim).matrix() == Pose::Identity().matrix());  // exactly the same
}

TEST(ToolFrame, BadFramesAreRefusedByName) {
  ToolFrame t;
  t.tool_in_ee.linear() = Eigen::Vector3d(1.0, 1.0, -1.0).asDiagonal();  // a reflection
  EXPECT_THROW(t.validate(), t2a::InvalidArgument);
  t = ToolFrame{};
  t.tool_in_ee.translation().x() = NAN;
  EXPECT_THROW(t.validate(), t2a::InvalidArgument);
  EXPECT_THROW(ToolFrame::approach_along_z(2.0), t2a::InvalidArgument);  // a tool point 2 m from the wrist
  try {
    ToolFrame::approach_along_x(INFINITY);
    FAIL() << "an infinite reach was accepted";
  } catch (const t2a::InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("not finite"), std::string::npos) << e.what();
  }
}

TEST(ToolFrame, ParsesTheNamesAPolicysMetadataUses) {
  EXPECT_TRUE(t2a::parse_tool_frame("approach_along_z 0.06")
                  .tool_in_ee.isApprox(ToolFrame::approach_along_z(0.06).tool_in_ee, 0.0));
  EXPECT_TRUE(t2a::parse_tool_frame("approach_along_x 0.2")
                  .tool_in_ee.isApprox(ToolFrame::approach_along_x(0.2).tool_in_ee, 0.0));
  for (const char* bad : {"", "approach_along_z", "approach_along_z ", "approach_along_z 0.06 m", "along_z 0.06",
                          "approach_along_z nan", "approach_along_x -3"}) {
    try {
      t2a::parse_tool_frame(bad);
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const t2a::InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find(std::string("'") + bad + "'"), std::string::npos) << e.what();
    }
  }
}
