// t2a-spot: the Spot adapter end to end on a real robot. Connects, activates (lease, power, stand, arm ready),
// captures once from the hand camera and writes rgb.png, depth.png (8-bit, 0 = no reading, white = farthest)
// and depth_mm.pgm (16-bit millimetres), then prints the intrinsics and poses. With --move-test it also moves the
// hand 3 cm forward (+x of the gravity-aligned body frame) and back through SafeRobot with tight limits.
//   t2a-spot ROBOT_ADDRESS [--out DIR] [--move-test] [--own-estop] [--take-lease]
// Credentials come from BOSDYN_CLIENT_USERNAME and BOSDYN_CLIENT_PASSWORD.
#include "spot_robot.hpp"

#include <track2act/robot/safety.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

namespace fs = std::filesystem;

namespace {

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

}  // namespace

int main(int argc, char** argv) {
  std::string address, out = "t2a-spot-out";
  bool move = false, own_estop = false, take_lease = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--out" && i + 1 < argc)
      out = argv[++i];
    else if (a == "--move-test")
      move = true;
    else if (a == "--own-estop")
      own_estop = true;
    else if (a == "--take-lease")
      take_lease = true;
    else if (!a.empty() && a[0] != '-' && address.empty())
      address = a;
    else {
      address.clear();
      break;
    }
  }
  if (address.empty()) {
    std::fprintf(stderr,
                 "usage: t2a-spot ROBOT_ADDRESS [--out DIR] [--move-test] [--own-estop] [--take-lease]\n"
                 "       (credentials from BOSDYN_CLIENT_USERNAME / BOSDYN_CLIENT_PASSWORD)\n");
    return 2;
  }
  try {
    t2a::spot::SpotRobotOptions options = t2a::spot::SpotRobotOptions::from_env(address);
    options.own_estop = own_estop;
    options.take_lease = take_lease;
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
      if (move) rc = move_test(spot, obs);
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
  } catch (const std::exception& e) {
    std::fprintf(stderr, "t2a-spot: %s\n", e.what());
    return 1;
  }
}
