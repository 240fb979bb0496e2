// One episode of the whole pipeline through the Spot adapter and the SDK against the Spot emulator:
//   SpotEmulator(task) <- gRPC/TLS <- SpotRobot (spot_robot.hpp) <- SafeRobot <- pipeline::run_pipeline
// with the same goal image, track source, planner options and policy as sim::run_episode, so the two can be
// compared (t2a-spot --emulated, tests/spot). Also the per-step latency of a robot interface (capture, and the
// command round trip), to put the adapter path next to the simulated robot's own.
#pragma once

#include "spot_emulator.hpp"

#include "t2a_sim/episode.hpp"

#include <track2act/pipeline/run_pipeline.hpp>
#include <track2act/robot/robot_interface.hpp>

#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace t2a::spot_emulator {

// Wall time of a robot's capture() and send_ee_pose() calls (the rest is forwarded untimed).
class TimedRobot final : public robot::RobotInterface {
 public:
  explicit TimedRobot(robot::RobotInterface& inner) : inner_(inner) {}
  void activate() override { inner_.activate(); }
  void deactivate() override { inner_.deactivate(); }
  bool is_active() const override { return inner_.is_active(); }
  ToolFrame tool_frame() const override { return inner_.tool_frame(); }
  std::optional<std::string> why_unreachable(const robot::Pose& ee) const override {
    return inner_.why_unreachable(ee);
  }
  std::optional<robot::Pose> capture_pose() const override { return inner_.capture_pose(); }
  robot::Observation capture() override;
  robot::CommandId send_ee_pose(const robot::Pose& target, double duration_s) override;
  robot::WaitResult wait(robot::CommandId id, double timeout_s) override { return inner_.wait(id, timeout_s); }
  void set_gripper(double opening) override { inner_.set_gripper(opening); }
  void stop() override { inner_.stop(); }

  const std::vector<double>& capture_ms() const { return capture_ms_; }
  const std::vector<double>& command_ms() const { return command_ms_; }

 private:
  robot::RobotInterface& inner_;
  std::vector<double> capture_ms_, command_ms_;
};

// Medians over an episode's steps, in milliseconds.
struct StepLatency {
  double capture_ms = 0.0;  // one capture: colour + depth + state (through the SDK: GetImage + GetRobotState)
  double command_ms = 0.0;  // one arm pose command, sent and acknowledged
  int steps = 0;
};
StepLatency median_latency(const TimedRobot& robot);

struct EmulatedEpisodeConfig {
  // The episode as sim::run_episode takes it, so that one config runs both paths: the plan source (kTrackModel or
  // kOracleTracks), the models, the pipeline (its grasp is for the emulated hand's tool frame, its log by
  // out_dir's and its frame callback by on_step), the seed, the start jitter, the oracle tracks' horizon, the safety
  // limits and out_dir (the log, the start and goal images and the tracks). The emulator renders the task as
  // written: a variation, a yaw jitter or saved frames are refused, not ignored.
  sim::EpisodeConfig episode;
  double time_scale = 1.0;  // of the emulator's physics
  // The images come from the camera on the emulated hand, the start image at the emulator's capture pose
  // (SpotEmulator::capture_pose, given to the adapter as SpotRobotOptions::capture_pose); false: from the scene's
  // fixed camera, wherever the hand is.
  bool hand_camera = true;
  // Set: the adapter's capture pose instead of the emulator's (flat_body), with either camera.
  std::optional<Pose> capture_pose;
  // Called with the emulator before the adapter connects, and at every captured observation (step 0 is the first);
  // tests inject failures here.
  std::function<void(SpotEmulator&)> before_connect;
  std::function<void(SpotEmulator&, int step)> on_step;
  // After the adapter let go, before the task is judged; also when the adapter could not connect, and (then
  // rethrown) when the pipeline throws.
  std::function<void(SpotEmulator&)> after_episode;
};

struct EmulatedEpisodeResult {
  pipeline::PipelineResult pipeline;  // status, tracks, plan, steps, timings
  sim::SuccessReport success;         // judged in the emulator's world
  StepLatency latency;                // of the adapter path
  SpotEmulatorStats emulator;
  std::string connect_error;  // set when the adapter could not connect (no episode ran)
  ToolFrame hand_tool;        // the adapter's tool frame (Spot's hand, its reach the emulated gripper's)
};

// Runs the episode: starts an emulator for `task` on a loopback address with a fresh test certificate, connects a
// SpotRobot to it through the SDK and runs pipeline::run_pipeline with the sim's safety limits, moved to flat_body
// (body_in_sim()), and the residual policy given its poses in the sim's base frame (ExecutorOptions::corrector_base).
// The result's plan and steps are in flat_body.
EmulatedEpisodeResult run_emulated_episode(const sim::TaskSpec& task, const EmulatedEpisodeConfig& config);

// The emulated episode's plan as the simulated robot would have had it: in the simulator's base frame
// (body_in_sim()), without the roll in place and the half turn that made it reachable for Spot's arm
// (PipelineResult::half_turned). Still the hand's poses, not the simulated gripper's.
std::vector<policy::PlanStep> plan_in_sim(const EmulatedEpisodeResult& result);

// The simulated robot's own per-step latency on `task`: `steps` captures and short pose commands, each waited for.
StepLatency direct_latency(const sim::TaskSpec& task, int steps);

}  // namespace t2a::spot_emulator
