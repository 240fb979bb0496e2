// t2a-spot: the Spot adapter (spot_robot.hpp) over the Spot C++ SDK (t2a-spot --help lists the flags; every
// pipeline default is the main job's, pipeline::PipelineConfig::recommended()).
//   t2a-spot ROBOT [--out DIR] [--capture-pose P] [--move-test] [CONNECTION]
//       connects, activates (lease, power, stand, arm ready), moves the hand to the capture pose when one is given,
//       captures once from the hand camera and writes rgb.png, depth.png (8-bit, 0 = no reading) and depth_mm.pgm
//       (16-bit millimetres), prints the intrinsics and poses; --move-test also moves the hand 3 cm forward (+x of
//       flat_body) and back through SafeRobot. With the goal state set up, this takes the goal image.
//   t2a-spot ROBOT --goal GOAL.png --track-weights M [--policy-weights R] --tool-reach M [--capture-pose P]
//            [--corrector-base B] [--seed S] [PIPELINE] [CONNECTION]
//       the whole pipeline on the robot: one episode towards the goal image (taken by the same camera from the same
//       capture pose; the start image is taken there).
//   t2a-spot --emulated TASK.json (--track-weights M | --oracle-tracks) [--policy-weights R] [PIPELINE]
//            [--seed S] [--jitter M] [--time-scale X] [--fixed-camera]
//       the same episode through the adapter and the SDK against the Spot emulator (a gRPC server backed by the
//       simulated robot), then directly on the simulated robot, and compares tracks, plans, success and latency.
// CONNECTION: [--port P] [--root-cert CA.pem] [--own-estop] [--take-lease]; credentials from BOSDYN_CLIENT_USERNAME
// and BOSDYN_CLIENT_PASSWORD. Poses (P, B) are "x,y,z,qw,qx,qy,qz" in flat_body (pose_flag.hpp). PIPELINE: the flags of
// t2a-run (t2a_cli.hpp): the sampler, the goal alignment, the refinement, the motion model, the trust region, the
// control steps.
#include "pose_flag.hpp"
#include "spot_robot.hpp"

#include <t2a_pipeline_flags.hpp>

#include <track2act/io/image.hpp>
#include <track2act/pipeline/run_pipeline.hpp>
#include <track2act/robot/safety.hpp>

#ifdef T2A_SPOT_EMULATOR
#include "emulator/emulated_episode.hpp"
#include "t2a_sim/cli.hpp"
#endif

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>

namespace fs = std::filesystem;

namespace {

// Every flag of the three uses; the connection's only matter with ROBOT.
struct Flags {
  std::string address, out, goal, emulated, root_cert, policy_weights, capture_pose, corrector_base;
  bool move_test = false, own_estop = false, take_lease = false, oracle_tracks = false, fixed_camera = false,
       policy_on_hand_camera = false;
  int port = 0;
  double tool_reach = 0.0;
  double rpc_timeout = t2a::spot::SpotRobotOptions{}.rpc_timeout_s;
  unsigned seed = 0;
  double jitter = 0.0;
  double time_scale = 1.0;
  t2a::cli::TrackModelFlags track;
  t2a::cli::ComputeFlags compute;
  t2a::cli::PipelineFlags pipeline;
  CLI::Option* tool_reach_option = nullptr;

  void add_to(CLI::App& app) {
    app.add_option("ROBOT", address, "the robot's address (hostname or IP)");
    app.add_option("--out", out, "where to write images and the log (default: t2a-spot-out)");
    app.add_flag("--move-test", move_test, "after the capture, move the hand 3 cm forward and back");
    app.add_option("--port", port, "the robot's gRPC port (0: the SDK's default)")->check(CLI::Range(0, 65535));
    app.add_option("--root-cert", root_cert, "the robot's root certificate (PEM)")->check(CLI::ExistingFile);
    app.add_flag("--own-estop", own_estop, "register this client's own software E-Stop");
    app.add_flag("--take-lease", take_lease, "take the body lease from another client");
    app.add_option("--rpc-timeout", rpc_timeout, "s: a robot service that answers later than this is an error")
        ->check(CLI::Range(0.1, 60.0))
        ->capture_default_str();
    app.add_option("--goal", goal, "the goal image (taken by the hand camera): run the pipeline on the robot")
        ->check(CLI::ExistingFile);
    app.add_option("--capture-pose", capture_pose,
                   "x,y,z,qw,qx,qy,qz: the hand's pose (flat_body) from which the hand camera takes the start and "
                   "the goal image");
    app.add_option("--corrector-base", corrector_base,
                   "x,y,z,qw,qx,qy,qz: where the residual policy's training base frame lies in flat_body "
                   "(default: at flat_body)");
    tool_reach_option =
        app.add_option("--tool-reach", tool_reach,
                       "m from the hand frame's origin to where the jaws close, along its x axis (the approach)")
            ->check(CLI::Range(0.0, 0.5));
    app.add_option("--emulated", emulated, "a task file: the episode against the Spot emulator, then directly")
        ->check(CLI::ExistingFile);
    app.add_flag("--policy-on-hand-camera", policy_on_hand_camera,
                 "give a policy trained on a fixed camera the hand camera's images (default: such a policy is not "
                 "run with the hand camera, the episode goes open loop)");
    app.add_flag("--oracle-tracks", oracle_tracks, "with --emulated: plan from the simulator's exact tracks");
    app.add_flag("--fixed-camera", fixed_camera,
                 "with --emulated: images from the scene's fixed camera, not from the camera on the hand");
    app.add_option("--seed", seed,
                   "the sampler's and the change queries' seed (with --emulated: also the start's jitter)")
        ->check(CLI::Range(0L, (1L << 31) - 1));
    app.add_option("--jitter", jitter,
                   "with --emulated: each object's start moved by up to this on each axis, m (seeded by --seed; "
                   "t2a-eval's and t2a-spot-emulator's is 0.02)")
        ->check(CLI::Range(0.0, 0.05))
        ->capture_default_str();
    app.add_option("--time-scale", time_scale, "with --emulated: of the emulator's physics")
        ->check(CLI::Range(0.1, 10.0))
        ->capture_default_str();
    track.add_to(app);
    app.add_option("--policy-weights", policy_weights, "the residual (or actions) policy (safetensors)")
        ->check(CLI::ExistingFile);
    compute.add_to(app);
    pipeline.add_to(app);
  }
};

void print_pose(const char* name, const t2a::robot::Pose& pose) {
  const Eigen::Quaterniond q(pose.linear());
  const Eigen::Vector3d t = pose.translation();
  std::printf("%-15s t = (%+.4f, %+.4f, %+.4f) m  q(w,x,y,z) = (%+.4f, %+.4f, %+.4f, %+.4f)\n", name, t.x(), t.y(),
              t.z(), q.w(), q.x(), q.y(), q.z());
}

// 16-bit binary PGM (big-endian, as the format requires) of depth in millimetres; 0 = no reading.
void save_depth_pgm(const t2a::robot::DepthImage& depth, const std::string& path) {
  std::ofstream f(path, std::ios::binary);
  if (!f) throw t2a::IoError(path + ": cannot open for writing");
  f << "P5\n" << depth.width << " " << depth.height << "\n65535\n";
  for (float d : depth.pixels) {
    const double mm = std::isfinite(d) && d > 0.0f ? std::min(65535.0, std::round(d * 1000.0)) : 0.0;
    const auto v = static_cast<unsigned>(mm);
    f.put(static_cast<char>(v >> 8)).put(static_cast<char>(v & 0xff));
  }
  if (!f) throw t2a::IoError(path + ": write failed");
}

// Depth as an 8-bit grey PNG: 0 = no reading, 255 = the farthest reading.
void save_depth_png(const t2a::robot::DepthImage& depth, const std::string& path) {
  float far = 0.0f;
  for (float d : depth.pixels) {
    if (std::isfinite(d)) far = std::max(far, d);
  }
  t2a::io::Image grey(depth.width, depth.height, 1);
  for (size_t i = 0; i < depth.pixels.size(); ++i) {
    const float d = depth.pixels[i];
    grey.pixels[i] = far > 0.0f && std::isfinite(d) && d > 0.0f
                         ? static_cast<std::uint8_t>(std::clamp(1.0f + 254.0f * d / far, 1.0f, 255.0f))
                         : 0;
  }
  t2a::io::save_png(grey, path);
}

std::string read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw t2a::IoError(path + ": cannot open");
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

// The pipeline's renamed flags, and --grasp-backoff (the distance is now the hand's tool point, along its x axis).
std::vector<t2a::cli::Renamed> renames() {
  std::vector<t2a::cli::Renamed> r = t2a::cli::pipeline_renames();
  r.push_back({"--grasp-backoff", "--tool-reach"});
  return r;
}

t2a::spot::SpotRobotOptions connection(const Flags& f) {
  t2a::spot::SpotRobotOptions options = t2a::spot::SpotRobotOptions::from_env(f.address);
  options.own_estop = f.own_estop;
  options.take_lease = f.take_lease;
  options.port = f.port;
  options.tool_reach = f.tool_reach;
  options.rpc_timeout_s = f.rpc_timeout;
  if (!f.root_cert.empty()) options.root_certificate_pem = read_file(f.root_cert);
  if (!f.capture_pose.empty()) options.capture_pose = t2a::spot::parse_pose_flag("--capture-pose", f.capture_pose);
  return options;
}

// SafeRobot's limits for a hand whose tool point goes from `a` to `b` (its start and its capture pose): the box
// spanning both, `margin` wider on every side, 5 cm and 0.3 rad per command, a watchdog on its own thread.
t2a::robot::SafetyLimits limits_about(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double margin) {
  t2a::robot::SafetyLimits limits;
  limits.workspace = Eigen::AlignedBox3d(a.cwiseMin(b) - Eigen::Vector3d::Constant(margin),
                                         a.cwiseMax(b) + Eigen::Vector3d::Constant(margin));
  limits.max_translation_per_command = 0.05;
  limits.max_rotation_per_command = 0.3;
  limits.watchdog_timeout = 1.0;
  limits.watchdog_thread = true;
  return limits;
}

// To the capture pose in steps within SafeRobot's limits (robot::move_in_steps, at 5 Hz), stopped there.
void go_to_capture_pose(t2a::spot::SpotRobot& spot, const t2a::robot::Pose& capture) {
  const t2a::robot::Observation first = spot.capture();
  const t2a::ToolFrame tool = spot.tool_frame();
  t2a::robot::SafeRobot safe(
      spot, limits_about(tool.tool_pose(first.ee_in_base).translation(), tool.tool_pose(capture).translation(), 0.1));
  const t2a::robot::MoveResult moved = t2a::robot::move_in_steps(safe, capture, 0.2, 0.4, 200);
  safe.stop();
  if (!moved.ok()) throw t2a::Error("to the capture pose: " + moved.message);
  std::printf("capture    at the capture pose (%d steps)\n", moved.steps);
}

// +3 cm along x of the base frame and back, each in 2 s, through SafeRobot: a 10 cm box around the hand,
// 4 cm and 0.1 rad per command, rejection (not clamping) of anything beyond.
int move_test(t2a::spot::SpotRobot& spot, const t2a::robot::Observation& first) {
  t2a::robot::SafetyLimits limits;
  const Eigen::Vector3d hand = spot.tool_frame().tool_pose(first.ee_in_base).translation();  // its tool point
  limits.workspace =
      Eigen::AlignedBox3d(hand - Eigen::Vector3d::Constant(0.10), hand + Eigen::Vector3d::Constant(0.10));
  limits.max_translation_per_command = 0.04;
  limits.max_rotation_per_command = 0.1;
  limits.watchdog_timeout = 0.0;  // one command at a time here, each waited for
  limits.action = t2a::robot::SafetyLimits::Action::kReject;
  t2a::robot::SafeRobot safe(spot, limits);
  const t2a::robot::Observation start = safe.capture();  // the reference pose for the step limits
  t2a::robot::Pose target = start.ee_in_base;
  target.translation().x() += 0.03;
  const t2a::robot::Pose goals[2] = {target, start.ee_in_base};
  for (int k = 0; k < 2; ++k) {
    const t2a::robot::Pose& goal = goals[k];
    const t2a::robot::CommandReport report = safe.command_ee_pose(goal, 2.0);
    if (!report.sent) {
      std::fprintf(stderr, "t2a-spot: move refused by SafeRobot: %s\n", report.message.c_str());
      return 1;
    }
    const t2a::robot::WaitResult w = safe.wait(report.id, 6.0);
    const t2a::robot::Observation now = safe.capture();
    std::printf("move %s: %s, hand now %.1f mm from the goal\n", k == 1 ? "back" : "out",
                w == t2a::robot::WaitResult::kDone      ? "done"
                : w == t2a::robot::WaitResult::kTimeout ? "timeout"
                                                        : "stopped",
                1000.0 * (now.ee_in_base.translation() - goal.translation()).norm());
    if (w != t2a::robot::WaitResult::kDone) {
      safe.stop();
      return 1;
    }
  }
  return 0;
}

int capture_once(const Flags& f) {
  const std::string out = !f.out.empty() ? f.out : "t2a-spot-out";
  t2a::spot::SpotRobotOptions options = connection(f);
  t2a::spot::SpotRobot spot(options);
  spot.activate();
  int rc = 0;
  try {
    if (options.capture_pose) go_to_capture_pose(spot, *options.capture_pose);
    const t2a::robot::Observation obs = spot.capture();
    fs::create_directories(out);
    t2a::io::save_png(obs.rgb, (fs::path(out) / "rgb.png").string());
    save_depth_png(obs.depth, (fs::path(out) / "depth.png").string());
    save_depth_pgm(obs.depth, (fs::path(out) / "depth_mm.pgm").string());
    std::printf("image %dx%d from %s + %s, robot time %.3f s\n", obs.rgb.width, obs.rgb.height,
                options.rgb_source.c_str(), options.depth_source.c_str(), obs.timestamp);
    std::printf("intrinsics     fx = %.2f fy = %.2f cx = %.2f cy = %.2f (pixels)\n", obs.intrinsics.fx,
                obs.intrinsics.fy, obs.intrinsics.cx, obs.intrinsics.cy);
    print_pose("camera_to_base", obs.camera_to_base);
    print_pose("ee_in_base", obs.ee_in_base);
    std::printf("gripper        %.2f open (base frame %s)\n", obs.gripper_opening, options.base_frame.c_str());
    std::printf("wrote %s/{rgb.png, depth.png, depth_mm.pgm}\n", out.c_str());
    if (f.move_test) rc = move_test(spot, obs);
  } catch (...) {
    try {
      spot.deactivate();
    } catch (const std::exception& e) {
      std::fprintf(stderr, "t2a-spot: deactivate: %s\n", e.what());
    }
    throw;
  }
  spot.deactivate();
  return rc;
}

void print_episode(const char* what, const t2a::pipeline::PipelineResult& r) {
  std::printf("%-10s %s: %s (%zu plan steps, tracks %.2f s, plan %.2f s, policy %.2f s)\n", what,
              t2a::robot::to_string(r.run.status), r.run.message.c_str(), r.run.plan.size(), r.track_seconds,
              r.plan_seconds, r.policy_seconds);
  if (!r.alignment.message.empty()) std::printf("%-10s %s\n", "alignment", r.alignment.message.c_str());
  if (r.run.capture_steps > 0)
    std::printf("%-10s start image at the capture pose (%d steps there)\n", "camera", r.run.capture_steps);
  if (!r.run.open_loop_why.empty()) std::printf("%-10s %s\n", "open loop", r.run.open_loop_why.c_str());
}

// --policy-weights R: the residual (or actions) policy; null without the flag.
std::unique_ptr<t2a::policy::ResidualPolicy> load_policy(const Flags& f) {
  if (f.policy_weights.empty()) return nullptr;
  return std::make_unique<t2a::policy::ResidualPolicy>(
      t2a::policy::ResidualPolicy::load(f.policy_weights, f.compute.policy_options()));
}

// One pipeline episode on a real robot towards the goal image.
int pipeline_on_robot(Flags& f) {
  if (!f.track.given() || f.tool_reach_option->count() == 0) {
    throw t2a::InvalidArgument(
        "--goal needs --track-weights and --tool-reach (m from the hand frame's origin to where the jaws close, "
        "along its x axis)");
  }
  f.pipeline.finish();  // every flag is checked before the robot is touched
  t2a::pipeline::PipelineConfig pc = f.pipeline.config;
  pc.open_loop_on_arm_camera = !f.policy_on_hand_camera;
  const t2a::io::Image goal = t2a::io::load_image(f.goal, 3);
  t2a::predict::TrackPredictor predictor = t2a::predict::TrackPredictor::load(f.track.weights, f.compute.dit_options());
  const auto policy = load_policy(f);
  if (!f.corrector_base.empty()) {
    pc.executor.corrector_base = t2a::spot::parse_pose_flag("--corrector-base", f.corrector_base);
  }
  t2a::spot::SpotRobot spot(connection(f));
  spot.activate();
  const t2a::robot::Observation first = spot.capture();
  // A box 50 cm wider than the hand's start and its capture pose, 5 cm and 0.3 rad per command.
  const t2a::ToolFrame tool = spot.tool_frame();
  const t2a::robot::Pose capture = spot.capture_pose().value_or(first.ee_in_base);
  t2a::robot::SafeRobot safe(
      spot, limits_about(tool.tool_pose(first.ee_in_base).translation(), tool.tool_pose(capture).translation(), 0.5));
  pc.executor.mode = policy ? policy->mode() : t2a::policy::ControlMode::kOpenLoop;
  const std::string out = !f.out.empty() ? f.out : "t2a-spot-out";
  fs::create_directories(out);
  pc.executor.log_path = out + "/log.jsonl";
  if (pc.change_queries) pc.change_queries->seed = f.seed;
  t2a::predict::PredictOptions predict = f.track.predict_options();
  predict.seed = f.seed;
  const auto r = t2a::pipeline::run_pipeline(safe, goal, predictor, policy.get(), pc, predict);
  spot.deactivate();
  print_episode("episode", r);
  std::printf("wrote %s/log.jsonl\n", out.c_str());
  return r.ok() ? 0 : 3;
}

#ifdef T2A_SPOT_EMULATOR
// Largest distance between the same point of two track sets (pixels); infinity when their shapes differ.
double track_difference(const t2a::Tracks& a, const t2a::Tracks& b) {
  if (a.num_points() != b.num_points() || a.horizon() != b.horizon()) return INFINITY;
  double worst = 0.0;
  for (int p = 0; p < a.num_points(); ++p) {
    for (int t = 0; t < a.horizon(); ++t) {
      worst = std::max(worst, std::hypot(double(a.x(p, t)) - b.x(p, t), double(a.y(p, t)) - b.y(p, t)));
    }
  }
  return worst;
}

// Largest distance between the same step's end-effector positions of two plans (m); infinity for other lengths.
double plan_difference(const std::vector<t2a::policy::PlanStep>& a, const std::vector<t2a::policy::PlanStep>& b) {
  if (a.size() != b.size()) return INFINITY;
  double worst = 0.0;
  for (size_t i = 0; i < a.size(); ++i) {
    worst = std::max(worst, (a[i].ee_in_base.translation() - b[i].ee_in_base.translation()).norm());
  }
  return worst;
}

int emulated(Flags& f) {
  namespace se = t2a::spot_emulator;
  const auto task = t2a::sim::load_task(f.emulated);
  se::EmulatedEpisodeConfig ec;  // the same episode on both paths
  t2a::sim::EpisodeConfig& direct = ec.episode;
  f.pipeline.finish();
  direct.pipeline = f.pipeline.config;
  direct.pipeline.open_loop_on_arm_camera = !f.policy_on_hand_camera;
  const auto predictor = t2a::sim::plan_source(f.track, f.compute, f.oracle_tracks, false, direct, "t2a-spot");
  const auto policy = load_policy(f);
  direct.policy = policy.get();
  direct.pipeline.executor.mode = policy ? policy->mode() : t2a::policy::ControlMode::kOpenLoop;
  direct.seed = f.seed;
  direct.position_jitter = f.jitter;
  direct.out_dir = !f.out.empty() ? f.out : "t2a-spot-out/" + task.name;
  ec.time_scale = f.time_scale;
  ec.hand_camera = !f.fixed_camera;
  if (!f.capture_pose.empty()) ec.capture_pose = t2a::spot::parse_pose_flag("--capture-pose", f.capture_pose);
  std::printf("task       %s (%s): %s\n", task.name.c_str(), task.level.c_str(), task.description.c_str());
  const se::EmulatedEpisodeResult spot = se::run_emulated_episode(task, ec);
  if (!spot.connect_error.empty()) {
    std::fprintf(stderr, "t2a-spot: cannot connect to the emulator: %s\n", spot.connect_error.c_str());
    return 1;
  }
  print_episode("emulated", spot.pipeline);
  t2a::sim::EpisodeConfig direct_only = direct;
  direct_only.out_dir.clear();  // the emulated episode's files stay
  const auto sim = t2a::sim::run_episode(task, direct_only);
  std::printf("%-10s %s: %s (%zu plan steps)\n", "direct", t2a::robot::to_string(sim.run.status),
              sim.run.message.c_str(), sim.run.plan.size());
  std::printf("success    emulated %s (%s), direct %s (%s)\n", spot.success.success ? "yes" : "no",
              t2a::sim::describe(spot.success, task).c_str(), sim.success.success ? "yes" : "no",
              t2a::sim::describe(sim.success, task).c_str());
  if (spot.pipeline.tracks && sim.tracks) {
    std::printf("tracks     largest difference %.3f px\n", track_difference(*spot.pipeline.tracks, *sim.tracks));
  }
  std::printf("plan       largest difference %.4f m\n", plan_difference(se::plan_in_sim(spot), sim.run.plan));
  const se::StepLatency direct_latency = se::direct_latency(task, 20);
  std::printf("latency    capture %.1f ms, pose command %.1f ms (adapter + SDK + emulator, median of %d steps)\n",
              spot.latency.capture_ms, spot.latency.command_ms, spot.latency.steps);
  std::printf("           capture %.1f ms, pose command %.3f ms (simulated robot directly, median of %d)\n",
              direct_latency.capture_ms, direct_latency.command_ms, direct_latency.steps);
  std::printf("emulator   %lld RPCs, %lld images, %lld arm commands, %lld refused, %lld out of the arm's reach%s%s\n",
              static_cast<long long>(spot.emulator.rpcs), static_cast<long long>(spot.emulator.images),
              static_cast<long long>(spot.emulator.arm_commands),
              static_cast<long long>(spot.emulator.refused_commands),
              static_cast<long long>(spot.emulator.unreachable_commands),
              spot.emulator.last_unreachable.empty() ? "" : " (last: ",
              spot.emulator.last_unreachable.empty() ? "" : (spot.emulator.last_unreachable + ")").c_str());
  std::printf("wrote      %s/ (log.jsonl, start.png, goal.png, tracks.json, tracks.png)\n", direct.out_dir.c_str());
  return spot.success.success ? 0 : 3;
}
#endif

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "The Spot adapter: capture from the hand camera, run the pipeline on the robot, or against the Spot "
      "emulator (the robot's address, or --emulated TASK.json).",
      "t2a-spot"};
  Flags f;
  f.add_to(app);
  if (const int rc = t2a::cli::parse(app, argc, argv, renames()); rc >= 0) return rc;
  try {
    if (!f.emulated.empty()) {
#ifdef T2A_SPOT_EMULATOR
      return emulated(f);
#else
      std::fprintf(stderr, "t2a-spot: this build has no emulator (configure with TRACK2ACT_BUILD_SIM=ON)\n");
      return 2;
#endif
    }
    if (f.address.empty()) {
      std::fprintf(stderr, "t2a-spot: give the robot's address, or --emulated TASK.json (see --help)\n");
      return 2;
    }
    return !f.goal.empty() ? pipeline_on_robot(f) : capture_once(f);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "t2a-spot: %s\n", e.what());
    return 1;
  }
}
