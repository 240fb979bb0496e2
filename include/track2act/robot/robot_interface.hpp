// RobotInterface: the only thing a robot adapter implements (simulated robot, Spot, ROS 2).
// Frames: poses are Eigen::Isometry3d in metres; `ee_in_base` maps end-effector-frame points to the
// robot base frame, `camera_to_base` maps camera-frame points (x right, y down, z forward) to the base. Each
// adapter declares its tool frame in its end-effector frame (core/tool_frame.hpp: the tool point, the approach and
// closing axes): the planner, the residual composition and SafeRobot's workspace go through it.
// The library puts SafeRobot (safety.hpp) in front of every adapter; adapters need not re-check limits.
#pragma once

#include <track2act/core/image.hpp>
#include <track2act/core/pose.hpp>
#include <track2act/core/tool_frame.hpp>
#include <track2act/geometry/camera.hpp>

#include <Eigen/Geometry>

#include <cstdint>
#include <optional>
#include <string>

namespace t2a::robot {

using t2a::Pose;  // core/pose.hpp

// Depth in metres, aligned pixel for pixel with the RGB image; 0 or NaN means no reading.
using DepthImage = io::BasicImage<float>;

// A 16-bit depth image (as Spot and most RGB-D drivers send it) to metres: d = raw * scale; 0 stays 0.
inline DepthImage depth_from_u16(const io::Image16& raw, double metres_per_unit) {
  if (!(metres_per_unit > 0.0)) throw InvalidArgument("depth_from_u16: scale must be positive");
  DepthImage depth(raw.width, raw.height, 1);
  for (size_t i = 0; i < raw.pixels.size(); i += static_cast<size_t>(raw.channels)) {
    depth.pixels[i / static_cast<size_t>(raw.channels)] = static_cast<float>(raw.pixels[i] * metres_per_unit);
  }
  return depth;
}

// One synchronised snapshot of the robot and its camera.
struct Observation {
  io::Image rgb;                       // 8-bit RGB
  DepthImage depth;                    // metres, same size as rgb
  geometry::PinholeCamera intrinsics;  // of rgb (and depth)
  Pose camera_to_base = Pose::Identity();
  Pose ee_in_base = Pose::Identity();
  double gripper_opening = 1.0;  // 0 closed .. 1 fully open
  double timestamp = 0.0;        // seconds, the adapter's clock (simulation time in the sim)
};

using CommandId = std::uint64_t;
constexpr CommandId kNoCommand = 0;  // returned for a command that was not sent

enum class WaitResult { kDone, kTimeout, kStopped };

class RobotInterface {
 public:
  virtual ~RobotInterface() = default;

  // Takes control (lease, power, controllers); commands are refused while inactive.
  virtual void activate() = 0;
  virtual void deactivate() = 0;
  virtual bool is_active() const = 0;

  // Where the gripper acts, in the end-effector frame of ee_in_base (fixed for the adapter's lifetime).
  virtual ToolFrame tool_frame() const = 0;
  // Why the end effector cannot take `ee_in_base` (out of the arm's reach, or only beyond a joint's limit), for an
  // adapter that knows its arm's kinematics; nullopt when it can, or when the adapter cannot tell (the default). The
  // pipeline asks it of every plan step before anything moves.
  virtual std::optional<std::string> why_unreachable(const Pose& ee_in_base) const {
    (void)ee_in_base;
    return std::nullopt;
  }
  // For a camera that rides on the arm (a hand camera): the end-effector pose from which it takes the pipeline's
  // images. The executor moves there before it captures o_0 (ExecutorOptions::capture_pose), and the goal image
  // must be taken from the same pose, so that start and goal show the scene from one viewpoint. nullopt: the camera
  // does not move with the arm (the default).
  virtual std::optional<Pose> capture_pose() const { return std::nullopt; }

  virtual Observation capture() = 0;
  // Moves the end effector to `target_in_base`, arriving after `duration_s`; returns at once.
  virtual CommandId send_ee_pose(const Pose& target_in_base, double duration_s) = 0;
  // Blocks until command `id` finished, `timeout_s` passed, or the robot was stopped.
  virtual WaitResult wait(CommandId id, double timeout_s) = 0;
  // Opening fraction: 0 closed .. 1 fully open.
  virtual void set_gripper(double opening) = 0;
  // Stops all motion now (holds the current pose); the robot stays active.
  virtual void stop() = 0;
};

}  // namespace t2a::robot
