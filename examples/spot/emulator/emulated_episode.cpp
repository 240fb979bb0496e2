// run_emulated_episode (emulated_episode.hpp): the pipeline through SpotRobot and the SDK against SpotEmulator.
#include "emulated_episode.hpp"

#include "spot_robot.hpp"

#include <t2a_sim/variation.hpp>

#include <track2act/io/overlay.hpp>
#include <track2act/io/tracks_io.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <memory>
#include <utility>

namespace t2a::spot_emulator {

namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

}  // namespace

robot::Observation TimedRobot::capture() {
  const auto t0 = std::chrono::steady_clock::now();
  robot::Observation o = inner_.capture();
  capture_ms_.push_back(ms_since(t0));
  return o;
}

robot::CommandId TimedRobot::send_ee_pose(const robot::Pose& target, double duration_s) {
  const auto t0 = std::chrono::steady_clock::now();
  const robot::CommandId id = inner_.send_ee_pose(target, duration_s);
  command_ms_.push_back(ms_since(t0));
  return id;
}

StepLatency median_latency(const TimedRobot& robot) {
  StepLatency l;
  l.capture_ms = median(robot.capture_ms());
  l.command_ms = median(robot.command_ms());
  l.steps = static_cast<int>(robot.command_ms().size());
  return l;
}

namespace {

// What the emulator cannot do as sim::run_episode does is refused by name.
void check_supported(const sim::EpisodeConfig& c) {
  if (c.plan_source == sim::PlanSource::kTrackModel && c.predictor == nullptr) {
    throw InvalidArgument("run_emulated_episode: the track-model plan source needs a TrackPredictor");
  }
  if (c.plan_source == sim::PlanSource::kExpert) {
    throw InvalidArgument("run_emulated_episode: the expert plan source is not a pipeline (use tracks)");
  }
  if (c.variation.any()) {
    throw InvalidArgument("run_emulated_episode: the emulator renders the task as written (no variation: " +
                          to_string(c.variation) + ")");
  }
  if (c.yaw_jitter != 0.0) throw InvalidArgument("run_emulated_episode: the emulator jitters positions only");
  if (c.save_frames) throw InvalidArgument("run_emulated_episode: the emulator saves no frames");
}

}  // namespace

EmulatedEpisodeResult run_emulated_episode(const sim::TaskSpec& task, const EmulatedEpisodeConfig& emulated) {
  const sim::EpisodeConfig& config = emulated.episode;
  check_supported(config);
  const TestCertificate cert = make_test_certificate();
  SpotEmulatorOptions eo;
  eo.certificate_pem = cert.server_pem;
  eo.private_key_pem = cert.key_pem;
  eo.time_scale = emulated.time_scale;
  eo.seed = config.seed;
  eo.position_jitter = config.position_jitter;
  eo.track_horizon = config.track_horizon;
  eo.hand_camera = emulated.hand_camera;
  SpotEmulator emulator(task, eo);
  if (emulated.before_connect) emulated.before_connect(emulator);

  EmulatedEpisodeResult result;
  spot::SpotRobotOptions so;
  so.address = emulator.host();
  so.port = emulator.port();
  so.username = eo.username;
  so.password = eo.password;
  so.root_certificate_pem = cert.ca_pem;
  so.client_name = "t2a-spot-emulated";
  so.own_estop = true;  // the emulated robot has no other E-Stop client
  so.tool_reach = emulator.tool_reach();
  if (emulated.capture_pose) {
    so.capture_pose = *emulated.capture_pose;
  } else if (emulated.hand_camera) {
    so.capture_pose = emulator.capture_pose();
  }
  std::unique_ptr<spot::SpotRobot> spot;
  try {
    spot = std::make_unique<spot::SpotRobot>(so);
  } catch (const std::exception& e) {
    result.connect_error = e.what();
    if (emulated.after_episode) emulated.after_episode(emulator);
    result.emulator = emulator.stats();
    return result;
  }
  result.hand_tool = spot->tool_frame();
  TimedRobot timed(*spot);
  // The robot's base frame is flat_body, at the emulated Spot's body: the sim's workspace box moves with it, and the
  // residual policy (trained in the sim's base frame) gets its poses there.
  robot::SafetyLimits limits = config.limits;
  limits.workspace.translate(body_in_sim().inverse().translation());
  robot::SafeRobot safe(timed, limits);

  pipeline::PipelineConfig pc = config.pipeline;
  pc.executor.corrector_base = body_in_sim().inverse();
  if (pc.change_queries) pc.change_queries->seed = config.seed;
  if (!config.out_dir.empty()) {
    std::filesystem::create_directories(config.out_dir);
    pc.executor.log_path = config.out_dir + "/log.jsonl";
  }
  if (emulated.on_step) {
    pc.executor.on_frame = [&](int step, const robot::Observation&) { emulated.on_step(emulator, step); };
  }
  pipeline::TrackSource source;
  if (config.plan_source == sim::PlanSource::kTrackModel) {
    predict::PredictOptions o = config.predict_options;
    o.seed = config.seed;
    source = pipeline::predicted_tracks(*config.predictor, o);
  } else {
    // Seen from the capture pose, where the start image was taken (the hand came back since), or the scene camera.
    std::optional<Pose> camera;
    if (so.capture_pose && emulated.hand_camera) camera = *so.capture_pose * hand_to_camera();
    source = [&emulator, camera](const io::Image&, const io::Image&, const Points2f& queries) {
      return emulator.ground_truth_tracks(queries, camera);
    };
  }
  const pipeline::CorrectorFactory corrector =
      config.policy ? pipeline::policy_corrector(*config.policy) : pipeline::CorrectorFactory{};
  // The goal image as the robot's camera would send it: JPEG at the quality the adapter asks for its colour images
  // (a user takes the goal with the same camera), so that the change rules compare two images of one sensor.
  io::Image goal = emulator.goal_image();
  sim::apply_jpeg(goal, static_cast<int>(std::lround(so.jpeg_quality)));
  try {
    result.pipeline = pipeline::run_pipeline(safe, goal, source, corrector, pc);
  } catch (...) {
    // after_episode still runs while the emulator exists (a test's injector thread may need joining).
    if (emulated.after_episode) emulated.after_episode(emulator);
    throw;
  }
  result.latency = median_latency(timed);
  try {
    spot->deactivate();
  } catch (const std::exception& e) {
    result.pipeline.run.message +=
        std::string(result.pipeline.run.message.empty() ? "" : "; ") + "deactivate: " + e.what();
  }
  if (emulated.after_episode) emulated.after_episode(emulator);
  result.success = emulator.evaluate();
  result.emulator = emulator.stats();
  if (!config.out_dir.empty()) {
    const std::string& out = config.out_dir;
    if (!result.pipeline.start_rgb.empty()) io::save_png(result.pipeline.start_rgb, out + "/start.png");
    io::save_png(emulator.goal_image(), out + "/goal.png");
    if (result.pipeline.tracks) {
      io::save_tracks_json(*result.pipeline.tracks, out + "/tracks.json");
      io::save_png(io::draw_tracks(result.pipeline.start_rgb, *result.pipeline.tracks), out + "/tracks.png");
    }
  }
  return result;
}

std::vector<policy::PlanStep> plan_in_sim(const EmulatedEpisodeResult& result) {
  const std::vector<policy::PlanStep>& plan = result.pipeline.run.plan;
  const size_t skip = std::min(plan.size(), static_cast<size_t>(std::max(result.pipeline.roll_steps, 0)));
  std::vector<policy::PlanStep> out(plan.begin() + static_cast<std::ptrdiff_t>(skip), plan.end());
  for (policy::PlanStep& s : out) {
    if (result.pipeline.half_turned)
      s.ee_in_base = result.hand_tool.half_turned(s.ee_in_base);  // a half turn undoes one
    s.ee_in_base = body_in_sim() * s.ee_in_base;
  }
  return out;
}

StepLatency direct_latency(const sim::TaskSpec& task, int steps) {
  sim::SimWorld world(task.scene);
  sim::prepare_episode(world, task, 2);
  sim::SimRobot sim_robot(world);
  TimedRobot timed(sim_robot);
  timed.activate();
  const robot::Pose home = sim_robot.ee_pose();
  for (int k = 0; k < steps; ++k) {
    timed.capture();
    robot::Pose target = home;
    target.translation().z() += (k % 2 == 0) ? 0.01 : 0.0;
    timed.wait(timed.send_ee_pose(target, 0.2), 1.0);
  }
  return median_latency(timed);
}

}  // namespace t2a::spot_emulator
