// The Spot adapter end to end through the unmodified Spot C++ SDK against the Spot emulator (examples/spot/emulator):
// the pipeline solves the drawer and the door through the adapter as it does on the simulated robot directly (same
// tracks, same plan within the image and depth encodings' tolerance), and every failure the adapter can see becomes a
// status with the SDK's message, without a hang.
#include "emulator/emulated_episode.hpp"
#include "spot_robot.hpp"

#include <gtest/gtest.h>
#include <openssl/crypto.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

namespace {

namespace se = t2a::spot_emulator;
using t2a::robot::EpisodeStatus;
using t2a::sim::PlanSource;

t2a::sim::TaskSpec task(const std::string& name) {
  return t2a::sim::load_task(std::string(T2A_TASKS_DIR) + "/" + name + ".json");
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The q-quantile over points of each point's largest distance between the two track sets (pixels).
double track_difference(const t2a::Tracks& a, const t2a::Tracks& b, double q) {
  std::vector<double> per_point;
  for (int p = 0; p < a.num_points(); ++p) {
    double worst = 0.0;
    for (int t = 0; t < a.horizon(); ++t) {
      worst = std::max(worst, std::hypot(double(a.x(p, t)) - b.x(p, t), double(a.y(p, t)) - b.y(p, t)));
    }
    per_point.push_back(worst);
  }
  std::sort(per_point.begin(), per_point.end());
  return per_point[static_cast<size_t>(q * static_cast<double>(per_point.size() - 1))];
}

double largest_plan_difference(const std::vector<t2a::policy::PlanStep>& a,
                               const std::vector<t2a::policy::PlanStep>& b) {
  double worst = 0.0;
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i) {
    worst = std::max(worst, (a[i].ee_in_base.translation() - b[i].ee_in_base.translation()).norm());
  }
  return worst;
}

// Spot's hand approaches along its x axis, the simulated gripper along its z: the largest angle (rad) between the
// emulated plan's hand x axes and the direct plan's gripper z axes, and between their closing axes (hand z, gripper
// y). A planner or an adapter that took the hand for the gripper would differ by a quarter turn.
double largest_axis_difference(const std::vector<t2a::policy::PlanStep>& hand,
                               const std::vector<t2a::policy::PlanStep>& gripper) {
  double worst = 0.0;
  const auto angle = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    return std::atan2(a.cross(b).norm(), a.dot(b));
  };
  for (size_t i = 0; i < std::min(hand.size(), gripper.size()); ++i) {
    const Eigen::Matrix3d h = hand[i].ee_in_base.linear(), g = gripper[i].ee_in_base.linear();
    worst = std::max({worst, angle(h.col(0), g.col(2)), angle(h.col(2), g.col(1))});
  }
  return worst;
}

struct Models {
  t2a::predict::TrackPredictor predictor;
  t2a::policy::ResidualPolicy policy;
  static Models& shipped() {
    static Models m = [] {
      t2a::policy::ResidualPolicyOptions po;
      po.num_threads = 1;
      return Models{
          t2a::predict::TrackPredictor::load(std::string(T2A_MODELS_DIR) + "/track_small_mw.safetensors", 1),
          t2a::policy::ResidualPolicy::load(std::string(T2A_MODELS_DIR) + "/residual_small_mw.safetensors", po)};
    }();
    return m;
  }
};

// The emulated episode and the direct one with the same plan source, policy and seed.
struct Pair {
  se::EmulatedEpisodeResult spot;
  t2a::sim::EpisodeOutcome direct;
};

// main_job: the main job's planner and trust region (PipelineConfig::recommended(), without the goal alignment:
// one still camera).
Pair run_both(const std::string& name, PlanSource source, bool residual, int max_steps = 50, bool main_job = false) {
  t2a::sim::EpisodeConfig d;
  d.plan_source = source;
  if (main_job) {
    d.pipeline = t2a::pipeline::PipelineConfig::recommended();
    d.pipeline.align_goal.reset();
  }
  d.pipeline.executor.mode = t2a::policy::ControlMode::kOpenLoop;
  d.pipeline.executor.max_steps = max_steps;
  if (source == PlanSource::kTrackModel) {
    d.predictor = &Models::shipped().predictor;
    d.predict_options.sampler.kind = t2a::diffusion::SamplerKind::kDPMSolverPP2M;
    d.predict_options.sampler.steps = 10;
  }
  if (residual) {
    d.policy = &Models::shipped().policy;
    d.pipeline.executor.mode = t2a::policy::ControlMode::kResidual;
  }
  se::EmulatedEpisodeConfig e;
  e.episode = d;
  e.hand_camera = false;  // the scene camera on both paths, so that tracks and plans compare exactly
  const auto t = task(name);
  Pair p{se::run_emulated_episode(t, e), {}};
  p.direct = t2a::sim::run_episode(t, d);
  return p;
}

// `track_tolerance_px`: for a share `within` of the points (95% unless said); the JPEG-coded image can send a
// diffusion sample of a few points elsewhere.
void expect_same_episode(const Pair& p, double track_tolerance_px, double plan_tolerance_m, double within = 0.95) {
  ASSERT_TRUE(p.spot.connect_error.empty()) << p.spot.connect_error;
  EXPECT_TRUE(p.spot.pipeline.ok()) << p.spot.pipeline.run.message << " / " << p.spot.pipeline.plan_message
                                    << " / the emulator: " << p.spot.emulator.last_unreachable;
  EXPECT_TRUE(p.direct.run.ok()) << p.direct.run.message;
  EXPECT_TRUE(p.direct.success.success) << "the direct episode fails: the comparison needs a solved one";
  EXPECT_TRUE(p.spot.success.success) << "joint error " << p.spot.success.joint_error;
  ASSERT_TRUE(p.spot.pipeline.tracks && p.direct.tracks);
  EXPECT_EQ(p.spot.pipeline.tracks->num_points(), p.direct.tracks->num_points());
  EXPECT_LE(track_difference(*p.spot.pipeline.tracks, *p.direct.tracks, within), track_tolerance_px);
  EXPECT_LE(track_difference(*p.spot.pipeline.tracks, *p.direct.tracks, 0.5), 0.2 * track_tolerance_px + 1e-3);
  const auto spot_plan = se::plan_in_sim(p.spot);  // as the simulated robot would have had it
  EXPECT_EQ(spot_plan.size(), p.direct.run.plan.size());
  EXPECT_LE(largest_plan_difference(spot_plan, p.direct.run.plan), plan_tolerance_m);
  EXPECT_LE(largest_axis_difference(spot_plan, p.direct.run.plan), 0.05);
  EXPECT_GT(p.spot.emulator.arm_commands, 0);
  EXPECT_GT(p.spot.latency.steps, 0);
}

// Oracle tracks are the emulator's world's own, so they are the same exactly; the plan differs only by the depth's
// millimetre steps (RAW DEPTH_U16) and the JPEG-coded image.
TEST(SpotEmulator, OracleTracksOpenTheDrawerThroughTheAdapterAsDirectly) {
  expect_same_episode(run_both("drawer_open", PlanSource::kOracleTracks, false), 1e-3, 0.01);
}

TEST(SpotEmulator, OracleTracksOpenTheDoorThroughTheAdapterAsDirectly) {
  expect_same_episode(run_both("door_open", PlanSource::kOracleTracks, false), 1e-3, 0.01);
}

// The shipped models (DPM-Solver++-10, the residual policy): the track model sees the JPEG of the image the direct
// episode sees exactly, so its tracks differ by a little.
TEST(SpotEmulator, PredictedTracksOpenTheDrawerThroughTheAdapterAsDirectly) {
  expect_same_episode(run_both("drawer_open", PlanSource::kTrackModel, true), 3.0, 0.02);
}

TEST(SpotEmulator, PredictedTracksOpenTheDoorThroughTheAdapterAsDirectly) {
  expect_same_episode(run_both("door_open", PlanSource::kTrackModel, true), 3.0, 0.02);
}

int limited_steps(const std::vector<t2a::robot::StepRecord>& steps) {
  return static_cast<int>(std::count_if(steps.begin(), steps.end(), [](const auto& s) { return s.residual_limited; }));
}

// The recommended refinement and trust region (t2a-spot's defaults) act on the adapter's path as on the simulated
// robot's. 90% of the tracks agree, not 95%: the adapter's images (start and goal) are JPEGs and the direct path's are
// not, so the change rules see the coding's differences and a few matches land elsewhere; the plan and the outcome are
// the same.
TEST(SpotEmulator, TheMainJobsRefinementAndTrustRegionActThroughTheAdapterAsDirectly) {
  const Pair p = run_both("drawer_open", PlanSource::kTrackModel, true, 50, true);
  expect_same_episode(p, 3.0, 0.02, 0.9);
  ASSERT_TRUE(p.direct.refinement.has_value()) << "the direct episode was not refined";
  EXPECT_GT(p.spot.pipeline.refinement.considered, 0);
  EXPECT_NEAR(p.spot.pipeline.refinement.considered, p.direct.refinement->considered,
              0.1 * p.direct.refinement->considered + 2);
  EXPECT_GT(limited_steps(p.spot.pipeline.run.steps), 0) << "no residual was held to the trust region";
  EXPECT_GT(limited_steps(p.direct.run.steps), 0);
}

// ---- Failure paths: short oracle-track episodes on the drawer ----

// The scene camera: no visit to the capture pose, so that a step's fault lands in the control loop.
se::EmulatedEpisodeConfig short_episode(int steps = 12) {
  se::EmulatedEpisodeConfig e;
  e.hand_camera = false;
  e.episode.plan_source = PlanSource::kOracleTracks;
  e.episode.pipeline.executor.max_steps = steps;
  return e;
}

// Every failure below ends the same way: a status, an arm that no longer moves, the lease returned, and no motion
// command after the fault first showed itself to the adapter (the emulator counts them).
struct Ending {
  bool moving = true, lease_held = true;
};

se::EmulatedEpisodeConfig watched(se::EmulatedEpisodeConfig e, Ending& ending) {
  e.after_episode = [&ending](se::SpotEmulator& emulator) {
    ending.moving = emulator.arm_moving();
    ending.lease_held = emulator.lease_held();
  };
  return e;
}

void expect_clean_ending(const Ending& ending, const se::EmulatedEpisodeResult& r) {
  EXPECT_FALSE(ending.moving) << "the arm still moves after the episode";
  EXPECT_FALSE(ending.lease_held) << "the adapter kept the lease";
  EXPECT_TRUE(r.emulator.fault_shown) << "the fault never reached the adapter";
  EXPECT_EQ(r.emulator.motion_commands_after_fault, 0) << r.pipeline.run.message;
}

// One EpisodeConfig runs both paths, so what the emulator cannot do is refused by name rather than ignored.
TEST(SpotEmulator, WhatTheEmulatorCannotRenderIsRefusedByName) {
  const auto refused = [](const se::EmulatedEpisodeConfig& e, const std::string& words) {
    try {
      se::run_emulated_episode(task("drawer_open"), e);
      ADD_FAILURE() << "accepted: " << words;
    } catch (const t2a::InvalidArgument& error) {
      EXPECT_NE(std::string(error.what()).find(words), std::string::npos) << error.what();
    }
  };
  auto e = short_episode();
  e.episode.variation = t2a::sim::Variation::realistic();
  refused(e, "no variation");
  e = short_episode();
  e.episode.yaw_jitter = 0.1;
  refused(e, "positions only");
  e = short_episode();
  e.episode.save_frames = true;
  refused(e, "no frames");
}

TEST(SpotEmulator, ALeaseHeldByAnotherClientEndsTheEpisodeBeforeAnythingMoves) {
  auto e = short_episode();
  e.before_connect = [](se::SpotEmulator& emulator) { emulator.take_lease_elsewhere(); };
  const auto r = se::run_emulated_episode(task("drawer_open"), e);
  ASSERT_TRUE(r.connect_error.empty()) << r.connect_error;
  EXPECT_EQ(r.pipeline.run.status, EpisodeStatus::kRobotError);
  EXPECT_NE(r.pipeline.run.message.find("cannot acquire the body lease"), std::string::npos) << r.pipeline.run.message;
  EXPECT_NE(r.pipeline.run.message.find("RESOURCE_ALREADY_CLAIMED"), std::string::npos) << r.pipeline.run.message;
  EXPECT_EQ(r.emulator.arm_commands, 0);
}

TEST(SpotEmulator, TheLeaseTakenMidEpisodeEndsItWithTheSdksMessage) {
  auto e = short_episode();
  e.on_step = [](se::SpotEmulator& emulator, int step) {
    if (step == 3) emulator.take_lease_elsewhere();
  };
  const auto r = se::run_emulated_episode(task("drawer_open"), e);
  EXPECT_EQ(r.pipeline.run.status, EpisodeStatus::kRobotError);
  EXPECT_NE(r.pipeline.run.message.find("step 3"), std::string::npos) << r.pipeline.run.message;
  EXPECT_NE(r.pipeline.run.message.find("refused"), std::string::npos) << r.pipeline.run.message;
  EXPECT_LE(r.emulator.arm_commands, 3);
  EXPECT_TRUE(r.emulator.fault_shown);
  EXPECT_EQ(r.emulator.motion_commands_after_fault, 0) << r.pipeline.run.message;
}

TEST(SpotEmulator, AnEStopMidEpisodeStopsTheArmAndEndsTheEpisode) {
  auto e = short_episode();
  bool moving_after = true;
  e.on_step = [&](se::SpotEmulator& emulator, int step) {
    if (step == 3) emulator.set_estop(true);
  };
  e.after_episode = [&](se::SpotEmulator& emulator) { moving_after = emulator.arm_moving(); };
  const auto t0 = std::chrono::steady_clock::now();
  const auto r = se::run_emulated_episode(task("drawer_open"), e);
  EXPECT_LT(seconds_since(t0), 30.0);
  EXPECT_FALSE(r.pipeline.ok());
  EXPECT_TRUE(r.pipeline.run.status == EpisodeStatus::kSafetyStop ||
              r.pipeline.run.status == EpisodeStatus::kRobotError)
      << t2a::robot::to_string(r.pipeline.run.status);
  EXPECT_LE(r.pipeline.run.steps.size(), 5u) << r.pipeline.run.message;
  EXPECT_NE(r.pipeline.run.message.find("the robot is E-stopped: ESTOP_LEVEL_CUT"), std::string::npos)
      << r.pipeline.run.message;
  EXPECT_TRUE(r.emulator.motors_cut_by_estop);
  EXPECT_EQ(r.emulator.motion_commands_after_fault, 0) << r.pipeline.run.message;
  EXPECT_FALSE(moving_after);
  EXPECT_FALSE(r.success.success);
}

// The arm accepts the command and makes no progress: the robot reports the trajectory stalled once its time is up,
// and the episode ends there (the next target would only push harder against whatever holds the arm).
TEST(SpotEmulator, AStalledArmEndsTheEpisodeWithItsStatus) {
  Ending ending;
  auto e = watched(short_episode(8), ending);
  e.on_step = [](se::SpotEmulator& emulator, int step) {
    if (step == 2) emulator.stall_arm(true);
  };
  const auto t0 = std::chrono::steady_clock::now();
  const auto r = se::run_emulated_episode(task("drawer_open"), e);
  EXPECT_LT(seconds_since(t0), 30.0);
  const std::string& message = r.pipeline.run.message;
  EXPECT_EQ(r.pipeline.run.status, EpisodeStatus::kRobotError) << message;
  EXPECT_NE(message.find("step 2"), std::string::npos) << message;
  EXPECT_NE(message.find("STATUS_TRAJECTORY_STALLED"), std::string::npos) << message;
  EXPECT_EQ(r.emulator.arm_commands, 3) << message;
  EXPECT_FALSE(r.success.success);
  expect_clean_ending(ending, r);
}

// An image service that answers later than the adapter's RPC deadline (a hung service): the capture that asked ends
// the episode within the deadline, naming the call, instead of waiting for the SDK's default 30 s.
TEST(SpotEmulator, AHungImageServiceEndsTheEpisodeWithinTheRpcDeadline) {
  Ending ending;
  auto e = watched(short_episode(), ending);
  e.on_step = [](se::SpotEmulator& emulator, int step) {
    if (step == 2) emulator.delay_images(60.0);
  };
  const auto t0 = std::chrono::steady_clock::now();
  const auto r = se::run_emulated_episode(task("drawer_open"), e);
  EXPECT_LT(seconds_since(t0), 25.0);  // the 5 s deadline, not the SDK's 30 s, nor the 60 s delay
  const std::string& message = r.pipeline.run.message;
  EXPECT_EQ(r.pipeline.run.status, EpisodeStatus::kRobotError) << message;
  EXPECT_NE(message.find("step 3: capture"), std::string::npos) << message;
  EXPECT_NE(message.find("GetImage"), std::string::npos) << message;
  EXPECT_EQ(r.emulator.arm_commands, 3) << message;
  expect_clean_ending(ending, r);
}

TEST(SpotEmulator, ADroppedConnectionEndsTheEpisodeAndTheRobotStopsTheArm) {
  auto e = short_episode();
  e.on_step = [](se::SpotEmulator& emulator, int step) {
    if (step == 3) emulator.drop_connections();
  };
  bool moving_after = true;
  // The lease keep-alive last checked in at most 2 s before the drop; the robot stops the arm 3 s after that.
  e.after_episode = [&](se::SpotEmulator& emulator) {
    std::this_thread::sleep_for(std::chrono::milliseconds(3500));
    moving_after = emulator.arm_moving();
  };
  const auto t0 = std::chrono::steady_clock::now();
  const auto r = se::run_emulated_episode(task("drawer_open"), e);
  EXPECT_LT(seconds_since(t0), 60.0);
  EXPECT_EQ(r.pipeline.run.status, EpisodeStatus::kRobotError);
  EXPECT_NE(r.pipeline.run.message.find("step 3"), std::string::npos) << r.pipeline.run.message;
  EXPECT_TRUE(r.emulator.arm_stopped_by_comms_loss);
  EXPECT_FALSE(moving_after);
}

TEST(SpotEmulator, AMalformedImageIsAnErrorThatNamesIt) {
  auto e = short_episode();
  e.on_step = [](se::SpotEmulator& emulator, int step) {
    if (step == 2) emulator.set_image_fault(se::ImageFault::kCorruptJpeg);
  };
  const auto r = se::run_emulated_episode(task("drawer_open"), e);
  EXPECT_EQ(r.pipeline.run.status, EpisodeStatus::kRobotError);
  EXPECT_NE(r.pipeline.run.message.find("step 3: capture"), std::string::npos) << r.pipeline.run.message;
  EXPECT_NE(r.pipeline.run.message.find("hand_color_image"), std::string::npos) << r.pipeline.run.message;
}

// depth_scale is the raw value of one metre; an adapter that took millimetres for granted would read this depth
// four times too far and grasp 2 m behind the drawer.
TEST(SpotEmulator, ADepthScaleOtherThanMillimetresIsReadAsTheSourceSaysIt) {
  const auto plan_with_scale = [](double scale) {
    auto e = short_episode();
    e.before_connect = [scale](se::SpotEmulator& emulator) { emulator.set_depth_scale(scale); };
    const auto r = se::run_emulated_episode(task("drawer_open"), e);
    EXPECT_TRUE(r.pipeline.ok()) << r.pipeline.run.message;
    return r.pipeline.run.plan;
  };
  const auto millimetres = plan_with_scale(1000.0), quarter_millimetres = plan_with_scale(4000.0);
  ASSERT_FALSE(millimetres.empty());
  EXPECT_EQ(millimetres.size(), quarter_millimetres.size());
  EXPECT_LE(largest_plan_difference(millimetres, quarter_millimetres), 0.005);
}

// Images the adapter cannot use: the episode ends at the capture that got them, naming the source and the defect.
TEST(SpotEmulator, ImagesTheAdapterCannotUseEndTheEpisodeNamingWhy) {
  struct Case {
    se::ImageFault fault;
    std::vector<std::string> words;
  };
  const std::vector<Case> cases = {
      {se::ImageFault::kMissingDepth, {"hand_depth_in_hand_color_frame", "STATUS_UNKNOWN_CAMERA"}},
      {se::ImageFault::kNoPinhole, {"hand_color_image", "no pinhole camera model"}},
      {se::ImageFault::kDepthSizeMismatch, {"is not the size of the colour image"}},
  };
  for (const Case& c : cases) {
    Ending ending;
    auto e = watched(short_episode(), ending);
    e.on_step = [&c](se::SpotEmulator& emulator, int step) {
      if (step == 2) emulator.set_image_fault(c.fault);
    };
    const auto r = se::run_emulated_episode(task("drawer_open"), e);
    const std::string& message = r.pipeline.run.message;
    EXPECT_EQ(r.pipeline.run.status, EpisodeStatus::kRobotError) << message;
    EXPECT_NE(message.find("step 3: capture"), std::string::npos) << message;
    for (const std::string& w : c.words) EXPECT_NE(message.find(w), std::string::npos) << w << " / " << message;
    EXPECT_EQ(r.emulator.arm_commands, 3) << message;  // steps 0, 1 and 2; none after the bad capture
    expect_clean_ending(ending, r);
  }
}

// The robot answers an arm command with STATUS_COMMAND_TIMED_OUT: the episode ends there with that status's name.
TEST(SpotEmulator, ACommandTheRobotTimedOutEndsTheEpisodeWithItsStatus) {
  Ending ending;
  auto e = watched(short_episode(), ending);
  e.on_step = [](se::SpotEmulator& emulator, int step) {
    if (step == 2) emulator.time_out_arm(true);
  };
  const auto r = se::run_emulated_episode(task("drawer_open"), e);
  const std::string& message = r.pipeline.run.message;
  EXPECT_EQ(r.pipeline.run.status, EpisodeStatus::kRobotError) << message;
  EXPECT_NE(message.find("step 2"), std::string::npos) << message;
  EXPECT_NE(message.find("STATUS_COMMAND_TIMED_OUT"), std::string::npos) << message;
  EXPECT_EQ(r.emulator.arm_commands, 3) << message;
  expect_clean_ending(ending, r);
}

// An E-Stop engaged before the program starts: activation fails, nothing moves, and the status says why.
TEST(SpotEmulator, AnEStopBeforeActivationMovesNothingAndSaysSo) {
  Ending ending;
  auto e = watched(short_episode(), ending);
  e.before_connect = [](se::SpotEmulator& emulator) { emulator.set_estop(true); };
  const auto r = se::run_emulated_episode(task("drawer_open"), e);
  const std::string& message = r.pipeline.run.message;
  EXPECT_EQ(r.pipeline.run.status, EpisodeStatus::kRobotError) << message;
  EXPECT_NE(message.find("activate"), std::string::npos) << message;
  EXPECT_NE(message.find("E-stop"), std::string::npos) << message;
  EXPECT_EQ(r.emulator.arm_commands, 0) << message;
  EXPECT_FALSE(ending.moving);
  EXPECT_FALSE(ending.lease_held);
  EXPECT_EQ(r.emulator.motion_commands, 0) << message;
}

// A server with `cert`'s certificate, and a client of it that trusts `cert`'s authority with the right password.
se::SpotEmulatorOptions server_options(const se::TestCertificate& cert) {
  se::SpotEmulatorOptions eo;
  eo.certificate_pem = cert.server_pem;
  eo.private_key_pem = cert.key_pem;
  return eo;
}

t2a::spot::SpotRobotOptions client_options(const se::SpotEmulator& emulator, const se::TestCertificate& cert) {
  t2a::spot::SpotRobotOptions so;
  so.address = emulator.host();
  so.port = emulator.port();
  so.username = emulator.options().username;
  so.password = emulator.options().password;
  so.root_certificate_pem = cert.ca_pem;
  return so;
}

// A stand, the arm's ready and its stow take time on a robot: activate() returns once the robot stands with its arm
// at ready, deactivate() once the arm is stowed (0.6 s each in the emulator), not when the commands were sent.
TEST(SpotEmulator, ActivationWaitsForTheStandAndTheArmsReadyPosition) {
  const se::TestCertificate cert = se::make_test_certificate();
  se::SpotEmulator emulator(task("drawer_open"), server_options(cert));
  t2a::spot::SpotRobotOptions so = client_options(emulator, cert);
  so.own_estop = true;
  t2a::spot::SpotRobot robot(so);
  auto t0 = std::chrono::steady_clock::now();
  robot.activate();
  EXPECT_GE(seconds_since(t0), 0.6);
  EXPECT_TRUE(robot.is_active());
  EXPECT_TRUE(emulator.lease_held());
  t0 = std::chrono::steady_clock::now();
  robot.deactivate();
  EXPECT_GE(seconds_since(t0), 0.6);
  EXPECT_FALSE(emulator.lease_held());
}

// Spot's arm in the emulator: a hand pose 1.5 m ahead of the body is out of the arm's reach. The adapter says so
// before sending it (why_unreachable, from SpotArm's kinematics); sent anyway, the robot accepts it, reports the
// trajectory stalled, and the hand stays where it was.
TEST(SpotEmulator, AHandPoseOutOfTheArmsReachIsSaidSoAndStallsWhenSent) {
  const se::TestCertificate cert = se::make_test_certificate();
  se::SpotEmulator emulator(task("drawer_open"), server_options(cert));
  t2a::spot::SpotRobotOptions so = client_options(emulator, cert);
  so.own_estop = true;
  so.tool_reach = emulator.tool_reach();
  t2a::spot::SpotRobot robot(so);
  robot.activate();
  const t2a::robot::Observation o = robot.capture();
  EXPECT_FALSE(robot.why_unreachable(o.ee_in_base)) << "the hand's own pose";
  t2a::robot::Pose far = o.ee_in_base;
  far.translation() = Eigen::Vector3d(1.5, 0.0, 0.3);
  const auto why = robot.why_unreachable(far);
  ASSERT_TRUE(why);
  EXPECT_NE(why->find("from the shoulder"), std::string::npos) << *why;
  const t2a::Pose before = emulator.hand_pose();
  const t2a::robot::CommandId id = robot.send_ee_pose(far, 0.3);
  try {
    robot.wait(id, 2.0);
    ADD_FAILURE() << "no error for a stalled trajectory";
  } catch (const t2a::IoError& e) {
    EXPECT_NE(std::string(e.what()).find("STATUS_TRAJECTORY_STALLED"), std::string::npos) << e.what();
  }
  EXPECT_EQ(emulator.stats().unreachable_commands, 1);
  EXPECT_NE(emulator.stats().last_unreachable.find("from the shoulder"), std::string::npos);
  EXPECT_LT((emulator.hand_pose().translation() - before.translation()).norm(), 0.005);
  robot.deactivate();
}

// The camera rides on the hand: its pose (from the image's frame tree) follows the hand, and at the emulator's
// capture pose it is where the scene's fixed camera is, so that the track model sees the view it was trained on.
TEST(SpotEmulator, TheHandCameraFollowsTheHandAndSeesAsTheSceneCameraAtTheCapturePose) {
  const se::TestCertificate cert = se::make_test_certificate();
  se::SpotEmulatorOptions fixed_options = server_options(cert);
  fixed_options.hand_camera = false;
  se::SpotEmulator on_hand(task("drawer_open"), server_options(cert)), fixed(task("drawer_open"), fixed_options);
  t2a::spot::SpotRobotOptions so = client_options(fixed, cert);
  so.own_estop = true;
  t2a::robot::Pose scene_camera;
  {
    t2a::spot::SpotRobot robot(so);
    robot.activate();
    scene_camera = robot.capture().camera_to_base;
    robot.deactivate();
  }
  so = client_options(on_hand, cert);
  so.own_estop = true;
  so.capture_pose = on_hand.capture_pose();
  t2a::spot::SpotRobot robot(so);
  robot.activate();
  const t2a::robot::Observation start = robot.capture();
  EXPECT_GT((start.camera_to_base.translation() - scene_camera.translation()).norm(), 0.1);
  EXPECT_FALSE(robot.why_unreachable(*so.capture_pose)) << *robot.why_unreachable(*so.capture_pose);
  t2a::robot::SafetyLimits limits;
  limits.workspace = Eigen::AlignedBox3d(Eigen::Vector3d::Constant(-2.0), Eigen::Vector3d::Constant(2.0));
  limits.watchdog_timeout = 0.0;
  t2a::robot::SafeRobot safe(robot, limits);
  const t2a::robot::MoveResult moved = t2a::robot::move_in_steps(safe, *so.capture_pose, 0.2, 0.4, 200);
  ASSERT_TRUE(moved.ok()) << moved.message;
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the last step's trajectory ends
  const t2a::robot::Observation there = robot.capture();
  EXPECT_LT((there.ee_in_base.translation() - so.capture_pose->translation()).norm(), 0.003);
  EXPECT_LT((there.camera_to_base.translation() - scene_camera.translation()).norm(), 0.004);
  EXPECT_LT(Eigen::AngleAxisd(there.camera_to_base.linear().transpose() * scene_camera.linear()).angle(), 0.01);
  // The camera moves with the hand, 10 cm of hand motion about 10 cm of camera motion.
  t2a::robot::Pose lower = there.ee_in_base;
  lower.translation().z() -= 0.1;
  ASSERT_TRUE(t2a::robot::move_in_steps(safe, lower, 0.2, 0.4, 200).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_NEAR((robot.capture().camera_to_base.translation() - there.camera_to_base.translation()).norm(), 0.1, 0.01);
  robot.deactivate();
}

// A pipeline episode from the hand camera: its start image is taken at the capture pose (the hand goes there and
// back), and the shipped policy, trained on a fixed camera, is not run: the episode goes open loop and says why.
TEST(SpotEmulator, AHandCameraEpisodeVisitsTheCapturePoseAndRunsAFixedCameraPolicyOpenLoop) {
  se::EmulatedEpisodeConfig e;
  e.episode.plan_source = PlanSource::kOracleTracks;
  e.episode.policy = &Models::shipped().policy;
  e.episode.pipeline.executor.mode = t2a::policy::ControlMode::kResidual;
  const auto r = se::run_emulated_episode(task("drawer_open"), e);
  ASSERT_TRUE(r.connect_error.empty()) << r.connect_error;
  EXPECT_TRUE(r.pipeline.ok()) << r.pipeline.run.message;
  EXPECT_GT(r.pipeline.run.capture_steps, 10);
  EXPECT_NE(r.pipeline.run.open_loop_why.find("trained on a fixed camera"), std::string::npos)
      << r.pipeline.run.open_loop_why;
  for (const auto& step : r.pipeline.run.steps) EXPECT_EQ(step.mode, t2a::policy::ControlMode::kOpenLoop);
  EXPECT_EQ(r.pipeline.policy_seconds, 0.0);
  EXPECT_TRUE(r.success.success) << "joint error " << r.success.joint_error;
}

TEST(SpotEmulator, AWrongPasswordIsRefusedWithTheSdksMessage) {
  const se::TestCertificate cert = se::make_test_certificate();
  se::SpotEmulator emulator(task("drawer_open"), server_options(cert));
  t2a::spot::SpotRobotOptions so = client_options(emulator, cert);
  so.password = "not-the-password";
  try {
    t2a::spot::SpotRobot robot(so);
    FAIL() << "connected with a wrong password";
  } catch (const t2a::IoError& err) {
    EXPECT_NE(std::string(err.what()).find("authentication failed"), std::string::npos) << err.what();
  }
}

TEST(SpotEmulator, AServerWhoseCertificateTheClientDoesNotTrustIsRefused) {
  const se::TestCertificate cert = se::make_test_certificate(), other = se::make_test_certificate();
  se::SpotEmulator emulator(task("drawer_open"), server_options(cert));
  const t2a::spot::SpotRobotOptions so = client_options(emulator, other);  // trusts another authority
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_THROW(t2a::spot::SpotRobot robot(so), t2a::IoError);
  EXPECT_LT(seconds_since(t0), 60.0);
}

// OpenSSL's atexit cleanup would free its state under gRPC's running threads (openssl_at_exit.hpp). In a child
// process, a handler registered before anything touches OpenSSL runs after any handler that OpenSSL registers, and
// finds OpenSSL still able to initialise only if no cleanup ran (after OPENSSL_cleanup it refuses).
void exit_with_openssl_state() { std::_Exit(OPENSSL_init_crypto(0, nullptr) == 1 ? 0 : 1); }

TEST(SpotEmulator, OpenSslIsNotCleanedUpAtExitUnderGrpcsThreads) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");  // the child runs this test alone, from main
  EXPECT_EXIT(
      {
        std::atexit(exit_with_openssl_state);
        const se::TestCertificate cert = se::make_test_certificate();
        se::SpotEmulator emulator(task("drawer_open"), server_options(cert));
        t2a::spot::SpotRobot robot(client_options(emulator, cert));
        std::exit(0);  // with the server's and the client's threads running, as a program that returns from main
      },
      ::testing::ExitedWithCode(0), "");
}

}  // namespace
