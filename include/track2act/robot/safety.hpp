// SafeRobot: the safety layer the library puts in front of every RobotInterface adapter.
// It rejects non-finite commands and commands while inactive, keeps the robot's tool point (its tool frame's
// origin, RobotInterface::tool_frame()) inside a workspace box (base frame), limits translation and rotation per
// command relative to the last measured end-effector pose, and stops the robot when no new command arrives within a
// watchdog timeout.
// A violated limit clamps or rejects as configured and is always reported, never passed on silently.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/robot/robot_interface.hpp>

#include <Eigen/Geometry>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

namespace t2a::robot {

enum class LimitEvent {
  kInactive,         // command while the robot is not active: rejected
  kNoObservation,    // command before any capture(): no reference pose, rejected
  kNonFinite,        // NaN or Inf in the target, duration or gripper value: rejected
  kBadDuration,      // duration <= 0: rejected
  kWorkspace,        // the target's tool point outside the workspace box
  kTranslationStep,  // farther than max_translation_per_command from the measured pose
  kRotationStep,     // turned more than max_rotation_per_command from the measured pose
  kGripperRange,     // opening outside 0..1
  kWatchdog,         // no command within watchdog_timeout while moving: robot stopped
};

inline const char* to_string(LimitEvent e) {
  switch (e) {
    case LimitEvent::kInactive: return "inactive";
    case LimitEvent::kNoObservation: return "no_observation";
    case LimitEvent::kNonFinite: return "non_finite";
    case LimitEvent::kBadDuration: return "bad_duration";
    case LimitEvent::kWorkspace: return "workspace";
    case LimitEvent::kTranslationStep: return "translation_step";
    case LimitEvent::kRotationStep: return "rotation_step";
    case LimitEvent::kGripperRange: return "gripper_range";
    case LimitEvent::kWatchdog: return "watchdog";
  }
  return "?";
}

struct SafetyLimits {
  enum class Action { kClamp, kReject };

  // Where the tool point may go (base frame, m): the fingers, not the wrist, are what meets the table.
  Eigen::AlignedBox3d workspace{Eigen::Vector3d(-1.0, -1.0, -0.5), Eigen::Vector3d(1.0, 1.0, 1.5)};
  double max_translation_per_command = 0.05;  // m (0.25 m/s at 5 Hz)
  double max_rotation_per_command = 0.3;      // rad
  double watchdog_timeout = 1.0;              // s without a new command while moving; <= 0 disables
  bool watchdog_thread = false;               // also watch from a background thread (wall clock)
  Action action = Action::kClamp;             // for workspace, step and gripper-range violations

  void validate() const {
    if (workspace.isEmpty() || !workspace.min().allFinite() || !workspace.max().allFinite()) {
      throw InvalidArgument("SafetyLimits: the workspace box must be finite and non-empty");
    }
    if (!(max_translation_per_command > 0.0) || !(max_rotation_per_command > 0.0) ||
        !std::isfinite(max_translation_per_command) || !std::isfinite(max_rotation_per_command)) {
      throw InvalidArgument("SafetyLimits: per-command translation and rotation limits must be positive and finite");
    }
    if (!std::isfinite(watchdog_timeout)) throw InvalidArgument("SafetyLimits: watchdog_timeout must be finite");
  }
};

// What happened to one command.
struct CommandReport {
  CommandId id = kNoCommand;
  bool sent = false;
  Pose requested = Pose::Identity();
  Pose sent_pose = Pose::Identity();  // after clamping (equal to requested when nothing tripped)
  double requested_gripper = 0.0;
  double sent_gripper = 0.0;
  std::vector<LimitEvent> events;
  std::string message;  // names every limit that tripped; empty when none did

  bool tripped(LimitEvent e) const { return std::find(events.begin(), events.end(), e) != events.end(); }
};

struct LimitRecord {
  double time = 0.0;
  LimitEvent event = LimitEvent::kInactive;
  std::string message;
};

class SafeRobot final : public RobotInterface {
 public:
  using Clock = std::function<double()>;  // seconds

  static double wall_clock() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
  }

  // `robot` must outlive this object. `clock` drives the watchdog (pass the simulation's clock in a sim). Throws
  // InvalidArgument for invalid limits or an invalid tool frame of the robot.
  SafeRobot(RobotInterface& robot, SafetyLimits limits, Clock clock = &SafeRobot::wall_clock)
      : robot_(robot), limits_(std::move(limits)), clock_(std::move(clock)), tool_(robot.tool_frame()) {
    limits_.validate();
    tool_.validate();
    last_command_time_ = clock_();
    if (limits_.watchdog_thread && limits_.watchdog_timeout > 0.0) {
      watcher_ = std::thread([this] { watch(); });
    }
  }
  ~SafeRobot() override {
    {
      std::lock_guard<std::mutex> lock(quit_mutex_);
      quit_ = true;
    }
    quit_cv_.notify_all();
    if (watcher_.joinable()) watcher_.join();
  }
  SafeRobot(const SafeRobot&) = delete;
  SafeRobot& operator=(const SafeRobot&) = delete;

  const SafetyLimits& limits() const { return limits_; }

  // Every limit event so far, in order.
  std::vector<LimitRecord> limit_log() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return log_;
  }

  // Checks, clamps or rejects, then forwards the command. Never throws for a violated limit.
  CommandReport command_ee_pose(const Pose& target, double duration_s) {
    std::lock_guard<std::mutex> lock(mutex_);
    CommandReport report;
    report.requested = target;
    report.sent_pose = target;
    if (!robot_.is_active()) return reject(report, LimitEvent::kInactive, "robot is not active");
    if (!target.matrix().allFinite() || !std::isfinite(duration_s)) {
      return reject(report, LimitEvent::kNonFinite, "target pose or duration is not finite");
    }
    if (duration_s <= 0.0) return reject(report, LimitEvent::kBadDuration, "duration must be positive");
    if (!measured_) return reject(report, LimitEvent::kNoObservation, "no capture() yet: no reference pose");

    Pose pose = orthonormalized(target);
    clamp_to_workspace(pose, report);
    clamp_step(pose, *measured_, report);
    clamp_to_workspace(pose, report);  // the measured pose itself may lie outside the box
    if (!report.events.empty() && limits_.action == SafetyLimits::Action::kReject) {
      report.message += "; rejected";
      return report;
    }
    report.sent_pose = pose;
    report.id = robot_.send_ee_pose(pose, duration_s);
    report.sent = report.id != kNoCommand;
    last_command_time_ = clock_();
    moving_ = true;
    return report;
  }

  CommandReport command_gripper(double opening) {
    std::lock_guard<std::mutex> lock(mutex_);
    CommandReport report;
    report.requested_gripper = opening;
    if (!robot_.is_active()) return reject(report, LimitEvent::kInactive, "robot is not active");
    if (!std::isfinite(opening)) return reject(report, LimitEvent::kNonFinite, "gripper opening is not finite");
    double sent = opening;
    if (opening < 0.0 || opening > 1.0) {
      sent = std::clamp(opening, 0.0, 1.0);
      note(report, LimitEvent::kGripperRange, "gripper opening " + std::to_string(opening) + " outside 0..1");
      if (limits_.action == SafetyLimits::Action::kReject) {
        report.message += "; rejected";
        return report;
      }
    }
    robot_.set_gripper(sent);
    report.sent_gripper = sent;
    report.sent = true;
    return report;
  }

  // Stops the robot when no command came within the timeout while it was moving. Returns true then.
  bool check_watchdog() {
    std::lock_guard<std::mutex> lock(mutex_);
    return check_watchdog_locked();
  }

  // ---- RobotInterface ----
  void activate() override {
    std::lock_guard<std::mutex> lock(mutex_);
    robot_.activate();
    last_command_time_ = clock_();
  }
  void deactivate() override {
    std::lock_guard<std::mutex> lock(mutex_);
    moving_ = false;
    robot_.deactivate();
  }
  bool is_active() const override {
    std::lock_guard<std::mutex> lock(mutex_);
    return robot_.is_active();
  }
  ToolFrame tool_frame() const override { return tool_; }
  std::optional<std::string> why_unreachable(const Pose& ee_in_base) const override {
    return robot_.why_unreachable(ee_in_base);
  }
  std::optional<Pose> capture_pose() const override { return robot_.capture_pose(); }
  Observation capture() override {
    std::lock_guard<std::mutex> lock(mutex_);
    check_watchdog_locked();
    Observation obs = robot_.capture();
    if (obs.ee_in_base.matrix().allFinite()) measured_ = obs.ee_in_base;
    return obs;
  }
  CommandId send_ee_pose(const Pose& target_in_base, double duration_s) override {
    return command_ee_pose(target_in_base, duration_s).id;
  }
  WaitResult wait(CommandId id, double timeout_s) override {
    std::lock_guard<std::mutex> lock(mutex_);
    return robot_.wait(id, timeout_s);
  }
  void set_gripper(double opening) override { command_gripper(opening); }
  void stop() override {
    std::lock_guard<std::mutex> lock(mutex_);
    moving_ = false;
    robot_.stop();
  }

 private:
  static Pose orthonormalized(const Pose& p) {
    Pose out = Pose::Identity();
    out.linear() = Eigen::Quaterniond(p.linear()).normalized().toRotationMatrix();
    out.translation() = p.translation();
    return out;
  }

  void note(CommandReport& report, LimitEvent e, const std::string& what) {
    report.events.push_back(e);
    report.message += (report.message.empty() ? "" : "; ") + std::string(to_string(e)) + ": " + what;
    log_.push_back({clock_(), e, what});
  }

  CommandReport& reject(CommandReport& report, LimitEvent e, const std::string& what) {
    note(report, e, what + "; rejected");
    return report;
  }

  // Shifts `pose` (without turning it) until its tool point lies in the workspace box.
  void clamp_to_workspace(Pose& pose, CommandReport& report) {
    const Eigen::Vector3d t = pose * tool_.point();
    if (limits_.workspace.contains(t)) return;
    const Eigen::Vector3d clamped = t.cwiseMax(limits_.workspace.min()).cwiseMin(limits_.workspace.max());
    if (!report.tripped(LimitEvent::kWorkspace)) {
      note(report, LimitEvent::kWorkspace,
           "tool point (" + std::to_string(t.x()) + ", " + std::to_string(t.y()) + ", " + std::to_string(t.z()) +
               ") m outside the workspace box");
    }
    pose.translation() += clamped - t;
  }

  // Moves `pose` toward `reference` so that neither the translation nor the rotation step exceeds its limit.
  void clamp_step(Pose& pose, const Pose& reference, CommandReport& report) {
    const Eigen::Vector3d dt = pose.translation() - reference.translation();
    const Eigen::Quaterniond q0(reference.linear()), q1(pose.linear());
    const double distance = dt.norm();
    const double angle = q0.angularDistance(q1);
    double s = 1.0;
    if (distance > limits_.max_translation_per_command) {
      s = std::min(s, limits_.max_translation_per_command / distance);
      note(report, LimitEvent::kTranslationStep,
           "step of " + std::to_string(distance) + " m exceeds " + std::to_string(limits_.max_translation_per_command));
    }
    if (angle > limits_.max_rotation_per_command) {
      s = std::min(s, limits_.max_rotation_per_command / angle);
      note(report, LimitEvent::kRotationStep,
           "turn of " + std::to_string(angle) + " rad exceeds " + std::to_string(limits_.max_rotation_per_command));
    }
    if (s < 1.0) {
      pose.translation() = reference.translation() + s * dt;
      pose.linear() = q0.slerp(s, q1).normalized().toRotationMatrix();
    }
  }

  bool check_watchdog_locked() {
    if (!moving_ || limits_.watchdog_timeout <= 0.0) return false;
    const double idle = clock_() - last_command_time_;
    if (idle <= limits_.watchdog_timeout) return false;
    robot_.stop();
    moving_ = false;
    log_.push_back({clock_(), LimitEvent::kWatchdog,
                    "no command for " + std::to_string(idle) + " s (timeout " +
                        std::to_string(limits_.watchdog_timeout) + " s): stopped"});
    return true;
  }

  void watch() {
    std::unique_lock<std::mutex> lock(quit_mutex_);
    const auto period = std::chrono::duration<double>(limits_.watchdog_timeout / 4.0);
    while (!quit_cv_.wait_for(lock, period, [this] { return quit_; })) check_watchdog();
  }

  RobotInterface& robot_;
  SafetyLimits limits_;
  Clock clock_;
  ToolFrame tool_;
  mutable std::mutex mutex_;
  std::optional<Pose> measured_;
  double last_command_time_ = 0.0;
  bool moving_ = false;
  std::vector<LimitRecord> log_;

  std::mutex quit_mutex_;
  std::condition_variable quit_cv_;
  bool quit_ = false;
  std::thread watcher_;
};

}  // namespace t2a::robot
