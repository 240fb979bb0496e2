// pipeline::run_pipeline over a robot whose camera sees a flat slab on a table (depth only: the tracks come from a
// scripted source), so that every stage after the track model runs for real: the slab's points slide 12 px along
// x, plan_from_tracks finds the rigid motion, and the Executor carries the plan out with or without a corrector;
// with a textured table, a goal from a moved camera is aligned onto the start's view.
#include <track2act/pipeline/run_pipeline.hpp>

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <optional>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

using t2a::Points2f;
using t2a::Tracks;
using t2a::io::Image;
using t2a::pipeline::CorrectorFactory;
using t2a::pipeline::PipelineConfig;
using t2a::pipeline::PipelineResult;
using t2a::pipeline::TrackSource;
using t2a::policy::ActionDelta;
using t2a::policy::ControlMode;
using t2a::policy::PlanStep;
using t2a::robot::CommandId;
using t2a::robot::EpisodeStatus;
using t2a::robot::Observation;
using t2a::robot::Pose;
using t2a::robot::WaitResult;

constexpr int kSize = 128;
constexpr double kFocal = 120.0;
constexpr double kTable = 1.0, kSlabTop = 0.9;                         // m from the camera
constexpr int kSlabX0 = 36, kSlabX1 = 68, kSlabY0 = 48, kSlabY1 = 80;  // pixels

bool on_slab(double x, double y) { return x >= kSlabX0 && x < kSlabX1 && y >= kSlabY0 && y < kSlabY1; }

// The table's colour at (x, y) on it (camera frame, metres): sines of a few directions, 7..12 cm long (8..15 px).
Eigen::Vector3d table_colour(double x, double y) {
  const double k[4][3] = {{80.0, 20.0, 0.3}, {-30.0, 70.0, 1.1}, {50.0, -60.0, 2.0}, {10.0, 90.0, 0.7}};
  Eigen::Vector3d c(120.0, 110.0, 100.0);
  for (int i = 0; i < 4; ++i) c[i % 3] += 40.0 * std::sin(k[i][0] * x + k[i][1] * y + k[i][2]);
  return c;
}

// The table (textured: table_colour; its plane at kTable) seen by a camera at `pose` from the start camera.
Image table_image(const t2a::geometry::Se3d& pose) {
  Image im(kSize, kSize, 3);
  const Eigen::Matrix3d Rt = pose.rotation().transpose();
  const Eigen::Vector3d o = -Rt * pose.translation();
  for (int y = 0; y < kSize; ++y) {
    for (int x = 0; x < kSize; ++x) {
      const Eigen::Vector3d d =
          Rt * Eigen::Vector3d((x + 0.5 - kSize / 2.0) / kFocal, (y + 0.5 - kSize / 2.0) / kFocal, 1);
      const Eigen::Vector3d X = o + (kTable - o.z()) / d.z() * d;
      const Eigen::Vector3d c = table_colour(X.x(), X.y());
      for (int ch = 0; ch < 3; ++ch) im.at(x, y, ch) = static_cast<std::uint8_t>(std::clamp(c[ch], 0.0, 255.0));
    }
  }
  return im;
}

// A camera looking down at a table with a slab on it; the end effector jumps to each target.
class SlabRobot final : public t2a::robot::RobotInterface {
 public:
  SlabRobot() { ee.translation() = Eigen::Vector3d(0.0, 0.0, 0.6); }
  void activate() override { active = true; }
  void deactivate() override { active = false; }
  bool is_active() const override { return active; }
  t2a::ToolFrame tool_frame() const override { return tool; }
  std::optional<std::string> why_unreachable(const Pose& pose) const override {
    return reach ? reach(pose) : std::nullopt;
  }
  std::optional<Pose> capture_pose() const override { return capture_at; }
  Observation capture() override {
    Observation o;
    o.rgb = !rgb.empty() ? rgb : textured ? table_image(t2a::geometry::Se3d()) : Image(kSize, kSize, 3);
    o.depth = t2a::robot::DepthImage(kSize, kSize, 1);
    for (int y = 0; y < kSize; ++y) {
      for (int x = 0; x < kSize; ++x) {  // textured: the slab is painted on the table (the image and depth agree)
        o.depth.pixels[static_cast<std::size_t>(y * kSize + x)] = on_slab(x, y) && !textured ? kSlabTop : kTable;
      }
    }
    o.intrinsics = t2a::geometry::PinholeCamera(kFocal, kFocal, kSize / 2.0, kSize / 2.0);
    o.ee_in_base = ee;
    o.gripper_opening = gripper;
    o.timestamp = 0.2 * captures++;
    return o;
  }
  CommandId send_ee_pose(const Pose& target, double) override {
    ee = target;
    return static_cast<CommandId>(++sent);
  }
  WaitResult wait(CommandId, double) override { return WaitResult::kDone; }
  void set_gripper(double opening) override { gripper = opening; }
  void stop() override {}

  t2a::ToolFrame tool;  // default: the end-effector origin, approaching along z
  std::function<std::optional<std::string>(const Pose&)> reach;  // set: what the arm cannot take
  std::optional<Pose> capture_at;                                // set: its camera rides on the arm
  bool active = true;
  bool textured = false;  // the camera sees table_colour (else black)
  Image rgb;              // set: what the camera sees instead
  int captures = 0;
  int sent = 0;
  Pose ee = Pose::Identity();
  double gripper = 1.0;
};

// The slab's points slide 12 px along x over the 8 steps (2 cm at its depth), everything else stays.
Tracks slab_tracks(const Points2f& queries) {
  const int p = static_cast<int>(queries.rows());
  Tracks t(p, 8, {kSize, kSize});
  for (int i = 0; i < p; ++i) {
    const bool moves = on_slab(queries(i, 0), queries(i, 1));
    for (int s = 0; s < 8; ++s) {
      t.x(i, s) = static_cast<float>(queries(i, 0) + (moves ? 12.0 * s / 7.0 : 0.0));
      t.y(i, s) = static_cast<float>(queries(i, 1));
    }
  }
  return t;
}

struct Fixture {
  SlabRobot sim;
  t2a::robot::SafetyLimits limits = [] {
    t2a::robot::SafetyLimits l;
    l.workspace = Eigen::AlignedBox3d(Eigen::Vector3d(-2, -2, -2), Eigen::Vector3d(2, 2, 2));
    l.watchdog_timeout = 0.0;
    return l;
  }();
  t2a::robot::SafeRobot robot{sim, limits, [this] { return 0.2 * sim.captures; }};
  Image goal{kSize, kSize, 3};
  int source_calls = 0;
  Points2f seen_queries;
  TrackSource source = [this](const Image& start, const Image& g, const Points2f& queries) {
    ++source_calls;
    EXPECT_EQ(start.size(), g.size());
    seen_queries = queries;
    return slab_tracks(queries);
  };
  PipelineConfig config = [] {
    PipelineConfig c;
    c.executor.max_steps = 20;
    c.executor.mode = ControlMode::kOpenLoop;
    return c;
  }();
};

// Returns zero residuals and counts its calls; records the tracks it was made with.
class ZeroCorrector final : public t2a::robot::Corrector {
 public:
  explicit ZeroCorrector(int& calls, bool arm_camera = false) : calls_(calls), arm_camera_(arm_camera) {}
  int horizon() const override { return 4; }
  bool trained_on_arm_camera() const override { return arm_camera_; }
  std::vector<ActionDelta> predict(const Observation&, int, const std::vector<PlanStep>& window) override {
    ++calls_;
    return std::vector<ActionDelta>(window.size());
  }

 private:
  int& calls_;
  bool arm_camera_;
};

TEST(RunPipeline, OpenLoopPlansFromTheTracksAndCarriesThePlanOut) {
  Fixture f;
  const PipelineResult r = t2a::pipeline::run_pipeline(f.robot, f.goal, f.source, {}, f.config);
  ASSERT_TRUE(r.ok()) << r.run.message << " / " << r.plan_message;
  EXPECT_EQ(f.source_calls, 1);
  EXPECT_EQ(r.queries.rows(), 400);  // the reference's 20 x 20 grid
  ASSERT_TRUE(r.tracks.has_value());
  EXPECT_EQ(r.tracks->data(), slab_tracks(r.queries).data());
  EXPECT_EQ(r.start_rgb.size(), f.goal.size());
  ASSERT_FALSE(r.run.plan.empty());
  EXPECT_EQ(r.run.steps.size(), 20u);
  EXPECT_EQ(f.sim.sent, 20);
  // The plan moves the end effector along +x (the slab's motion in the camera frame, here the base frame).
  const double dx = r.run.plan.back().ee_in_base.translation().x() - r.run.plan.front().ee_in_base.translation().x();
  EXPECT_GT(dx, 0.0);
  EXPECT_GE(r.track_seconds, 0.0);
  EXPECT_GT(r.plan_seconds, 0.0);
  EXPECT_EQ(r.policy_seconds, 0.0);
}

// The slab's tracks also spread by 6% about its centre, which PnP reads as the slab coming 5 cm nearer the camera
// (here along the base frame's z). With planar motion the plan keeps the grasp's height throughout.
TEST(RunPipeline, PlanarMotionKeepsTheObjectOnItsSupport) {
  auto spreading = [](const Points2f& queries) {
    Tracks t = slab_tracks(queries);
    const double cx = 0.5 * (kSlabX0 + kSlabX1), cy = 0.5 * (kSlabY0 + kSlabY1);
    for (int i = 0; i < t.num_points(); ++i) {
      if (!on_slab(queries(i, 0), queries(i, 1))) continue;
      for (int s = 1; s < 8; ++s) {
        const double k = 1.0 + 0.06 * s / 7.0;
        t.x(i, s) = static_cast<float>(t.x(i, s) + (k - 1.0) * (queries(i, 0) - cx));
        t.y(i, s) = static_cast<float>(cy + k * (queries(i, 1) - cy));
      }
    }
    return t;
  };
  auto height_change = [&](bool planar) {
    Fixture f;
    f.source = [&](const Image&, const Image&, const Points2f& queries) { return spreading(queries); };
    f.config.planner.motion = planar ? t2a::policy::MotionModel::kPlanar : t2a::policy::MotionModel::kFull;
    const PipelineResult r = t2a::pipeline::run_pipeline(f.robot, f.goal, f.source, {}, f.config);
    EXPECT_TRUE(r.ok()) << r.run.message << " / " << r.plan_message;
    double grasp_z = NAN, worst = 0.0;
    for (const auto& step : r.run.plan) {
      if (step.phase == t2a::policy::PlanPhase::kGrasp) grasp_z = step.ee_in_base.translation().z();
      if (step.phase == t2a::policy::PlanPhase::kMove) {
        worst = std::max(worst, std::abs(step.ee_in_base.translation().z() - grasp_z));
      }
    }
    return worst;
  };
  EXPECT_GT(height_change(false), 0.02);
  EXPECT_LT(height_change(true), 1e-3);
}

TEST(RunPipeline, TheCorrectorIsMadeFromTheEpisodesTracksAndRunsEveryStep) {
  Fixture f;
  f.config.executor.mode = ControlMode::kResidual;
  int made = 0, calls = 0;
  std::vector<float> made_from;
  const CorrectorFactory factory = [&](const Image& goal,
                                       const Tracks& tracks) -> std::unique_ptr<t2a::robot::Corrector> {
    ++made;
    EXPECT_EQ(goal.size(), f.goal.size());
    made_from = tracks.data();
    return std::make_unique<ZeroCorrector>(calls);
  };
  const PipelineResult r = t2a::pipeline::run_pipeline(f.robot, f.goal, f.source, factory, f.config);
  ASSERT_TRUE(r.ok()) << r.run.message;
  EXPECT_EQ(made, 1);
  EXPECT_EQ(made_from, r.tracks->data());
  EXPECT_EQ(calls, 20);
  EXPECT_GE(r.policy_seconds, 0.0);
  // Zero residuals: the commands are the plan.
  for (const auto& step : r.run.steps) {
    EXPECT_TRUE(step.commanded_pose.isApprox(step.planned_pose, 1e-12)) << "step " << step.step;
  }
}

// A robot whose camera rides on the arm: o_0's image is taken at its capture pose (visited first, in steps within
// SafeRobot's limits; the plan starts where the hand was), and a corrector trained on a fixed camera is not run (open
// loop, saying why) unless the configuration asks for it; one trained on an arm camera runs.
TEST(RunPipeline, WithACameraOnTheArmTheStartIsTakenAtTheCapturePose) {
  Pose capture = Pose::Identity();
  capture.translation() = Eigen::Vector3d(0.08, 0.0, 0.55);
  auto episode = [&](bool arm_trained, bool open_loop_on_arm_camera, int& calls) {
    Fixture f;
    f.sim.capture_at = capture;
    f.config.executor.mode = ControlMode::kResidual;
    f.config.open_loop_on_arm_camera = open_loop_on_arm_camera;
    const CorrectorFactory factory = [&](const Image&, const Tracks&) -> std::unique_ptr<t2a::robot::Corrector> {
      return std::make_unique<ZeroCorrector>(calls, arm_trained);
    };
    return t2a::pipeline::run_pipeline(f.robot, f.goal, f.source, factory, f.config);
  };
  int calls = 0;
  PipelineResult r = episode(false, true, calls);
  ASSERT_TRUE(r.ok()) << r.run.message;
  EXPECT_EQ(r.run.capture_steps, 6);  // 9.4 cm there and back, at most 4.5 cm per command
  ASSERT_FALSE(r.run.steps.empty());
  EXPECT_TRUE(r.run.steps[0].measured_pose.translation().isApprox(Eigen::Vector3d(0.0, 0.0, 0.6), 1e-12));
  EXPECT_EQ(calls, 0);
  EXPECT_NE(r.run.open_loop_why.find("trained on a fixed camera"), std::string::npos) << r.run.open_loop_why;
  for (const auto& step : r.run.steps) EXPECT_EQ(step.mode, ControlMode::kOpenLoop) << step.step;

  calls = 0;
  r = episode(true, true, calls);
  ASSERT_TRUE(r.ok()) << r.run.message;
  EXPECT_EQ(calls, 20);
  EXPECT_TRUE(r.run.open_loop_why.empty());

  calls = 0;
  r = episode(false, false, calls);
  ASSERT_TRUE(r.ok()) << r.run.message;
  EXPECT_EQ(calls, 20);
}

// With align_goal, a goal taken by a camera turned by 1.5 degrees and moved by 1 cm reaches the track source and the
// corrector registered onto the start's view; without it, as it came.
TEST(RunPipeline, TheGoalIsAlignedOntoTheStartsViewWhereTheCameraMoved) {
  const t2a::geometry::Se3d moved(
      Eigen::AngleAxisd(1.5 * M_PI / 180.0, Eigen::Vector3d(0.2, 1.0, 0.1).normalized()).toRotationMatrix(),
      Eigen::Vector3d(0.01, 0.004, 0.0));
  auto mean_difference = [](const Image& a, const Image& b) {  // 10 px in from the border
    double total = 0.0;
    long n = 0;
    for (int y = 10; y < kSize - 10; ++y)
      for (int x = 10; x < kSize - 10; ++x)
        for (int c = 0; c < 3; ++c) total += std::abs(a.at(x, y, c) - b.at(x, y, c)), ++n;
    return total / static_cast<double>(n);
  };
  for (const bool align : {true, false}) {
    Fixture f;
    f.sim.textured = true;
    f.goal = table_image(moved);
    f.config.executor.mode = ControlMode::kResidual;
    if (align) f.config.align_goal = t2a::predict::GoalAlignmentOptions{};
    Image to_source, to_corrector;
    f.source = [&](const Image&, const Image& g, const Points2f& queries) {
      to_source = g;
      return slab_tracks(queries);
    };
    int calls = 0;
    const CorrectorFactory factory = [&](const Image& g, const Tracks&) -> std::unique_ptr<t2a::robot::Corrector> {
      to_corrector = g;
      return std::make_unique<ZeroCorrector>(calls);
    };
    const PipelineResult r = t2a::pipeline::run_pipeline(f.robot, f.goal, f.source, factory, f.config);
    ASSERT_TRUE(r.ok()) << r.run.message << " / " << r.plan_message;
    EXPECT_EQ(to_corrector.pixels, to_source.pixels);
    EXPECT_GT(mean_difference(f.goal, r.start_rgb), 15.0);
    if (align) {
      EXPECT_TRUE(r.alignment.applied) << r.alignment.message;
      EXPECT_EQ(to_source.pixels, r.aligned_goal.pixels);
      EXPECT_LT(mean_difference(to_source, r.start_rgb), 3.0) << r.alignment.message;
      // Planned again from the slab's ends seen through the goal camera; painted on the table, the slab has no
      // parallax to take out, so they stay where they were.
      EXPECT_GT(r.parallax_points, 10);
      EXPECT_LT(r.parallax_px, 0.05);
    } else {
      EXPECT_EQ(r.parallax_points, 0);
      EXPECT_FALSE(r.alignment.applied);
      EXPECT_TRUE(r.aligned_goal.empty());
      EXPECT_EQ(to_source.pixels, f.goal.pixels);
    }
  }
}

TEST(RunPipeline, FailuresBecomeStatusesBeforeTheRobotMoves) {
  {  // the track source throws
    Fixture f;
    f.source = [](const Image&, const Image&, const Points2f&) -> Tracks { throw std::runtime_error("model gone"); };
    const PipelineResult r = t2a::pipeline::run_pipeline(f.robot, f.goal, f.source, {}, f.config);
    EXPECT_EQ(r.run.status, EpisodeStatus::kPlanningFailed);
    EXPECT_NE(r.run.message.find("model gone"), std::string::npos) << r.run.message;
    EXPECT_EQ(f.sim.sent, 0);
  }
  {  // nothing moves: plan_from_tracks says so
    Fixture f;
    f.source = [](const Image&, const Image&, const Points2f& q) {
      Tracks t = slab_tracks(q);
      for (int i = 0; i < t.num_points(); ++i) {
        for (int s = 1; s < t.horizon(); ++s) t.x(i, s) = t.x(i, 0);
      }
      return t;
    };
    const PipelineResult r = t2a::pipeline::run_pipeline(f.robot, f.goal, f.source, {}, f.config);
    EXPECT_EQ(r.run.status, EpisodeStatus::kPlanningFailed);
    EXPECT_FALSE(r.plan_message.empty());
    EXPECT_EQ(f.sim.sent, 0);
  }
  {  // a goal image of another size than the camera's
    Fixture f;
    const Image small(64, 64, 3);
    const PipelineResult r = t2a::pipeline::run_pipeline(f.robot, small, f.source, {}, f.config);
    EXPECT_EQ(r.run.status, EpisodeStatus::kPlanningFailed);
    EXPECT_NE(r.run.message.find("64x64"), std::string::npos) << r.run.message;
    EXPECT_EQ(f.source_calls, 0);
  }
  {  // a factory that makes nothing
    Fixture f;
    f.config.executor.mode = ControlMode::kResidual;
    const CorrectorFactory none = [](const Image&, const Tracks&) { return std::unique_ptr<t2a::robot::Corrector>(); };
    const PipelineResult r = t2a::pipeline::run_pipeline(f.robot, f.goal, f.source, none, f.config);
    EXPECT_EQ(r.run.status, EpisodeStatus::kPlanningFailed);
    EXPECT_NE(r.run.message.find("made no corrector"), std::string::npos) << r.run.message;
    EXPECT_EQ(f.sim.sent, 0);
  }
}

// The closing axis's direction about the approach axis (the base's z here), in degrees.
double closing_angle_deg(const t2a::ToolFrame& tool, const Pose& ee) {
  const Eigen::Vector3d c = ee.linear() * tool.closing_axis();
  return std::atan2(c.y(), c.x()) * 180.0 / 3.14159265358979323846;
}

// A wrist whose roll reaches -100..160 degrees (of the closing axis about the base's z): a plan that rolls the hand
// past 160 is turned half a turn, and the hand first rolls there the way that stays within the range (down through
// 90 and 0, not up through 180).
TEST(FitPlanToReach, APlanBeyondTheWristsRollIsTurnedAndRolledTheWayThatStaysWithinIt) {
  SlabRobot robot;
  const t2a::ToolFrame tool = robot.tool;
  robot.reach = [&tool](const Pose& p) -> std::optional<std::string> {
    const double a = closing_angle_deg(tool, p);
    if (a >= -100.0 && a <= 160.0) return std::nullopt;
    return "the wrist rolls -100..160 degrees, not " + std::to_string(a);
  };
  const auto at = [](double deg) {
    Pose p = Pose::Identity();
    p.linear() = Eigen::Matrix3d(
        Eigen::AngleAxisd(deg * 3.14159265358979323846 / 180.0 - 3.14159265358979323846 / 2, Eigen::Vector3d::UnitZ()));
    return p;
  };
  ASSERT_NEAR(closing_angle_deg(tool, at(150.0)), 150.0, 1e-9);
  std::vector<PlanStep> plan;
  for (double a : {150.0, 160.0, 170.0}) plan.push_back({at(a), 1.0, t2a::policy::PlanPhase::kMove});
  const std::vector<PlanStep> planned = plan;
  bool turned = false;
  int roll = 0;
  const std::string note = t2a::pipeline::detail::fit_plan_to_reach(robot, plan, at(150.0), 0.27, true, turned, roll);
  EXPECT_TRUE(turned);
  EXPECT_EQ(roll, 12);  // ceil(pi / 0.27)
  ASSERT_EQ(plan.size(), planned.size() + 12);
  EXPECT_NE(note.find("step 2"), std::string::npos) << note;
  double previous = 150.0;
  for (int i = 0; i < roll; ++i) {  // 150 -> -30 through smaller angles
    const double a = closing_angle_deg(tool, plan[static_cast<size_t>(i)].ee_in_base);
    EXPECT_LT(a, previous) << "roll step " << i;
    EXPECT_EQ(plan[static_cast<size_t>(i)].phase, t2a::policy::PlanPhase::kPreGrasp);
    previous = a;
  }
  EXPECT_NEAR(previous, -30.0, 1e-6);
  for (size_t k = 0; k < planned.size(); ++k) {
    EXPECT_TRUE(plan[12 + k].ee_in_base.isApprox(tool.half_turned(planned[k].ee_in_base), 1e-12));
  }
  // Not allowed to turn, or nothing the arm can take: an error naming the step.
  plan = planned;
  EXPECT_THROW(t2a::pipeline::detail::fit_plan_to_reach(robot, plan, at(150.0), 0.27, false, turned, roll), t2a::Error);
  robot.reach = [](const Pose&) -> std::optional<std::string> { return "out of reach"; };
  try {
    t2a::pipeline::detail::fit_plan_to_reach(robot, plan, at(150.0), 0.27, true, turned, roll);
    ADD_FAILURE() << "no error";
  } catch (const t2a::Error& e) {
    EXPECT_NE(std::string(e.what()).find("step 0: out of reach"), std::string::npos) << e.what();
  }
}

// An arm that reaches nothing beyond 1 cm of where it is: the episode ends as a planning failure before it moves.
TEST(RunPipeline, APlanTheArmCannotFollowEndsTheEpisodeBeforeItMoves) {
  Fixture f;
  const Eigen::Vector3d start = f.sim.ee.translation();
  f.sim.reach = [start](const Pose& p) -> std::optional<std::string> {
    if ((p.translation() - start).norm() <= 0.01) return std::nullopt;
    return std::string("out of reach");
  };
  const PipelineResult r = t2a::pipeline::run_pipeline(f.robot, f.goal, f.source, {}, f.config);
  EXPECT_EQ(r.run.status, EpisodeStatus::kPlanningFailed);
  EXPECT_NE(r.run.message.find("the arm cannot follow the plan"), std::string::npos) << r.run.message;
  EXPECT_EQ(f.sim.sent, 0);
}

TEST(RunPipeline, MisuseIsRefusedBeforeTheEpisode) {
  Fixture f;
  f.config.executor.mode = ControlMode::kResidual;
  EXPECT_THROW(t2a::pipeline::run_pipeline(f.robot, f.goal, f.source, {}, f.config), t2a::InvalidArgument);
  f.config.executor.mode = ControlMode::kOpenLoop;
  EXPECT_THROW(t2a::pipeline::run_pipeline(f.robot, f.goal, TrackSource{}, {}, f.config), t2a::InvalidArgument);
  EXPECT_THROW(t2a::pipeline::run_pipeline(f.robot, Image{}, f.source, {}, f.config), t2a::InvalidArgument);
  EXPECT_EQ(f.sim.captures, 0);
}

// The main job's settings, in the library: the programs start from them, so a change here is a change of every
// figure the project reports.
TEST(RunPipeline, TheRecommendedConfigurationIsTheMainJobs) {
  const PipelineConfig c = PipelineConfig::recommended();
  EXPECT_TRUE(c.align_goal.has_value());
  EXPECT_FALSE(c.change_queries.has_value());  // the reference's grid
  ASSERT_TRUE(c.refine_endpoints.has_value());
  EXPECT_TRUE(c.refine_endpoints->propagate_groups);
  EXPECT_TRUE(c.refine_endpoints->adapt_to_images);
  EXPECT_GT(c.refine_endpoints->changed_min_difference, 0.0);
  EXPECT_EQ(c.planner.motion, t2a::policy::MotionModel::kAuto);
  EXPECT_EQ(c.executor.mode, ControlMode::kResidual);
  EXPECT_DOUBLE_EQ(c.executor.residual_limits.pre_grasp, 0.002);
  EXPECT_DOUBLE_EQ(c.executor.residual_limits.grasp, 0.002);
  EXPECT_DOUBLE_EQ(c.executor.residual_limits.move, 0.005);
  EXPECT_NO_THROW(c.executor.validate());
}

// Every recommended stage runs on the slab robot with a corrector, the slab painted with noise on the textured
// table and the goal showing the paint 12 px to the right: the still camera leaves the goal as it is, the
// refinement finds the slab's points where the tracks put them, and the plan slides the slab.
TEST(RunPipeline, TheRecommendedConfigurationRunsEveryStage) {
  Fixture f;
  f.sim.textured = true;
  const Image table = table_image(t2a::geometry::Se3d());
  Image start = table;
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> grey(40, 220);
  for (int y = kSlabY0; y < kSlabY1; ++y)
    for (int x = kSlabX0; x < kSlabX1; ++x)
      for (int c = 0; c < 3; ++c) start.at(x, y, c) = static_cast<std::uint8_t>(grey(rng));
  f.sim.rgb = start;
  f.goal = table;
  for (int y = kSlabY0; y < kSlabY1; ++y)
    for (int x = kSlabX0; x < kSlabX1; ++x)
      for (int c = 0; c < 3; ++c) f.goal.at(x + 12, y, c) = start.at(x, y, c);
  const Pose first_ee = f.sim.ee;
  f.config = PipelineConfig::recommended();
  f.config.executor.max_steps = 12;
  int made = 0, calls = 0;
  const CorrectorFactory factory = [&made, &calls](const Image&,
                                                   const Tracks&) -> std::unique_ptr<t2a::robot::Corrector> {
    ++made;
    return std::make_unique<ZeroCorrector>(calls);
  };
  const PipelineResult r = t2a::pipeline::run_pipeline(f.robot, f.goal, f.source, factory, f.config);
  ASSERT_TRUE(r.ok()) << r.run.message;
  EXPECT_EQ(made, 1);
  EXPECT_EQ(calls, 12);
  EXPECT_FALSE(r.alignment.applied) << r.alignment.message;
  EXPECT_TRUE(r.aligned_goal.empty());
  EXPECT_GT(r.refinement.refined, 0) << r.refinement.considered << " considered, " << r.refinement.held_still
                                     << " held, " << r.refinement.changed << " changed, noise " << r.refinement.noise;
  EXPECT_GT(r.run.plan.back().ee_in_base.translation().x() - first_ee.translation().x(), 0.01);
}

}  // namespace

namespace {

// The README's program, with the shipped models, over the slab robot (blank images: whatever the track model
// makes of them, the episode ends with a status and the call returns).
TEST(RunPipeline, TheReadmeProgramRuns) {
  const std::string models = std::string(T2A_TEST_DATA_DIR) + "/../../models/";
  SlabRobot arm;
  arm.tool = t2a::ToolFrame::approach_along_z(0.1);  // the wrist 10 cm behind where the jaws close
  t2a::robot::SafetyLimits limits;
  limits.watchdog_timeout = 0.0;
  t2a::robot::SafeRobot robot(arm, limits);
  auto tracks = t2a::predict::TrackPredictor::load(models + "track_small_mw.safetensors", 2);
  t2a::policy::ResidualPolicyOptions po;
  po.pool = tracks.thread_pool();
  auto policy = t2a::policy::ResidualPolicy::load(models + "residual_small_mw.safetensors", po);
  t2a::pipeline::PipelineConfig config;
  config.executor.mode = t2a::policy::ControlMode::kResidual;
  config.executor.max_steps = 3;
  t2a::predict::PredictOptions fast;
  fast.sampler.kind = t2a::diffusion::SamplerKind::kDPMSolverPP2M;
  fast.sampler.steps = 10;
  const Image goal(kSize, kSize, 3);
  const auto result = t2a::pipeline::run_pipeline(robot, goal, tracks, &policy, config, fast);
  EXPECT_FALSE(result.run.message.empty() && !result.ok());  // a failure always says why
  ASSERT_TRUE(result.tracks.has_value());
  EXPECT_EQ(result.tracks->num_points(), 400);
  // A policy trained for the residual mode refuses to run as the actions ablation.
  config.executor.mode = t2a::policy::ControlMode::kActions;
  EXPECT_THROW(t2a::pipeline::run_pipeline(robot, goal, tracks, &policy, config, fast), t2a::InvalidArgument);
}

}  // namespace
