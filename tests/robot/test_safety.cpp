#include <track2act/robot/safety.hpp>

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <thread>
#include <vector>

namespace {

using t2a::robot::CommandId;
using t2a::robot::LimitEvent;
using t2a::robot::Pose;
using t2a::robot::SafeRobot;
using t2a::robot::SafetyLimits;

// Records what reaches the adapter; the end effector jumps to each target.
class JumpingRobot final : public t2a::robot::RobotInterface {
 public:
  void activate() override { active = true; }
  void deactivate() override { active = false; }
  bool is_active() const override { return active; }
  t2a::ToolFrame tool_frame() const override { return tool; }
  t2a::robot::Observation capture() override {
    t2a::robot::Observation obs;
    obs.ee_in_base = ee;
    obs.gripper_opening = gripper;
    return obs;
  }
  CommandId send_ee_pose(const Pose& target, double) override {
    sent.push_back(target);
    ee = target;
    return static_cast<CommandId>(sent.size());
  }
  t2a::robot::WaitResult wait(CommandId, double) override { return t2a::robot::WaitResult::kDone; }
  void set_gripper(double opening) override { gripper = opening; }
  void stop() override { ++stops; }

  t2a::ToolFrame tool;  // default: the end-effector origin, approaching along z
  bool active = false;
  Pose ee = Pose::Identity();
  double gripper = 1.0;
  std::vector<Pose> sent;
  std::atomic<int> stops{0};
};

Pose pose_at(double x, double y, double z) {
  Pose p = Pose::Identity();
  p.translation() = Eigen::Vector3d(x, y, z);
  return p;
}

struct SafetyFixture : ::testing::Test {
  void SetUp() override {
    fake.ee = pose_at(0.5, 0.0, 0.3);
    fake.active = true;
  }
  JumpingRobot fake;
  double now = 0.0;
  SafeRobot::Clock clock = [this] { return now; };
};

using Safety = SafetyFixture;

TEST_F(Safety, PassesASmallCommandUnchanged) {
  SafeRobot robot(fake, SafetyLimits{}, clock);
  robot.capture();
  const auto report = robot.command_ee_pose(pose_at(0.52, 0.01, 0.3), 0.2);
  EXPECT_TRUE(report.sent);
  EXPECT_TRUE(report.events.empty()) << report.message;
  ASSERT_EQ(fake.sent.size(), 1u);
  EXPECT_TRUE(fake.sent[0].isApprox(pose_at(0.52, 0.01, 0.3)));
}

TEST_F(Safety, RejectsCommandsWhileInactive) {
  SafeRobot robot(fake, SafetyLimits{}, clock);
  robot.capture();
  fake.active = false;
  const auto report = robot.command_ee_pose(pose_at(0.5, 0, 0.3), 0.2);
  EXPECT_FALSE(report.sent);
  EXPECT_TRUE(report.tripped(LimitEvent::kInactive));
  EXPECT_TRUE(robot.command_gripper(0.5).tripped(LimitEvent::kInactive));
  EXPECT_TRUE(fake.sent.empty());
  EXPECT_EQ(fake.gripper, 1.0);
}

TEST_F(Safety, RejectsCommandsBeforeAnyObservation) {
  SafeRobot robot(fake, SafetyLimits{}, clock);
  const auto report = robot.command_ee_pose(pose_at(0.5, 0, 0.3), 0.2);
  EXPECT_FALSE(report.sent);
  EXPECT_TRUE(report.tripped(LimitEvent::kNoObservation));
}

TEST_F(Safety, RejectsNonFiniteTargetsDurationsAndGripperValues) {
  SafeRobot robot(fake, SafetyLimits{}, clock);
  robot.capture();
  Pose bad = pose_at(0.5, 0, 0.3);
  bad.translation().y() = std::nan("");
  EXPECT_TRUE(robot.command_ee_pose(bad, 0.2).tripped(LimitEvent::kNonFinite));
  EXPECT_TRUE(robot.command_ee_pose(pose_at(0.5, 0, 0.3), INFINITY).tripped(LimitEvent::kNonFinite));
  EXPECT_TRUE(robot.command_ee_pose(pose_at(0.5, 0, 0.3), 0.0).tripped(LimitEvent::kBadDuration));
  EXPECT_TRUE(robot.command_gripper(std::nan("")).tripped(LimitEvent::kNonFinite));
  EXPECT_TRUE(fake.sent.empty());
  EXPECT_EQ(robot.limit_log().size(), 4u);
}

TEST_F(Safety, ClampsTargetsIntoTheWorkspace) {
  SafetyLimits limits;
  limits.workspace = Eigen::AlignedBox3d(Eigen::Vector3d(0.3, -0.2, 0.0), Eigen::Vector3d(0.7, 0.2, 0.5));
  limits.max_translation_per_command = 1.0;
  SafeRobot robot(fake, limits, clock);
  robot.capture();
  const auto report = robot.command_ee_pose(pose_at(0.5, 0.6, 0.3), 0.2);
  EXPECT_TRUE(report.sent);
  EXPECT_TRUE(report.tripped(LimitEvent::kWorkspace));
  EXPECT_NE(report.message.find("workspace"), std::string::npos);
  EXPECT_NEAR(fake.sent.at(0).translation().y(), 0.2, 1e-12);
}

// The box bounds the tool point, not the wrist: a gripper pointing down whose jaws close 10 cm below its frame is
// stopped with its jaws, not its wrist, at the table (z = 0); turned, the tool point moves with the turn.
TEST_F(Safety, TheWorkspaceBoundsTheToolPoint) {
  fake.tool = t2a::ToolFrame::approach_along_z(0.1);
  fake.ee.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();  // z down
  SafetyLimits limits;
  limits.workspace = Eigen::AlignedBox3d(Eigen::Vector3d(0.3, -0.2, 0.0), Eigen::Vector3d(0.7, 0.2, 0.5));
  limits.max_translation_per_command = 1.0;
  limits.max_rotation_per_command = 4.0;
  SafeRobot robot(fake, limits, clock);
  EXPECT_TRUE(robot.tool_frame().tool_in_ee.isApprox(fake.tool.tool_in_ee));
  robot.capture();
  Pose target = fake.ee;
  target.translation().z() = 0.05;  // the wrist 5 cm above the table, the jaws 5 cm into it
  auto report = robot.command_ee_pose(target, 0.2);
  EXPECT_TRUE(report.tripped(LimitEvent::kWorkspace)) << report.message;
  EXPECT_NE(report.message.find("tool point"), std::string::npos) << report.message;
  EXPECT_NEAR(fake.sent.at(0).translation().z(), 0.1, 1e-12);
  EXPECT_TRUE(fake.sent.at(0).linear().isApprox(target.linear(), 1e-12));  // shifted, not turned
  target.translation().z() = 0.15;
  report = robot.command_ee_pose(target, 0.2);
  EXPECT_FALSE(report.tripped(LimitEvent::kWorkspace)) << report.message;
  // Pointing up at the box's top, the same wrist height puts the jaws above it.
  target.linear().setIdentity();
  target.translation().z() = 0.45;
  report = robot.command_ee_pose(target, 0.2);
  EXPECT_TRUE(report.tripped(LimitEvent::kWorkspace)) << report.message;
  EXPECT_NEAR(fake.sent.back().translation().z(), 0.4, 1e-12);
}

TEST_F(Safety, ARobotWithAnInvalidToolFrameIsRefused) {
  fake.tool.tool_in_ee.translation() = Eigen::Vector3d(0.0, 0.0, NAN);
  EXPECT_THROW(SafeRobot(fake, SafetyLimits{}, clock), t2a::InvalidArgument);
}

TEST_F(Safety, LimitsTranslationPerCommand) {
  SafetyLimits limits;
  limits.max_translation_per_command = 0.05;
  SafeRobot robot(fake, limits, clock);
  robot.capture();
  const auto report = robot.command_ee_pose(pose_at(0.7, 0.0, 0.3), 0.2);
  EXPECT_TRUE(report.tripped(LimitEvent::kTranslationStep));
  EXPECT_NEAR((fake.sent.at(0).translation() - Eigen::Vector3d(0.5, 0, 0.3)).norm(), 0.05, 1e-12);
  EXPECT_NEAR(fake.sent.at(0).translation().x(), 0.55, 1e-12);  // along the requested direction
}

TEST_F(Safety, LimitsRotationPerCommand) {
  SafetyLimits limits;
  limits.max_rotation_per_command = 0.1;
  SafeRobot robot(fake, limits, clock);
  robot.capture();
  Pose target = fake.ee;
  target.linear() = Eigen::AngleAxisd(0.8, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const auto report = robot.command_ee_pose(target, 0.2);
  EXPECT_TRUE(report.tripped(LimitEvent::kRotationStep));
  const Eigen::AngleAxisd turned(fake.sent.at(0).linear());
  EXPECT_NEAR(turned.angle(), 0.1, 1e-9);
  EXPECT_NEAR(std::abs(turned.axis().z()), 1.0, 1e-9);
}

TEST_F(Safety, RejectModeSendsNothingOnAViolation) {
  SafetyLimits limits;
  limits.action = SafetyLimits::Action::kReject;
  SafeRobot robot(fake, limits, clock);
  robot.capture();
  const auto report = robot.command_ee_pose(pose_at(0.9, 0.0, 0.3), 0.2);
  EXPECT_FALSE(report.sent);
  EXPECT_TRUE(report.tripped(LimitEvent::kTranslationStep));
  EXPECT_NE(report.message.find("rejected"), std::string::npos);
  EXPECT_TRUE(fake.sent.empty());
  EXPECT_FALSE(robot.command_gripper(1.5).sent);
}

TEST_F(Safety, ClampsTheGripperOpeningIntoZeroToOne) {
  SafeRobot robot(fake, SafetyLimits{}, clock);
  const auto report = robot.command_gripper(-0.3);
  EXPECT_TRUE(report.tripped(LimitEvent::kGripperRange));
  EXPECT_EQ(fake.gripper, 0.0);
}

TEST_F(Safety, WatchdogStopsTheRobotWhenCommandsStop) {
  SafetyLimits limits;
  limits.watchdog_timeout = 0.5;
  SafeRobot robot(fake, limits, clock);
  robot.capture();
  robot.command_ee_pose(pose_at(0.51, 0, 0.3), 0.2);
  now = 0.4;
  EXPECT_FALSE(robot.check_watchdog());
  now = 0.6;
  EXPECT_TRUE(robot.check_watchdog());
  EXPECT_EQ(fake.stops, 1);
  EXPECT_FALSE(robot.check_watchdog());  // stopped: nothing more to do until the next command
  EXPECT_EQ(robot.limit_log().back().event, LimitEvent::kWatchdog);
}

TEST_F(Safety, WatchdogThreadStopsAHungLoopOnTheWallClock) {
  SafetyLimits limits;
  limits.watchdog_timeout = 0.05;
  limits.watchdog_thread = true;
  SafeRobot robot(fake, limits);
  robot.capture();
  robot.command_ee_pose(pose_at(0.51, 0, 0.3), 0.2);
  for (int i = 0; i < 200 && fake.stops == 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_EQ(fake.stops, 1);
}

TEST(SafetyLimits, InvalidLimitsAreRefused) {
  SafetyLimits limits;
  limits.max_translation_per_command = 0.0;
  EXPECT_THROW(limits.validate(), t2a::InvalidArgument);
  limits = SafetyLimits{};
  limits.workspace = Eigen::AlignedBox3d();  // empty
  EXPECT_THROW(limits.validate(), t2a::InvalidArgument);
}

TEST(Depth, Uint16DepthConvertsWithItsScale) {
  t2a::io::Image16 raw(2, 1, 1);
  raw.pixels = {0, 1500};
  const auto depth = t2a::robot::depth_from_u16(raw, 0.001);
  EXPECT_EQ(depth.pixels[0], 0.0f);
  EXPECT_FLOAT_EQ(depth.pixels[1], 1.5f);
  EXPECT_THROW(t2a::robot::depth_from_u16(raw, 0.0), t2a::InvalidArgument);
}

}  // namespace
