// t2a-spot: the Spot adapter (spot_robot.hpp) over the Spot C++ SDK.
//   t2a-spot ROBOT [--out DIR] [--move-test] [CONNECTION]
//       connects, activates (lease, power, stand, arm ready), captures once from the hand camera and writes rgb.png,
//       depth.png (8-bit, 0 = no reading) and depth_mm.pgm (16-bit millimetres), prints the intrinsics and poses;
//       --move-test also moves the hand 3 cm forward (+x of flat_body) and back through SafeRobot.
//   t2a-spot ROBOT --goal GOAL.png --track-weights M [--policy-weights R] --grasp-backoff M [PIPELINE] [CONNECTION]
//       the whole pipeline on the robot: one episode towards the goal image (taken by the same camera).
//   t2a-spot --emulated TASK.json (--track-weights M | --oracle-tracks) [--policy-weights R] [PIPELINE]
//            [--seed S] [--time-scale X]
//       the same episode through the adapter and the SDK against the Spot emulator (a gRPC server backed by the
//       simulated robot), then directly on the simulated robot, and compares tracks, plans, success and latency.
// CONNECTION: [--port P] [--root-cert CA.pem] [--own-estop] [--take-lease]; credentials from BOSDYN_CLIENT_USERNAME
// and BOSDYN_CLIENT_PASSWORD. PIPELINE: [--sampler ddpm|ddim|dpmpp] [--sampling-steps N] [--steps N] [--threads T]
// [--planar-motion] [--refine-endpoints | --refine-groups | --refine-changes] [--align-goal] [--max-residual-cm
// X|X,Y,Z]
// [--out DIR]: the main job's planner is --planar-motion --refine-changes --align-goal, its trust region
// --max-residual-cm 0.2,0.2,0.5. --align-goal registers the goal image onto the start's view where the hand camera
// stood elsewhere when the goal was taken (predict/goal_alignment.hpp).
#include "spot_robot.hpp"

#include <t2a_flags.hpp>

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
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>

namespace fs = std::filesystem;

namespace {

const char* kUsage =
    "usage: t2a-spot ROBOT [--out DIR] [--move-test] [CONNECTION]\n"
    "       t2a-spot ROBOT --goal GOAL.png --track-weights M [--policy-weights R] --grasp-backoff M [PIPELINE]\n"
    "                [CONNECTION]\n"
    "       t2a-spot --emulated TASK.json (--track-weights M | --oracle-tracks) [--policy-weights R] [PIPELINE]\n"
    "                [--seed S] [--time-scale X]\n"
    "CONNECTION: [--port P] [--root-cert CA.pem] [--own-estop] [--take-lease] (credentials from\n"
    "            BOSDYN_CLIENT_USERNAME / BOSDYN_CLIENT_PASSWORD)\n"
    "PIPELINE:   [--sampler ddpm|ddim|dpmpp] [--sampling-steps N] [--steps N] [--threads T] [--out DIR]\n"
    "            [--planar-motion] [--refine-endpoints | --refine-groups | --refine-changes] [--align-goal]\n"
    "            [--max-residual-cm X|X,Y,Z] (the main job: --planar-motion --refine-changes --align-goal\n"
    "            --max-residual-cm 0.2,0.2,0.5)\n";

using Args = std::map<std::string, std::string>;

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

long int_flag(const Args& a, const std::string& flag, long fallback, long lo, long hi) {
  const auto it = a.find(flag);
  if (it == a.end()) return fallback;
  char* end = nullptr;
  const long x = std::strtol(it->second.c_str(), &end, 10);
  if (it->second.empty() || *end != '\0' || x < lo || x > hi) {
    throw t2a::InvalidArgument(flag + " must be an integer in " + std::to_string(lo) + ".." + std::to_string(hi) +
                               ", got '" + it->second + "'");
  }
  return x;
}

double double_flag(const Args& a, const std::string& flag, double fallback, double lo, double hi) {
  const auto it = a.find(flag);
  if (it == a.end()) return fallback;
  char* end = nullptr;
  const double x = std::strtod(it->second.c_str(), &end);
  if (it->second.empty() || *end != '\0' || !(x >= lo && x <= hi)) {
    throw t2a::InvalidArgument(flag + " must be a number in " + std::to_string(lo) + ".." + std::to_string(hi) +
                               ", got '" + it->second + "'");
  }
  return x;
}

std::string read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw t2a::IoError(path + ": cannot open");
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

t2a::spot::SpotRobotOptions connection(const std::string& address, const Args& a) {
  t2a::spot::SpotRobotOptions options = t2a::spot::SpotRobotOptions::from_env(address);
  options.own_estop = a.count("--own-estop") > 0;
  options.take_lease = a.count("--take-lease") > 0;
  options.port = static_cast<int>(int_flag(a, "--port", 0, 0, 65535));
  if (a.count("--root-cert")) options.root_certificate_pem = read_file(a.at("--root-cert"));
  return options;
}

// +3 cm along x of the base frame and back, each in 2 s, through SafeRobot: a 10 cm box around the hand,
// 4 cm and 0.1 rad per command, rejection (not clamping) of anything beyond.
int move_test(t2a::spot::SpotRobot& spot, const t2a::robot::Observation& first) {
  t2a::robot::SafetyLimits limits;
  const Eigen::Vector3d hand = first.ee_in_base.translation();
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

int capture_once(const std::string& address, const Args& a) {
  const std::string out = a.count("--out") ? a.at("--out") : "t2a-spot-out";
  t2a::spot::SpotRobotOptions options = connection(address, a);
  t2a::spot::SpotRobot spot(options);
  spot.activate();
  int rc = 0;
  try {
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
    if (a.count("--move-test")) rc = move_test(spot, obs);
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

t2a::predict::PredictOptions predict_options(const Args& a) {
  t2a::predict::PredictOptions p;
  p.sampler.kind = t2a::diffusion::parse_sampler(a.count("--sampler") ? a.at("--sampler") : "dpmpp");
  p.sampler.steps = static_cast<int>(
      int_flag(a, "--sampling-steps", p.sampler.kind == t2a::diffusion::SamplerKind::kDDPM ? 250 : 10, 1, 1000));
  return p;
}

void print_episode(const char* what, const t2a::pipeline::PipelineResult& r) {
  std::printf("%-10s %s: %s (%zu plan steps, tracks %.2f s, plan %.2f s, policy %.2f s)\n", what,
              t2a::robot::to_string(r.run.status), r.run.message.c_str(), r.run.plan.size(), r.track_seconds,
              r.plan_seconds, r.policy_seconds);
  if (!r.alignment.message.empty()) std::printf("%-10s %s\n", "alignment", r.alignment.message.c_str());
}

// --policy-weights R: the residual (or actions) policy; null without the flag.
std::unique_ptr<t2a::policy::ResidualPolicy> load_policy(const Args& a, int threads) {
  if (!a.count("--policy-weights")) return nullptr;
  t2a::policy::ResidualPolicyOptions po;
  po.num_threads = threads;
  return std::make_unique<t2a::policy::ResidualPolicy>(t2a::policy::ResidualPolicy::load(a.at("--policy-weights"), po));
}

// --planar-motion, --refine-endpoints | --refine-groups | --refine-changes, --align-goal and --max-residual-cm
// X|X,Y,Z: the planner's, the refinement's, the goal alignment's and the trust region's settings, as t2a-run's
// (examples/common/t2a_flags.hpp).
void pipeline_flags(const Args& a, t2a::pipeline::PipelineConfig& pc) {
  pc.planner.planar_motion = a.count("--planar-motion") > 0;
  pc.refine_endpoints = t2a::flags::refinement(a);
  if (a.count("--align-goal")) pc.align_goal = t2a::predict::GoalAlignmentOptions{};
  if (const auto limits = t2a::flags::residual_limits(a)) pc.executor.residual_limits = *limits;
}

// One pipeline episode on a real robot towards the goal image.
int pipeline_on_robot(const std::string& address, const Args& a) {
  if (!a.count("--track-weights") || !a.count("--grasp-backoff")) {
    throw t2a::InvalidArgument(
        "--goal needs --track-weights and --grasp-backoff (m from the hand frame's origin "
        "to the gripper's pinch point along its z axis)");
  }
  t2a::pipeline::PipelineConfig pc;  // every flag is checked before the robot is touched
  pipeline_flags(a, pc);
  pc.planner.plan.grasp_backoff = double_flag(a, "--grasp-backoff", 0.0, 0.0, 0.5);
  pc.executor.max_steps = static_cast<int>(int_flag(a, "--steps", 50, 1, 10000));
  const t2a::io::Image goal = t2a::io::load_image(a.at("--goal"), 3);
  const int threads = static_cast<int>(int_flag(a, "--threads", 0, 0, 256));
  t2a::nn::DiTOptions dit;
  dit.num_threads = threads;
  t2a::predict::TrackPredictor predictor = t2a::predict::TrackPredictor::load(a.at("--track-weights"), dit);
  const auto policy = load_policy(a, threads);
  t2a::spot::SpotRobot spot(connection(address, a));
  spot.activate();
  const t2a::robot::Observation first = spot.capture();
  // A 50 cm box around the hand's start, 5 cm and 0.3 rad per command, a watchdog on its own thread.
  t2a::robot::SafetyLimits limits;
  const Eigen::Vector3d hand = first.ee_in_base.translation();
  limits.workspace = Eigen::AlignedBox3d(hand - Eigen::Vector3d::Constant(0.5), hand + Eigen::Vector3d::Constant(0.5));
  limits.max_translation_per_command = 0.05;
  limits.max_rotation_per_command = 0.3;
  limits.watchdog_timeout = 1.0;
  limits.watchdog_thread = true;
  t2a::robot::SafeRobot safe(spot, limits);
  pc.executor.mode = policy ? policy->mode() : t2a::policy::ControlMode::kOpenLoop;
  const std::string out = a.count("--out") ? a.at("--out") : "t2a-spot-out";
  fs::create_directories(out);
  pc.executor.log_path = out + "/log.jsonl";
  const auto r = t2a::pipeline::run_pipeline(safe, goal, predictor, policy.get(), pc, predict_options(a));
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

int emulated(const Args& a) {
  namespace se = t2a::spot_emulator;
  Args flags = a;
  const auto task = t2a::sim::load_task(a.at("--emulated"));
  t2a::sim::EpisodeConfig direct;
  const int threads = static_cast<int>(int_flag(a, "--threads", 0, 0, 256));
  if (!flags.count("--sampler")) flags["--sampler"] = "dpmpp";
  const auto predictor = t2a::sim::choose_plan_source(flags, direct, threads, "t2a-spot");
  const auto policy = load_policy(a, threads);
  t2a::sim::residual_limit_flag(flags, direct);
  direct.policy = policy.get();
  direct.mode = policy ? policy->mode() : t2a::policy::ControlMode::kOpenLoop;
  direct.max_steps = static_cast<int>(int_flag(a, "--steps", 50, 1, 10000));
  direct.seed = static_cast<unsigned>(int_flag(a, "--seed", 0, 0, 1L << 31));

  se::EmulatedEpisodeConfig ec;
  ec.plan_source = direct.plan_source;
  ec.predictor = direct.predictor;
  ec.predict_options = direct.predict_options;
  ec.policy = direct.policy;
  ec.mode = direct.mode;
  ec.residual_limits = direct.residual_limits;
  ec.refine_endpoints = direct.refine_endpoints;
  ec.align_goal = direct.align_goal;
  ec.planner = direct.planner;
  ec.max_steps = direct.max_steps;
  ec.seed = direct.seed;
  ec.time_scale = double_flag(a, "--time-scale", 1.0, 0.1, 10.0);
  ec.out_dir = a.count("--out") ? a.at("--out") : "t2a-spot-out/" + task.name;
  std::printf("task       %s (%s): %s\n", task.name.c_str(), task.level.c_str(), task.description.c_str());
  const se::EmulatedEpisodeResult spot = se::run_emulated_episode(task, ec);
  if (!spot.connect_error.empty()) {
    std::fprintf(stderr, "t2a-spot: cannot connect to the emulator: %s\n", spot.connect_error.c_str());
    return 1;
  }
  print_episode("emulated", spot.pipeline);
  const auto sim = t2a::sim::run_episode(task, direct);
  std::printf("%-10s %s: %s (%zu plan steps)\n", "direct", t2a::robot::to_string(sim.run.status),
              sim.run.message.c_str(), sim.run.plan.size());
  std::printf("success    emulated %s, direct %s\n", spot.success.success ? "yes" : "no",
              sim.success.success ? "yes" : "no");
  if (spot.pipeline.tracks && sim.tracks) {
    std::printf("tracks     largest difference %.3f px\n", track_difference(*spot.pipeline.tracks, *sim.tracks));
  }
  std::printf("plan       largest difference %.4f m\n", plan_difference(spot.pipeline.run.plan, sim.run.plan));
  const se::StepLatency direct_latency = se::direct_latency(task, 20);
  std::printf("latency    capture %.1f ms, pose command %.1f ms (adapter + SDK + emulator, median of %d steps)\n",
              spot.latency.capture_ms, spot.latency.command_ms, spot.latency.steps);
  std::printf("           capture %.1f ms, pose command %.3f ms (simulated robot directly, median of %d)\n",
              direct_latency.capture_ms, direct_latency.command_ms, direct_latency.steps);
  std::printf("emulator   %lld RPCs, %lld images, %lld arm commands, %lld refused\n",
              static_cast<long long>(spot.emulator.rpcs), static_cast<long long>(spot.emulator.images),
              static_cast<long long>(spot.emulator.arm_commands),
              static_cast<long long>(spot.emulator.refused_commands));
  std::printf("wrote      %s/ (log.jsonl, start.png, goal.png, tracks.json, tracks.png)\n", ec.out_dir.c_str());
  return spot.success.success ? 0 : 3;
}
#endif

}  // namespace

int main(int argc, char** argv) {
  Args a;
  std::string address;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    if (k == "--move-test" || k == "--own-estop" || k == "--take-lease" || k == "--oracle-tracks" ||
        k == "--planar-motion" || k.rfind("--refine-", 0) == 0 || k == "--align-goal") {
      a[k] = "1";
    } else if (k.rfind("--", 0) == 0 && i + 1 < argc) {
      a[k] = argv[++i];
    } else if (k.rfind("--", 0) != 0 && address.empty()) {
      address = k;
    } else {
      std::fprintf(stderr, "t2a-spot: unexpected argument '%s'\n%s", k.c_str(), kUsage);
      return 2;
    }
  }
  static const char* known[] = {
      "--out",           "--move-test",      "--own-estop",       "--take-lease",     "--port",
      "--root-cert",     "--goal",           "--track-weights",   "--policy-weights", "--grasp-backoff",
      "--sampler",       "--sampling-steps", "--steps",           "--threads",        "--emulated",
      "--oracle-tracks", "--seed",           "--time-scale",      "--planar-motion",  "--refine-endpoints",
      "--refine-groups", "--refine-changes", "--max-residual-cm", "--align-goal"};
  for (const auto& [k, v] : a) {
    if (std::none_of(std::begin(known), std::end(known), [&](const char* n) { return k == n; })) {
      std::fprintf(stderr, "t2a-spot: unknown option '%s'\n%s", k.c_str(), kUsage);
      return 2;
    }
  }
  try {
    if (a.count("--emulated")) {
#ifdef T2A_SPOT_EMULATOR
      return emulated(a);
#else
      std::fprintf(stderr, "t2a-spot: this build has no emulator (configure with TRACK2ACT_BUILD_SIM=ON)\n");
      return 2;
#endif
    }
    if (address.empty()) {
      std::fprintf(stderr, "%s", kUsage);
      return 2;
    }
    return a.count("--goal") ? pipeline_on_robot(address, a) : capture_once(address, a);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "t2a-spot: %s\n", e.what());
    return 1;
  }
}
