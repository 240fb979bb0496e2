#include <track2act/robot/executor.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

using t2a::policy::ActionDelta;
using t2a::policy::ControlMode;
using t2a::policy::PlanPhase;
using t2a::policy::PlanStep;
using t2a::robot::CommandId;
using t2a::robot::Corrector;
using t2a::robot::EpisodeResult;
using t2a::robot::EpisodeStatus;
using t2a::robot::ExecutorOptions;
using t2a::robot::LimitEvent;
using t2a::robot::Observation;
using t2a::robot::Planner;
using t2a::robot::Pose;
using t2a::robot::SafeRobot;
using t2a::robot::SafetyLimits;
using t2a::robot::StepRecord;
using t2a::robot::WaitResult;

// Records what reaches the adapter; the end effector jumps to each target. Can be told to fail.
class FakeRobot final : public t2a::robot::RobotInterface {
 public:
  void activate() override {
    active = true;
    ++activations;
  }
  void deactivate() override { active = false; }
  bool is_active() const override { return active; }
  t2a::ToolFrame tool_frame() const override { return tool; }
  std::optional<std::string> why_unreachable(const Pose& pose) const override {
    return unreachable ? unreachable(pose) : std::nullopt;
  }
  Observation capture() override {
    ++captures;
    if (captures == throw_on_capture) throw t2a::IoError("camera unplugged");
    Observation obs;
    obs.ee_in_base = ee;
    if (camera_on_hand) obs.camera_to_base = ee;
    obs.gripper_opening = gripper;
    obs.timestamp = 0.2 * (captures - 1);
    return obs;
  }
  CommandId send_ee_pose(const Pose& target, double duration_s) override {
    if (static_cast<int>(sent.size()) == throw_on_send) throw std::runtime_error("arm fault");
    sent.push_back(target);
    durations.push_back(duration_s);
    ee = target;
    return static_cast<CommandId>(sent.size());
  }
  WaitResult wait(CommandId id, double timeout_s) override {
    waited.push_back(id);
    wait_timeouts.push_back(timeout_s);
    if (on_wait) on_wait(static_cast<int>(waited.size()) - 1);
    return static_cast<int>(waited.size()) - 1 == stopped_at_wait ? WaitResult::kStopped : WaitResult::kDone;
  }
  void set_gripper(double opening) override {
    grippers.push_back(opening);
    gripper = opening;
  }
  void stop() override { ++stops; }

  t2a::ToolFrame tool;  // default: the end-effector origin, approaching along z
  bool active = true;
  bool camera_on_hand = false;  // the camera's pose is the end effector's
  int activations = 0;
  int captures = 0;
  int stops = 0;
  int throw_on_capture = -1;  // 1-based capture count that throws
  int throw_on_send = -1;     // 0-based pose command that throws
  int stopped_at_wait = -1;   // 0-based wait that reports kStopped
  std::function<void(int)> on_wait;
  std::function<std::optional<std::string>(const Pose&)> unreachable;  // empty: everything is reachable
  Pose ee = Pose::Identity();
  double gripper = 1.0;
  std::vector<Pose> sent;
  std::vector<double> durations;
  std::vector<CommandId> waited;
  std::vector<double> wait_timeouts;
  std::vector<double> grippers;
};

Pose translated(double x, double y, double z) {
  Pose p = Pose::Identity();
  p.translation() = Eigen::Vector3d(x, y, z);
  return p;
}

const Pose kStart = translated(0.5, 0.0, 0.3);

// n steps from the start pose: 2 cm along x and 0.05 rad about z per step; pre-grasp, grasp (open, closed), move.
std::vector<PlanStep> line_plan(int n) {
  std::vector<PlanStep> plan;
  for (int i = 0; i < n; ++i) {
    PlanStep s;
    s.ee_in_base = kStart;
    s.ee_in_base.translation().x() += 0.02 * i;
    s.ee_in_base.linear() = Eigen::AngleAxisd(0.05 * i, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    s.phase = i == 0 ? PlanPhase::kPreGrasp : i <= 2 ? PlanPhase::kGrasp : PlanPhase::kMove;
    s.gripper_opening = i < 2 ? 1.0 : 0.0;
    plan.push_back(s);
  }
  return plan;
}

Planner returning(std::vector<PlanStep> plan) {
  return [plan](const Observation&) { return plan; };
}

// Answers with `script(step, window)` and records every call.
class ScriptedCorrector final : public Corrector {
 public:
  using Script = std::function<std::vector<ActionDelta>(int step, const std::vector<PlanStep>& window)>;
  ScriptedCorrector(int h, Script script) : h_(h), script_(std::move(script)) {}
  int horizon() const override { return h_; }
  std::vector<ActionDelta> predict(const Observation& now, int step, const std::vector<PlanStep>& window) override {
    steps.push_back(step);
    windows.push_back(window);
    seen_ee.push_back(now.ee_in_base);
    return script_(step, window);
  }
  std::optional<t2a::ToolFrame> tool_frame() const override { return tool; }
  std::optional<t2a::ToolFrame> tool;  // the gripper it was "trained" on; empty: the robot's own poses
  std::vector<int> steps;
  std::vector<std::vector<PlanStep>> windows;
  std::vector<Pose> seen_ee;

 private:
  int h_;
  Script script_;
};

ScriptedCorrector constant(int h, const ActionDelta& d) {
  return ScriptedCorrector(
      h, [h, d](int, const std::vector<PlanStep>&) { return std::vector<ActionDelta>(static_cast<size_t>(h), d); });
}

bool same_step(const PlanStep& a, const PlanStep& b) {
  return a.ee_in_base.matrix() == b.ee_in_base.matrix() && a.gripper_opening == b.gripper_opening && a.phase == b.phase;
}

bool has_event(const StepRecord& r, LimitEvent e) {
  return std::find(r.events.begin(), r.events.end(), e) != r.events.end();
}

struct Fixture : ::testing::Test {
  void SetUp() override { fake.ee = kStart; }

  SafeRobot& robot() {
    if (!safe) safe = std::make_unique<SafeRobot>(fake, limits, clock);
    return *safe;
  }
  EpisodeResult run(const ExecutorOptions& options, const Planner& planner, Corrector* corrector) {
    t2a::robot::Executor executor(robot(), options);
    return executor.run(planner, corrector);
  }
  static ExecutorOptions options(ControlMode mode, int max_steps) {
    ExecutorOptions o;
    o.mode = mode;
    o.max_steps = max_steps;
    return o;
  }

  FakeRobot fake;
  SafetyLimits limits;
  double now = 0.0;  // the watchdog's clock: stands still unless a test moves it
  SafeRobot::Clock clock = [this] { return now; };
  std::unique_ptr<SafeRobot> safe;
};

using Executor = Fixture;

TEST_F(Executor, OpenLoopExecutesThePlanPaddedWithItsLastStep) {
  fake.active = false;
  const auto plan = line_plan(4);
  const auto result = run(options(ControlMode::kOpenLoop, 6), returning(plan), nullptr);
  ASSERT_TRUE(result.ok()) << result.message;
  EXPECT_EQ(result.status, EpisodeStatus::kCompleted);
  EXPECT_TRUE(fake.active);
  EXPECT_EQ(fake.activations, 1);
  EXPECT_EQ(fake.captures, 6);  // one per step: the planning frame is step 0's
  ASSERT_EQ(fake.sent.size(), 6u);
  ASSERT_EQ(fake.grippers.size(), 6u);
  ASSERT_EQ(result.steps.size(), 6u);
  ASSERT_EQ(result.plan.size(), 4u);
  for (size_t t = 0; t < 6; ++t) {
    const PlanStep& want = plan[std::min<size_t>(t, 3)];
    EXPECT_TRUE(fake.sent[t].isApprox(want.ee_in_base, 1e-12)) << "step " << t;
    EXPECT_EQ(fake.grippers[t], want.gripper_opening) << "step " << t;
    EXPECT_DOUBLE_EQ(fake.durations[t], 0.2);
    EXPECT_DOUBLE_EQ(fake.wait_timeouts[t], 0.4);
    EXPECT_EQ(fake.waited[t], static_cast<CommandId>(t + 1));
    const StepRecord& r = result.steps[t];
    EXPECT_EQ(r.step, static_cast<int>(t));
    EXPECT_EQ(r.phase, want.phase);
    EXPECT_TRUE(r.planned_pose.isApprox(want.ee_in_base, 0.0));
    EXPECT_TRUE(r.residual.is_zero());
    EXPECT_TRUE(r.pose_sent && r.gripper_sent);
    EXPECT_TRUE(r.events.empty()) << r.message;
    ASSERT_TRUE(r.wait.has_value());
    EXPECT_EQ(*r.wait, WaitResult::kDone);
  }
  // The measured pose of a step is where the previous command took the end effector.
  EXPECT_TRUE(result.steps[0].measured_pose.isApprox(kStart, 0.0));
  EXPECT_TRUE(result.steps[3].measured_pose.isApprox(fake.sent[2], 0.0));
  EXPECT_EQ(fake.stops, 1);  // held at the end
}

TEST_F(Executor, ResidualModeWithAZeroCorrectorReproducesOpenLoopExactly) {
  const auto plan = line_plan(5);
  run(options(ControlMode::kOpenLoop, 7), returning(plan), nullptr);
  const std::vector<Pose> open_loop = fake.sent;
  const std::vector<double> open_loop_gripper = fake.grippers;

  FakeRobot other;
  other.ee = kStart;
  SafeRobot other_robot(other, limits, clock);
  auto zero = constant(4, ActionDelta{});
  const auto result = t2a::robot::Executor(other_robot, options(ControlMode::kResidual, 7)).run(returning(plan), &zero);
  ASSERT_TRUE(result.ok()) << result.message;
  ASSERT_EQ(other.sent.size(), open_loop.size());
  for (size_t t = 0; t < open_loop.size(); ++t) {
    EXPECT_EQ(other.sent[t].matrix(), open_loop[t].matrix()) << "step " << t;
  }
  EXPECT_EQ(other.grippers, open_loop_gripper);
}

TEST_F(Executor, CorrectorIsCalledOncePerStepWithItsWindowAndOnlyItsFirstActionRuns) {
  const auto plan = line_plan(3);
  ActionDelta first;
  first.translation = Eigen::Vector3d(0.01, -0.005, 0.002);
  first.rotation = Eigen::Vector3d(0.0, 0.02, -0.01);
  first.gripper = 0.25;
  ActionDelta later;  // would trip the step limit if it were ever executed
  later.translation = Eigen::Vector3d(0.3, 0.0, 0.0);
  ScriptedCorrector corrector(4, [&](int, const std::vector<PlanStep>&) {
    return std::vector<ActionDelta>{first, later, later, later};
  });
  const int steps = 5;
  const auto result = run(options(ControlMode::kResidual, steps), returning(plan), &corrector);
  ASSERT_TRUE(result.ok()) << result.message;
  ASSERT_EQ(corrector.steps.size(), static_cast<size_t>(steps));
  ASSERT_EQ(fake.sent.size(), static_cast<size_t>(steps));
  for (int t = 0; t < steps; ++t) {
    const size_t i = static_cast<size_t>(t);
    EXPECT_EQ(corrector.steps[i], t);
    const auto want_window = t2a::policy::plan_window(plan, t, 4);
    ASSERT_EQ(corrector.windows[i].size(), 4u);
    for (size_t k = 0; k < 4; ++k) EXPECT_TRUE(same_step(corrector.windows[i][k], want_window[k])) << t << "," << k;
    EXPECT_TRUE(corrector.seen_ee[i].isApprox(t == 0 ? kStart : fake.sent[i - 1], 0.0));

    const PlanStep want = t2a::policy::compose(plan[std::min<size_t>(i, 2)], first);
    EXPECT_TRUE(fake.sent[i].isApprox(want.ee_in_base, 1e-12)) << "step " << t;
    EXPECT_DOUBLE_EQ(fake.grippers[i], want.gripper_opening);
    EXPECT_TRUE(result.steps[i].residual.translation == first.translation);
    EXPECT_TRUE(result.steps[i].commanded_pose.isApprox(want.ee_in_base, 0.0));
    EXPECT_TRUE(result.steps[i].events.empty()) << result.steps[i].message;
  }
}

// A policy trained on a z-approach gripper (tool 6 cm along z) driving a hand that approaches along x (tool 20 cm
// along x): it sees the plan as its own gripper's poses for the same tool poses, and its residual is composed there.
TEST_F(Executor, ACorrectorTrainedOnAnotherToolSeesThePlanInItsOwnFrame) {
  fake.tool = t2a::ToolFrame::approach_along_x(0.2);
  const t2a::ToolFrame trained = t2a::ToolFrame::approach_along_z(0.06);
  const Pose offset = t2a::end_effector_offset(fake.tool, trained);
  const auto plan = line_plan(3);
  ActionDelta d;
  d.translation = Eigen::Vector3d(0.004, 0.0, -0.002);
  d.rotation = Eigen::Vector3d(0.0, 0.05, 0.0);
  ScriptedCorrector corrector = constant(2, d);
  corrector.tool = trained;
  const ExecutorOptions o = options(ControlMode::kResidual, 3);
  const auto result = run(o, returning(plan), &corrector);
  ASSERT_TRUE(result.ok()) << result.message;
  ASSERT_EQ(fake.sent.size(), 3u);
  for (size_t t = 0; t < 3; ++t) {
    const auto window = t2a::policy::plan_window(plan, static_cast<int>(t), 2);
    for (size_t k = 0; k < 2; ++k) {
      const PlanStep& seen = corrector.windows[t][k];
      EXPECT_TRUE(seen.ee_in_base.isApprox(window[k].ee_in_base * offset, 1e-12)) << t << "," << k;
      EXPECT_TRUE(trained.tool_pose(seen.ee_in_base).isApprox(fake.tool.tool_pose(window[k].ee_in_base), 1e-12));
    }
    // The residual moves and turns the trained gripper's frame; the hand follows so that the tool ends where that
    // gripper's tool would.
    const PlanStep in_trained{plan[t].ee_in_base * offset, plan[t].gripper_opening, plan[t].phase};
    const Pose want = t2a::policy::compose(in_trained, d).ee_in_base * offset.inverse();
    EXPECT_TRUE(fake.sent[t].isApprox(want, 1e-12)) << "step " << t;
    EXPECT_FALSE(fake.sent[t].isApprox(t2a::policy::compose(plan[t], d).ee_in_base, 1e-6)) << "step " << t;
  }
  // Naming no tool frame, the same corrector reads the hand's own poses.
  corrector.windows.clear();
  fake.sent.clear();
  corrector.tool.reset();
  ASSERT_TRUE(run(o, returning(plan), &corrector).ok());
  EXPECT_TRUE(same_step(corrector.windows[0][0], plan[0]));
  EXPECT_TRUE(fake.sent[0].isApprox(t2a::policy::compose(plan[0], d).ee_in_base, 1e-12));
}

// A robot whose base frame is not the one the corrector was trained in (as Spot's flat_body, at its body, behind the
// simulator's base frame; here 35 cm and turned by 0.3 rad, so that the test sees rotations): the corrector reads the
// plan in its own base frame and its residual moves along that frame's axes.
TEST_F(Executor, ACorrectorWithAnotherBaseFrameSeesThePlanInIt) {
  Pose base = Pose::Identity();
  base.linear() = Eigen::Matrix3d(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
  base.translation() = Eigen::Vector3d(0.35, 0.0, 0.02);
  const auto plan = line_plan(3);
  ActionDelta d;
  d.translation = Eigen::Vector3d(0.01, 0.0, 0.0);  // along the corrector's x
  ScriptedCorrector corrector = constant(2, d);
  ExecutorOptions o = options(ControlMode::kResidual, 3);
  o.corrector_base = base;
  const auto result = run(o, returning(plan), &corrector);
  ASSERT_TRUE(result.ok()) << result.message;
  ASSERT_EQ(fake.sent.size(), 3u);
  for (size_t t = 0; t < 3; ++t) {
    const auto window = t2a::policy::plan_window(plan, static_cast<int>(t), 2);
    for (size_t k = 0; k < 2; ++k) {
      EXPECT_TRUE(corrector.windows[t][k].ee_in_base.isApprox(base.inverse() * window[k].ee_in_base, 1e-12));
    }
    // 1 cm along the corrector's x is 1 cm along the turned axis in the robot's frame.
    const Eigen::Vector3d moved = fake.sent[t].translation() - plan[t].ee_in_base.translation();
    EXPECT_TRUE(moved.isApprox(base.linear() * d.translation, 1e-12)) << moved.transpose();
  }
  o.corrector_base.linear() *= 2.0;  // not a rigid transform
  EXPECT_THROW(o.validate(), t2a::InvalidArgument);
}

TEST_F(Executor, ACorrectorWithAnInvalidToolFrameIsAPolicyErrorBeforeAnythingMoves) {
  ScriptedCorrector corrector = constant(2, ActionDelta{});
  corrector.tool = t2a::ToolFrame{};
  corrector.tool->tool_in_ee.translation().z() = 3.0;  // 3 m from the wrist
  const auto result = run(options(ControlMode::kResidual, 3), returning(line_plan(3)), &corrector);
  EXPECT_EQ(result.status, t2a::robot::EpisodeStatus::kPolicyError);
  EXPECT_NE(result.message.find("tool frame"), std::string::npos) << result.message;
  EXPECT_TRUE(fake.sent.empty());
}

// In open loop the corrector is never asked: not for its actions, nor for its frame.
TEST_F(Executor, OpenLoopNeverAsksTheCorrectorForItsToolFrame) {
  ScriptedCorrector corrector = constant(2, ActionDelta{});
  corrector.tool = t2a::ToolFrame{};
  corrector.tool->tool_in_ee.translation().z() = 3.0;
  const auto result = run(options(ControlMode::kOpenLoop, 3), returning(line_plan(3)), &corrector);
  EXPECT_TRUE(result.ok()) << result.message;
  EXPECT_EQ(fake.sent.size(), 3u);
}

TEST_F(Executor, ResidualLimitsShortenTheTranslationOnlyInTheirPhases) {
  // line_plan(6): step 0 pre-grasp, 1-2 grasp, 3-5 move. A 3 cm residual, limited to 1 cm at the grasp only
  // (every command stays within SafeRobot's 5 cm per command).
  const auto plan = line_plan(6);
  ActionDelta d;
  d.translation = Eigen::Vector3d(0.018, 0.0, -0.024);  // 3 cm
  d.rotation = Eigen::Vector3d(0.0, 0.0, 0.02);
  d.gripper = 0.1;
  auto corrector = constant(2, d);
  auto o = options(ControlMode::kResidual, 6);
  o.residual_limits.grasp = 0.01;
  const auto result = run(o, returning(plan), &corrector);
  ASSERT_TRUE(result.ok()) << result.message;
  ASSERT_EQ(fake.sent.size(), 6u);
  for (size_t t = 0; t < 6; ++t) {
    const bool limited = plan[t].phase == PlanPhase::kGrasp;
    ActionDelta applied = d;
    if (limited) applied.translation = d.translation * (0.01 / 0.03);  // same direction, 1 cm
    const PlanStep want = t2a::policy::compose(plan[t], applied);
    EXPECT_TRUE(fake.sent[t].isApprox(want.ee_in_base, 1e-12)) << "step " << t;
    EXPECT_DOUBLE_EQ(fake.grippers[t], want.gripper_opening) << "step " << t;  // the gripper is not limited
    EXPECT_EQ(result.steps[t].residual_limited, limited) << "step " << t;
    EXPECT_TRUE(result.steps[t].residual.translation == d.translation) << "the record keeps the policy's output";
    EXPECT_EQ(t2a::robot::to_json(result.steps[t])["residual_limited"], limited);
  }
  EXPECT_NEAR((fake.sent[1].translation() - plan[1].ee_in_base.translation()).norm(), 0.01, 1e-12);
  EXPECT_NEAR((fake.sent[4].translation() - plan[4].ee_in_base.translation()).norm(), 0.03, 1e-12);
  for (const auto& r : result.steps) EXPECT_TRUE(r.events.empty()) << r.message;
}

TEST_F(Executor, ResidualLimitsLeaveShorterResidualsAndOtherModesAlone) {
  const auto plan = line_plan(4);
  ActionDelta d;
  d.translation = Eigen::Vector3d(0.0, 0.004, 0.0);
  auto corrector = constant(2, d);
  auto o = options(ControlMode::kResidual, 4);
  o.residual_limits = {0.005, 0.005, 0.005};
  const auto result = run(o, returning(plan), &corrector);
  ASSERT_TRUE(result.ok()) << result.message;
  for (size_t t = 0; t < 4; ++t) {
    EXPECT_FALSE(result.steps[t].residual_limited);
    EXPECT_TRUE(fake.sent[t].isApprox(t2a::policy::compose(plan[t], d).ee_in_base, 1e-12)) << "step " << t;
  }
  // The actions mode reads the output as an absolute pose: a limit on residuals does not apply.
  FakeRobot other;
  other.ee = kStart;
  SafeRobot other_robot(other, limits, clock);
  ActionDelta absolute = t2a::policy::action_of(plan[1]);
  auto actions = constant(2, absolute);
  o.mode = ControlMode::kActions;
  const auto r2 = t2a::robot::Executor(other_robot, o).run(returning(plan), &actions);
  ASSERT_TRUE(r2.ok()) << r2.message;
  EXPECT_TRUE(other.sent[0].isApprox(plan[1].ee_in_base, 1e-12));
  EXPECT_FALSE(r2.steps[0].residual_limited);
}

TEST_F(Executor, ActionsModeSendsThePredictedPoseItself) {
  const auto plan = line_plan(4);
  auto target = [&](int t) {
    PlanStep s = plan[static_cast<size_t>(std::min(t, 3))];
    s.ee_in_base.translation().z() += 0.01;
    s.gripper_opening = 0.3;
    return s;
  };
  ScriptedCorrector corrector(2, [&](int t, const std::vector<PlanStep>&) {
    return std::vector<ActionDelta>{t2a::policy::action_of(target(t)), ActionDelta{}};
  });
  const auto result = run(options(ControlMode::kActions, 5), returning(plan), &corrector);
  ASSERT_TRUE(result.ok()) << result.message;
  ASSERT_EQ(fake.sent.size(), 5u);
  for (int t = 0; t < 5; ++t) {
    const size_t i = static_cast<size_t>(t);
    EXPECT_TRUE(fake.sent[i].isApprox(target(t).ee_in_base, 1e-12)) << "step " << t;
    EXPECT_DOUBLE_EQ(fake.grippers[i], 0.3);
    EXPECT_EQ(result.steps[i].phase, plan[std::min<size_t>(i, 3)].phase);
  }
}

TEST_F(Executor, MaxStepsCutsALongerPlan) {
  const auto plan = line_plan(10);
  auto zero = constant(4, ActionDelta{});
  const auto result = run(options(ControlMode::kResidual, 4), returning(plan), &zero);
  ASSERT_TRUE(result.ok()) << result.message;
  EXPECT_EQ(result.steps.size(), 4u);
  EXPECT_EQ(zero.steps.size(), 4u);
  ASSERT_EQ(fake.sent.size(), 4u);
  EXPECT_TRUE(fake.sent[3].isApprox(plan[3].ee_in_base, 1e-12));
  EXPECT_EQ(result.plan.size(), 10u);  // the whole plan is returned even when cut
}

TEST_F(Executor, ARejectedCommandStopsTheRobotAndTheEpisode) {
  limits.action = SafetyLimits::Action::kReject;
  auto plan = line_plan(5);
  plan[2].ee_in_base.translation().x() += 0.5;
  const auto result = run(options(ControlMode::kOpenLoop, 5), returning(plan), nullptr);
  EXPECT_EQ(result.status, EpisodeStatus::kSafetyStop);
  EXPECT_FALSE(result.ok());
  EXPECT_NE(result.message.find("step 2"), std::string::npos) << result.message;
  EXPECT_NE(result.message.find("translation_step"), std::string::npos) << result.message;
  EXPECT_EQ(fake.sent.size(), 2u);  // nothing after the rejected command
  EXPECT_EQ(fake.grippers.size(), 2u);
  EXPECT_EQ(fake.stops, 1);
  ASSERT_EQ(result.steps.size(), 3u);
  EXPECT_FALSE(result.steps[2].pose_sent);
  EXPECT_FALSE(result.steps[2].gripper_sent);
  EXPECT_FALSE(result.steps[2].wait.has_value());
  EXPECT_TRUE(has_event(result.steps[2], LimitEvent::kTranslationStep));
}

TEST_F(Executor, WithoutStopOnRejectionARejectedStepIsLoggedAndSkipped) {
  limits.action = SafetyLimits::Action::kReject;
  auto plan = line_plan(5);
  plan[2].ee_in_base.translation().x() += 0.5;  // an outlier: step 3 is again within reach of step 1
  auto o = options(ControlMode::kOpenLoop, 5);
  o.stop_on_rejected_command = false;
  const auto result = run(o, returning(plan), nullptr);
  ASSERT_TRUE(result.ok()) << result.message;
  ASSERT_EQ(result.steps.size(), 5u);
  EXPECT_FALSE(result.steps[2].pose_sent);
  EXPECT_FALSE(result.steps[2].gripper_sent);  // the gripper stays in step with the arm
  EXPECT_TRUE(has_event(result.steps[2], LimitEvent::kTranslationStep));
  ASSERT_EQ(fake.sent.size(), 4u);
  EXPECT_TRUE(fake.sent[2].isApprox(plan[3].ee_in_base, 1e-12));
}

TEST_F(Executor, ClampedCommandsAreLoggedAndTheEpisodeGoesOn) {
  auto plan = line_plan(5);
  plan[2].ee_in_base.translation().x() += 0.5;
  const auto result = run(options(ControlMode::kOpenLoop, 5), returning(plan), nullptr);
  ASSERT_TRUE(result.ok()) << result.message;
  ASSERT_EQ(result.steps.size(), 5u);
  const StepRecord& r = result.steps[2];
  EXPECT_TRUE(r.pose_sent);
  EXPECT_TRUE(has_event(r, LimitEvent::kTranslationStep));
  EXPECT_NE(r.message.find("translation_step"), std::string::npos);
  EXPECT_NEAR((r.sent_pose.translation() - r.measured_pose.translation()).norm(), limits.max_translation_per_command,
              1e-12);
  EXPECT_TRUE(r.commanded_pose.isApprox(plan[2].ee_in_base, 0.0));  // the record keeps what was asked
}

TEST_F(Executor, ARobotExceptionEndsTheEpisodeAsARobotError) {
  fake.throw_on_send = 2;
  const auto result = run(options(ControlMode::kOpenLoop, 5), returning(line_plan(5)), nullptr);
  EXPECT_EQ(result.status, EpisodeStatus::kRobotError);
  EXPECT_NE(result.message.find("arm fault"), std::string::npos) << result.message;
  EXPECT_NE(result.message.find("step 2"), std::string::npos) << result.message;
  EXPECT_EQ(fake.sent.size(), 2u);
  EXPECT_EQ(fake.stops, 1);
  ASSERT_EQ(result.steps.size(), 3u);
  EXPECT_NE(result.steps[2].message.find("arm fault"), std::string::npos);
}

TEST_F(Executor, ACaptureExceptionEndsTheEpisodeAsARobotError) {
  fake.throw_on_capture = 3;  // step 2's observation
  auto zero = constant(4, ActionDelta{});
  const auto result = run(options(ControlMode::kResidual, 5), returning(line_plan(5)), &zero);
  EXPECT_EQ(result.status, EpisodeStatus::kRobotError);
  EXPECT_NE(result.message.find("camera unplugged"), std::string::npos) << result.message;
  EXPECT_EQ(fake.sent.size(), 2u);
  EXPECT_EQ(zero.steps.size(), 2u);
  EXPECT_EQ(fake.stops, 1);
}

TEST_F(Executor, AStopReportedByTheRobotEndsTheEpisode) {
  fake.stopped_at_wait = 1;
  const auto result = run(options(ControlMode::kOpenLoop, 5), returning(line_plan(5)), nullptr);
  EXPECT_EQ(result.status, EpisodeStatus::kSafetyStop);
  EXPECT_EQ(fake.sent.size(), 2u);
  ASSERT_EQ(result.steps.size(), 2u);
  EXPECT_EQ(result.steps[1].wait, WaitResult::kStopped);
}

TEST_F(Executor, APlannerExceptionEndsAsPlanningFailed) {
  const Planner failing = [](const Observation&) -> std::vector<PlanStep> {
    throw t2a::InvalidArgument("no moving tracks");
  };
  auto zero = constant(4, ActionDelta{});
  const auto result = run(options(ControlMode::kResidual, 5), failing, &zero);
  EXPECT_EQ(result.status, EpisodeStatus::kPlanningFailed);
  EXPECT_NE(result.message.find("no moving tracks"), std::string::npos) << result.message;
  EXPECT_TRUE(fake.sent.empty());
  EXPECT_TRUE(fake.grippers.empty());
  EXPECT_TRUE(zero.steps.empty());
  EXPECT_TRUE(result.steps.empty());
  EXPECT_EQ(fake.stops, 1);
}

TEST_F(Executor, AnEmptyOrNonFinitePlanEndsAsPlanningFailed) {
  EXPECT_EQ(run(options(ControlMode::kOpenLoop, 5), returning({}), nullptr).status, EpisodeStatus::kPlanningFailed);
  auto plan = line_plan(3);
  plan[1].ee_in_base.translation().y() = std::nan("");
  const auto result = run(options(ControlMode::kOpenLoop, 5), returning(plan), nullptr);
  EXPECT_EQ(result.status, EpisodeStatus::kPlanningFailed);
  EXPECT_NE(result.message.find("plan step 1"), std::string::npos) << result.message;
  EXPECT_TRUE(fake.sent.empty());
}

TEST_F(Executor, ANonFiniteCorrectorOutputIsNeverSent) {
  ScriptedCorrector corrector(3, [](int t, const std::vector<PlanStep>&) {
    std::vector<ActionDelta> out(3);
    if (t == 2) out[1].rotation.x() = std::nan("");  // any of the h actions, not only the executed one
    return out;
  });
  const auto result = run(options(ControlMode::kResidual, 5), returning(line_plan(5)), &corrector);
  EXPECT_EQ(result.status, EpisodeStatus::kPolicyError);
  EXPECT_NE(result.message.find("step 2"), std::string::npos) << result.message;
  EXPECT_NE(result.message.find("not finite"), std::string::npos) << result.message;
  EXPECT_EQ(fake.sent.size(), 2u);
  EXPECT_EQ(fake.grippers.size(), 2u);
  EXPECT_EQ(fake.stops, 1);
  EXPECT_TRUE(robot().limit_log().empty());  // SafeRobot never saw the NaN
}

TEST_F(Executor, AWrongSizedOrThrowingCorrectorIsAPolicyError) {
  ScriptedCorrector short_output(4, [](int, const std::vector<PlanStep>&) { return std::vector<ActionDelta>(3); });
  auto result = run(options(ControlMode::kResidual, 5), returning(line_plan(5)), &short_output);
  EXPECT_EQ(result.status, EpisodeStatus::kPolicyError);
  EXPECT_NE(result.message.find("returned 3 actions"), std::string::npos) << result.message;
  EXPECT_TRUE(fake.sent.empty());

  ScriptedCorrector throwing(4, [](int t, const std::vector<PlanStep>&) -> std::vector<ActionDelta> {
    if (t == 1) throw t2a::ShapeError("image is 64x64, expected 128x128");
    return std::vector<ActionDelta>(4);
  });
  result = run(options(ControlMode::kActions, 5), returning(line_plan(5)), &throwing);
  EXPECT_EQ(result.status, EpisodeStatus::kPolicyError);
  EXPECT_NE(result.message.find("128x128"), std::string::npos) << result.message;
}

TEST_F(Executor, OnFrameSeesEveryStepsObservationOnce) {
  std::vector<int> steps;
  std::vector<double> times;
  auto o = options(ControlMode::kOpenLoop, 4);
  o.on_frame = [&](int step, const Observation& obs) {
    steps.push_back(step);
    times.push_back(obs.timestamp);
  };
  const auto result = run(o, returning(line_plan(3)), nullptr);
  ASSERT_TRUE(result.ok()) << result.message;
  EXPECT_EQ(steps, (std::vector<int>{0, 1, 2, 3}));
  ASSERT_EQ(times.size(), 4u);
  for (size_t t = 0; t < 4; ++t) EXPECT_DOUBLE_EQ(times[t], result.steps[t].time);
  EXPECT_DOUBLE_EQ(times[3], 0.6);
}

TEST_F(Executor, AnExceptionFromOnFrameStopsTheRobotAndReachesTheCaller) {
  auto o = options(ControlMode::kOpenLoop, 4);
  o.on_frame = [](int step, const Observation&) {
    if (step == 1) throw std::runtime_error("video writer full");
  };
  EXPECT_THROW(run(o, returning(line_plan(3)), nullptr), std::runtime_error);
  EXPECT_EQ(fake.sent.size(), 1u);
  EXPECT_EQ(fake.stops, 1);
}

TEST_F(Executor, AWatchdogStopBetweenStepsIsRecorded) {
  limits.watchdog_timeout = 0.5;
  fake.on_wait = [this](int i) {
    if (i == 1) now += 1.0;  // step 1 overran: the watchdog trips at step 2's capture
  };
  const auto result = run(options(ControlMode::kOpenLoop, 4), returning(line_plan(4)), nullptr);
  ASSERT_TRUE(result.ok()) << result.message;
  ASSERT_EQ(result.steps.size(), 4u);
  EXPECT_FALSE(has_event(result.steps[1], LimitEvent::kWatchdog));
  EXPECT_TRUE(has_event(result.steps[2], LimitEvent::kWatchdog));
  EXPECT_NE(result.steps[2].message.find("watchdog"), std::string::npos);
  EXPECT_FALSE(has_event(result.steps[3], LimitEvent::kWatchdog));
  EXPECT_EQ(fake.stops, 2);  // the watchdog's, then the end of the episode
}

TEST_F(Executor, ACompletedEpisodeLeavesTheWatchdogQuiet) {
  limits.watchdog_timeout = 0.5;
  ASSERT_TRUE(run(options(ControlMode::kOpenLoop, 3), returning(line_plan(3)), nullptr).ok());
  now += 10.0;
  robot().capture();  // e.g. the caller's final observation for scoring
  EXPECT_FALSE(robot().check_watchdog());
  for (const auto& r : robot().limit_log()) EXPECT_NE(r.event, LimitEvent::kWatchdog) << r.message;
}

TEST_F(Executor, TheLogHasOneJsonLinePerStepWithItsFields) {
  const std::string path = ::testing::TempDir() + "t2a_executor_log.jsonl";
  auto plan = line_plan(4);
  plan[3].ee_in_base.translation().x() += 0.3;  // clamped (step limit, inside the box): the line names it
  ActionDelta d;
  d.translation = Eigen::Vector3d(0.0, 0.01, 0.0);
  auto corrector = constant(2, d);
  auto o = options(ControlMode::kResidual, 5);
  o.log_path = path;
  const auto result = run(o, returning(plan), &corrector);
  ASSERT_TRUE(result.ok()) << result.message;

  std::ifstream in(path);
  ASSERT_TRUE(in) << path;
  std::vector<nlohmann::json> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(nlohmann::json::parse(line));
  ASSERT_EQ(lines.size(), result.steps.size());
  for (size_t t = 0; t < lines.size(); ++t) {
    const nlohmann::json& j = lines[t];
    for (const char* key : {"step", "time", "mode", "phase", "planned", "residual", "commanded", "sent", "measured",
                            "events", "message", "wait"}) {
      EXPECT_TRUE(j.contains(key)) << "line " << t << " lacks " << key;
    }
    EXPECT_EQ(j, t2a::robot::to_json(result.steps[t]));
    EXPECT_EQ(j["step"], static_cast<int>(t));
    EXPECT_EQ(j["mode"], "residual");
    EXPECT_EQ(j["wait"], "done");
    const auto p = j["sent"]["pose"]["p"].get<std::vector<double>>();
    const auto q = j["commanded"]["pose"]["q"].get<std::vector<double>>();  // sent ones are slerped when clamped
    ASSERT_EQ(p.size(), 3u);
    ASSERT_EQ(q.size(), 4u);
    EXPECT_NEAR(p[1], 0.01, 1e-12);
    EXPECT_GE(q[0], 0.0);
    EXPECT_NEAR(std::hypot(std::hypot(q[0], q[1]), std::hypot(q[2], q[3])), 1.0, 1e-12);
    // The rotation about z from the plan, as w = cos(a/2), z = sin(a/2).
    const double angle = 0.05 * static_cast<double>(std::min<size_t>(t, 3));
    EXPECT_NEAR(q[0], std::cos(angle / 2), 1e-12);
    EXPECT_NEAR(q[3], std::sin(angle / 2), 1e-12);
    EXPECT_DOUBLE_EQ(j["residual"]["translation"][1].get<double>(), 0.01);
    EXPECT_EQ(j["planned"]["gripper"], plan[std::min<size_t>(t, 3)].gripper_opening);
  }
  EXPECT_EQ(lines[0]["phase"], "pre_grasp");
  EXPECT_EQ(lines[3]["events"], nlohmann::json::array({"translation_step"}));
  EXPECT_TRUE(lines[2]["events"].empty());

  // The vector of records converts through nlohmann's hook too.
  const nlohmann::json all = result.steps;
  EXPECT_EQ(all.size(), result.steps.size());
  std::remove(path.c_str());
}

TEST_F(Executor, AnUnopenableLogIsAnIoErrorBeforeTheRobotIsTouched) {
  fake.active = false;
  auto o = options(ControlMode::kOpenLoop, 3);
  o.log_path = ::testing::TempDir() + "t2a_no_such_dir/deeper/log.jsonl";
  try {
    run(o, returning(line_plan(3)), nullptr);
    FAIL() << "no IoError";
  } catch (const t2a::IoError& e) {
    EXPECT_NE(std::string(e.what()).find("log.jsonl"), std::string::npos) << e.what();
  }
  EXPECT_EQ(fake.activations, 0);
  EXPECT_EQ(fake.captures, 0);
  EXPECT_TRUE(fake.sent.empty());
}

TEST_F(Executor, AFailedLogWriteStopsTheRobotAndIsAnIoError) {
  if (!std::ifstream("/dev/full")) GTEST_SKIP() << "no /dev/full here";
  auto o = options(ControlMode::kOpenLoop, 3);
  o.log_path = "/dev/full";  // opens, but every write fails (disk full)
  EXPECT_THROW(run(o, returning(line_plan(3)), nullptr), t2a::IoError);
  EXPECT_EQ(fake.sent.size(), 1u);  // step 0 ran, its line could not be written
  EXPECT_EQ(fake.stops, 1);
}

TEST_F(Executor, MisuseIsAnInvalidArgument) {
  auto zero_h = constant(0, ActionDelta{});
  EXPECT_THROW(run(options(ControlMode::kResidual, 3), returning(line_plan(3)), nullptr), t2a::InvalidArgument);
  EXPECT_THROW(run(options(ControlMode::kActions, 3), returning(line_plan(3)), nullptr), t2a::InvalidArgument);
  EXPECT_THROW(run(options(ControlMode::kResidual, 3), returning(line_plan(3)), &zero_h), t2a::InvalidArgument);
  EXPECT_THROW(run(options(ControlMode::kOpenLoop, 3), Planner{}, nullptr), t2a::InvalidArgument);
  EXPECT_EQ(fake.captures, 0);
}

TEST(ExecutorOptions, BadOptionsAreInvalidArgumentsNamingTheField) {
  auto expect_invalid = [](const ExecutorOptions& o, const std::string& field) {
    try {
      o.validate();
      ADD_FAILURE() << "no InvalidArgument for " << field;
    } catch (const t2a::InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  ExecutorOptions o;
  EXPECT_NO_THROW(o.validate());
  for (const double rate : {0.0, -5.0, std::nan(""), HUGE_VAL}) {
    o = ExecutorOptions{};
    o.control_rate_hz = rate;
    expect_invalid(o, "control_rate_hz");
  }
  o = ExecutorOptions{};
  o.max_steps = 0;
  expect_invalid(o, "max_steps");
  for (const double limit : {0.0, -0.01, std::nan("")}) {
    o = ExecutorOptions{};
    o.residual_limits.grasp = limit;
    expect_invalid(o, "grasp");
    o = ExecutorOptions{};
    o.residual_limits.move = limit;
    expect_invalid(o, "move");
  }
  o = ExecutorOptions{};
  o.residual_limits = {0.01, HUGE_VAL, 0.02};  // infinity: no limit in that phase
  EXPECT_NO_THROW(o.validate());
  o.residual_limits.pre_grasp = -1.0;
  expect_invalid(o, "pre_grasp");
  o = ExecutorOptions{};
  o.capture_pose = Pose::Identity();
  o.capture_pose->linear() *= 2.0;  // not a rotation
  expect_invalid(o, "capture_pose");
  o = ExecutorOptions{};
  o.corrector_base.translation().x() = std::nan("");
  expect_invalid(o, "corrector_base");

  FakeRobot fake;
  SafeRobot robot(fake, SafetyLimits{}, [] { return 0.0; });
  EXPECT_THROW(t2a::robot::Executor(robot, o), t2a::InvalidArgument);
}

TEST(ExecutorOptions, StatusNames) {
  EXPECT_STREQ(t2a::robot::to_string(EpisodeStatus::kCompleted), "completed");
  EXPECT_STREQ(t2a::robot::to_string(EpisodeStatus::kSafetyStop), "safety_stop");
  EXPECT_STREQ(t2a::robot::to_string(EpisodeStatus::kPolicyError), "policy_error");
}

// The planner makes the corrector together with the plan (what run_pipeline does: the residual policy needs the
// tracks that planning predicted), so no forwarding corrector is needed.
TEST_F(Executor, APlannerCanMakeTheCorrectorWithThePlan) {
  const auto plan = line_plan(4);
  ActionDelta up;
  up.translation = Eigen::Vector3d(0.0, 0.0, 0.01);
  // The corrector belongs to the episode (it is gone when run() returns): it reports through these.
  std::vector<int> steps;
  std::vector<std::size_t> window_sizes;
  const t2a::robot::EpisodePlanner planner = [&](const Observation& first) {
    EXPECT_TRUE(first.ee_in_base.isApprox(kStart));
    t2a::robot::EpisodePlan p;
    p.steps = plan;
    p.corrector = std::make_unique<ScriptedCorrector>(2, [&](int step, const std::vector<PlanStep>& window) {
      steps.push_back(step);
      window_sizes.push_back(window.size());
      return std::vector<ActionDelta>(2, up);
    });
    return p;
  };
  t2a::robot::Executor executor(robot(), options(ControlMode::kResidual, 3));
  const auto result = executor.run(planner);
  ASSERT_TRUE(result.ok()) << result.message;
  EXPECT_EQ(steps, (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(window_sizes, (std::vector<std::size_t>{2, 2, 2}));  // its own horizon
  ASSERT_EQ(fake.sent.size(), 3u);
  EXPECT_NEAR(fake.sent[0].translation().z(), plan[0].ee_in_base.translation().z() + 0.01, 1e-12);
}

// Steps a planner adds for the robot (run_pipeline's roll into a reachable plan) come on top of max_steps.
TEST_F(Executor, APlannersExtraStepsComeOnTopOfTheStepLimit) {
  const auto plan = line_plan(6);
  const t2a::robot::EpisodePlanner planner = [&](const Observation&) {
    t2a::robot::EpisodePlan p{plan, nullptr};
    p.extra_steps = 2;
    return p;
  };
  t2a::robot::Executor executor(robot(), options(ControlMode::kOpenLoop, 3));
  const auto result = executor.run(planner);
  ASSERT_TRUE(result.ok()) << result.message;
  EXPECT_EQ(result.steps.size(), 5u);
  EXPECT_EQ(fake.sent.size(), 5u);
  const t2a::robot::EpisodePlanner too_many = [&](const Observation&) {
    t2a::robot::EpisodePlan p{plan, nullptr};
    p.extra_steps = 7;  // more than the plan has
    return p;
  };
  EXPECT_EQ(executor.run(too_many).status, EpisodeStatus::kPlanningFailed);
}

// The extra steps run open loop; after them the corrector counts its steps from 0 and sees the plan turned back
// (corrector_turn), and its residual is composed in that frame.
TEST_F(Executor, AfterTheExtraStepsTheCorrectorSeesThePlanAsPlanned) {
  const auto plan = line_plan(6);
  const Pose turn = t2a::ToolFrame::approach_along_z(0.06).half_turn();
  ActionDelta d;
  d.translation = Eigen::Vector3d(0.0, 0.0, 0.01);
  d.rotation = Eigen::Vector3d(0.0, 0.0, 0.05);  // about the base's z
  std::vector<int> seen_steps;
  std::vector<Pose> seen_first;
  const t2a::robot::EpisodePlanner recording = [&](const Observation&) {
    t2a::robot::EpisodePlan p{plan, nullptr};
    p.extra_steps = 2;
    p.corrector_turn = turn;
    p.corrector = std::make_unique<ScriptedCorrector>(2, [&](int step, const std::vector<PlanStep>& window) {
      seen_steps.push_back(step);
      seen_first.push_back(window.front().ee_in_base);
      return std::vector<ActionDelta>(2, d);
    });
    return p;
  };
  t2a::robot::Executor executor(robot(), options(ControlMode::kResidual, 3));
  const auto result = executor.run(recording);
  ASSERT_TRUE(result.ok()) << result.message;
  ASSERT_EQ(fake.sent.size(), 5u);
  EXPECT_EQ(seen_steps, (std::vector<int>{0, 1, 2}));
  for (size_t t = 0; t < 2; ++t) {  // the roll: as planned, open loop
    EXPECT_TRUE(fake.sent[t].isApprox(plan[t].ee_in_base, 1e-12));
    EXPECT_EQ(result.steps[t].mode, ControlMode::kOpenLoop);
  }
  for (size_t k = 0; k < 3; ++k) {
    const size_t t = k + 2;
    EXPECT_TRUE(seen_first[k].isApprox(plan[t].ee_in_base * turn, 1e-12));
    const PlanStep as_planned{plan[t].ee_in_base * turn, plan[t].gripper_opening, plan[t].phase};
    EXPECT_TRUE(fake.sent[t].isApprox(t2a::policy::compose(as_planned, d).ee_in_base * turn, 1e-12)) << t;
  }
}

TEST_F(Executor, APlannerThatMakesNoUsableCorrectorEndsTheEpisodeUnmoved) {
  const auto plan = line_plan(4);
  {
    const t2a::robot::EpisodePlanner none = [&](const Observation&) { return t2a::robot::EpisodePlan{plan, nullptr}; };
    t2a::robot::Executor executor(robot(), options(ControlMode::kResidual, 3));
    const auto result = executor.run(none);
    EXPECT_EQ(result.status, EpisodeStatus::kPlanningFailed);
    EXPECT_NE(result.message.find("made no corrector for the residual mode"), std::string::npos) << result.message;
  }
  {
    const t2a::robot::EpisodePlanner zero = [&](const Observation&) {
      return t2a::robot::EpisodePlan{plan, std::make_unique<ScriptedCorrector>(constant(0, ActionDelta{}))};
    };
    t2a::robot::Executor executor(robot(), options(ControlMode::kActions, 3));
    const auto result = executor.run(zero);
    EXPECT_EQ(result.status, EpisodeStatus::kPolicyError);
    EXPECT_NE(result.message.find("horizon must be positive"), std::string::npos) << result.message;
  }
  {  // open loop needs none, and ignores one it is given
    const t2a::robot::EpisodePlanner none = [&](const Observation&) { return t2a::robot::EpisodePlan{plan, nullptr}; };
    t2a::robot::Executor executor(robot(), options(ControlMode::kOpenLoop, 2));
    EXPECT_TRUE(executor.run(none).ok());
  }
  EXPECT_EQ(fake.sent.size(), 2u);  // only the open-loop episode moved
  t2a::robot::Executor executor(robot(), options(ControlMode::kOpenLoop, 2));
  EXPECT_THROW(executor.run(t2a::robot::EpisodePlanner{}), t2a::InvalidArgument);
}

// A camera on the arm: the end effector goes to the capture pose, in steps within 0.9 of SafeRobot's limits (5
// here: 22 cm at 4.5 cm, 1 rad at 0.27 rad), the image is taken there and the hand comes back the same way; the
// planner sees the capture pose's camera and the hand back at the start, the robot stopped.
TEST_F(Executor, ACapturePoseIsVisitedInLimitedStepsForTheFirstImage) {
  fake.camera_on_hand = true;
  Pose target = translated(0.5, 0.2, 0.4);
  target.linear() = Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitX()).toRotationMatrix();
  ExecutorOptions o = options(ControlMode::kOpenLoop, 3);
  o.capture_pose = target;
  Observation seen;
  int stops_before_planning = -1;
  const Planner planner = [&](const Observation& first) {
    seen = first;
    stops_before_planning = fake.stops;
    return line_plan(3);
  };
  const auto result = run(o, planner, nullptr);
  ASSERT_TRUE(result.ok()) << result.message;
  EXPECT_EQ(result.capture_steps, 10);
  ASSERT_EQ(fake.sent.size(), 10u + 3u);
  Pose previous = kStart;
  for (size_t k = 0; k < 10; ++k) {
    EXPECT_LE((fake.sent[k].translation() - previous.translation()).norm(),
              0.9 * limits.max_translation_per_command + 1e-9);
    EXPECT_LE(Eigen::AngleAxisd(previous.linear().transpose() * fake.sent[k].linear()).angle(),
              0.9 * limits.max_rotation_per_command + 1e-9);
    previous = fake.sent[k];
  }
  EXPECT_TRUE(fake.sent[4].isApprox(target, 1e-12));
  EXPECT_TRUE(fake.sent[9].isApprox(kStart, 1e-12));
  EXPECT_TRUE(seen.camera_to_base.isApprox(target, 1e-12));  // the image of the capture pose
  EXPECT_TRUE(seen.ee_in_base.isApprox(kStart, 1e-12));      // the hand where the plan starts
  EXPECT_GE(stops_before_planning, 1);
  EXPECT_EQ(result.steps.size(), 3u);  // the visit is not a control step
}

TEST_F(Executor, ACapturePoseThatCannotBeReachedEndsTheEpisodeBeforeAnythingMoves) {
  ExecutorOptions o = options(ControlMode::kOpenLoop, 3);
  o.capture_pose = translated(0.5, 0.2, 0.3);  // 20 cm: five steps of 4 cm
  fake.unreachable = [](const Pose& p) -> std::optional<std::string> {
    if (p.translation().y() > 0.1) return std::string("out of reach");
    return std::nullopt;
  };
  auto result = run(o, returning(line_plan(3)), nullptr);
  EXPECT_EQ(result.status, EpisodeStatus::kPlanningFailed);
  EXPECT_NE(result.message.find("capture pose: step 3 of 5: out of reach"), std::string::npos) << result.message;
  EXPECT_TRUE(fake.sent.empty());

  fake.unreachable = nullptr;
  fake.stopped_at_wait = 1;  // an E-Stop during the second step
  result = run(o, returning(line_plan(3)), nullptr);
  EXPECT_EQ(result.status, EpisodeStatus::kSafetyStop);
  EXPECT_NE(result.message.find("capture pose: step 2 of 5: the robot was stopped"), std::string::npos)
      << result.message;
  EXPECT_EQ(fake.sent.size(), 2u);
  EXPECT_EQ(result.capture_steps, 2);
}

// A planner can run a residual episode open loop, saying why (run_pipeline's corrector trained on a fixed camera
// on a robot whose camera rides on the arm): no corrector is needed, every step is open loop.
TEST_F(Executor, APlannerCanRunAResidualEpisodeOpenLoopSayingWhy) {
  const auto plan = line_plan(3);
  const t2a::robot::EpisodePlanner planner = [&](const Observation&) {
    t2a::robot::EpisodePlan p{plan, nullptr};
    p.open_loop_why = "the corrector cannot see this camera";
    return p;
  };
  t2a::robot::Executor executor(robot(), options(ControlMode::kResidual, 3));
  const auto result = executor.run(planner);
  ASSERT_TRUE(result.ok()) << result.message;
  EXPECT_EQ(result.open_loop_why, "the corrector cannot see this camera");
  ASSERT_EQ(result.steps.size(), 3u);
  for (size_t t = 0; t < 3; ++t) {
    EXPECT_EQ(result.steps[t].mode, ControlMode::kOpenLoop);
    EXPECT_TRUE(fake.sent[t].isApprox(plan[t].ee_in_base, 1e-12));
  }
}

}  // namespace
