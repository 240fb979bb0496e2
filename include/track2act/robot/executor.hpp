// The closed-loop executor (docs/design.md §1, §4, §6): runs one episode through SafeRobot.
//   step 0:     capture o_0, plan ā = planner(o_0) (track prediction, rigid transforms, open-loop plan).
//   step t < N: capture o_t (o_0 again at t = 0: the robot is idle while planning), call the corrector once on
//               o_t and the plan window ā_{t..t+h-1}, execute only its first output (receding horizon):
//                 residual: â_t = ā_t ⊕ Δa_t;  actions: â_t = Δa_t read as an absolute pose;
//                 open loop: â_t = ā_t (no corrector call),
//               (in residual mode a translation longer than residual_limits' for the step's phase is first
//               shortened to it; where the corrector names a tool frame, window and composition are in the
//               end-effector frame of that gripper, and in the corrector's base frame where one is set),
//               then command_ee_pose(â_t, 1 / rate), command_gripper, and wait for the pose command to finish.
// With a capture pose (a camera on the arm), o_0's image is taken there: the end effector goes there in straight
// steps within SafeRobot's per-command limits and comes back before planning.
// The plan is held at its last step past its end and cut at N = max_steps (plus the steps a planner adds for the
// robot: EpisodePlan::extra_steps). Poses are in the robot base frame.
// The corrector is either given to run() or made by the planner together with the plan (EpisodePlanner), for a
// corrector that needs what planning found (the residual policy needs the predicted tracks).
// Robot, planner and corrector failures end the episode with a status and a stopped robot; they are not thrown.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/pose.hpp>
#include <track2act/core/tool_frame.hpp>
#include <track2act/policy/open_loop_plan.hpp>
#include <track2act/policy/residual.hpp>
#include <track2act/robot/robot_interface.hpp>
#include <track2act/robot/safety.hpp>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <exception>
#include <fstream>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace t2a::robot {

// Produces h actions at control step t: residuals (ControlMode::kResidual) or absolute actions (kActions).
class Corrector {
 public:
  virtual ~Corrector() = default;
  virtual int horizon() const = 0;  // h
  // `window` = plan_window(plan, step, h); must return exactly h finite actions.
  virtual std::vector<policy::ActionDelta> predict(const Observation& now, int step,
                                                   const std::vector<policy::PlanStep>& window) = 0;
  // The tool frame of the gripper whose end-effector poses the corrector reads and returns (a policy's training
  // gripper). Set: the executor gives it the window as that gripper's poses for the same tool poses, and composes
  // its residual there (end_effector_offset), so that a policy trained on one gripper drives another robot's as it
  // learnt. Empty: the robot's own end-effector poses.
  virtual std::optional<ToolFrame> tool_frame() const { return std::nullopt; }
  // Whether its images were, in training, from a camera that rides on the arm (and so moves every step). A
  // corrector trained on a fixed camera would see viewpoints it never saw through a hand camera: run_pipeline runs
  // such an episode open loop (PipelineConfig::open_loop_on_arm_camera).
  virtual bool trained_on_arm_camera() const { return false; }
};

// First-step planning (track prediction, rigid transforms, open-loop plan), a function of the first observation.
using Planner = std::function<std::vector<policy::PlanStep>(const Observation& first)>;

// What an EpisodePlanner makes of the first observation: the plan and, for the residual and actions modes, the
// corrector that will follow it.
struct EpisodePlan {
  std::vector<policy::PlanStep> steps;
  std::unique_ptr<Corrector> corrector;  // may be null in open loop
  // Steps at the start of `steps` that the planner added for the robot (the roll that makes a plan reachable) and
  // that do not count against ExecutorOptions::max_steps: the episode runs max_steps + extra_steps steps.
  int extra_steps = 0;
  // Those steps run open loop; after them the corrector sees the plan's end-effector poses times this (and its step
  // index counts from there): run_pipeline's half turn about the tool's approach axis, so that a policy sees the plan
  // as it was planned and its residual is composed there.
  Pose corrector_turn = Pose::Identity();
  // Not empty: why this episode runs open loop although the mode is residual or actions (run_pipeline's: the
  // corrector was trained on a fixed camera and this robot's camera rides on the arm). No corrector is needed then.
  std::string open_loop_why{};
};
using EpisodePlanner = std::function<EpisodePlan(const Observation& first)>;

struct ExecutorOptions {
  double control_rate_hz = 5.0;  // one command per period; command duration = 1 / rate
  int max_steps = 50;            // control steps (the paper's horizon 50); the plan is padded with its last step / cut
  policy::ControlMode mode = policy::ControlMode::kOpenLoop;  // residual and actions need a corrector
  std::string log_path;  // JSON lines, one per step; empty: no file (records are always returned)
  std::function<void(int step, const Observation&)> on_frame;  // optional: called with every captured observation
  bool stop_on_rejected_command = true;    // false: a rejected step is logged, nothing is sent, the episode goes on
  policy::ResidualLimits residual_limits;  // residual mode: the trust region around the plan (default: none)
  // Where the corrector's base frame lies in the robot's base frame (a rigid transform). A policy reads the plan's
  // poses as absolute positions in the base frame it was trained in (the simulator's: x towards the table, its
  // top at z = 0); a robot whose base frame is elsewhere (Spot's flat_body, at its body) sets where that frame lies,
  // and the executor gives the corrector the window in it and composes its residual there. Identity: the same frame.
  Pose corrector_base = Pose::Identity();
  // Set (a camera that rides on the arm, RobotInterface::capture_pose): o_0's image is taken with the end effector
  // at this pose (base frame). It goes there, and back to where it was before the plan starts, in straight steps of
  // at most 0.9 of SafeRobot's translation and rotation per command, one per control period, each step asked of
  // why_unreachable before the first is sent (move_in_steps). The goal image must be taken from the same pose.
  std::optional<Pose> capture_pose;

  void validate() const {
    if (!(control_rate_hz > 0.0) || !std::isfinite(control_rate_hz)) {
      throw InvalidArgument("ExecutorOptions: control_rate_hz must be positive and finite (got " +
                            std::to_string(control_rate_hz) + ")");
    }
    if (max_steps <= 0) {
      throw InvalidArgument("ExecutorOptions: max_steps must be positive (got " + std::to_string(max_steps) + ")");
    }
    residual_limits.validate();
    if (!t2a::is_rigid(corrector_base)) {
      throw InvalidArgument("ExecutorOptions: corrector_base must be a finite rigid transform");
    }
    if (capture_pose && !t2a::is_rigid(*capture_pose)) {
      throw InvalidArgument("ExecutorOptions: capture_pose must be a finite rigid transform");
    }
    if (mode != policy::ControlMode::kOpenLoop && mode != policy::ControlMode::kResidual &&
        mode != policy::ControlMode::kActions) {
      throw InvalidArgument("ExecutorOptions: mode is not a ControlMode value");
    }
  }
};

// What happened at one control step.
struct StepRecord {
  int step = 0;
  double time = 0.0;  // timestamp of the step's observation (the adapter's clock)
  policy::ControlMode mode = policy::ControlMode::kResidual;
  policy::PlanPhase phase = policy::PlanPhase::kMove;  // of the planned step
  Pose planned_pose = Pose::Identity();                // ā_t
  double planned_gripper = 1.0;
  policy::ActionDelta residual;   // the corrector's first output (an absolute action in kActions; zero in open loop)
  bool residual_limited = false;  // its translation was shortened to residual_limits' before composing
  Pose commanded_pose = Pose::Identity();  // â_t, before the safety layer
  double commanded_gripper = 1.0;
  bool pose_sent = false;             // sent_* hold values only when sent
  Pose sent_pose = Pose::Identity();  // after SafeRobot (clamped, re-orthonormalised)
  bool gripper_sent = false;
  double sent_gripper = 0.0;
  Pose measured_pose = Pose::Identity();  // end effector in the step's observation (before the command)
  double measured_gripper = 1.0;
  std::vector<LimitEvent> events;  // every limit that tripped this step (watchdog included)
  std::string message;             // their messages, and the error that ended the episode here, if any
  std::optional<WaitResult> wait;  // of the pose command; empty when none was sent
};

enum class EpisodeStatus { kCompleted, kSafetyStop, kRobotError, kPlanningFailed, kPolicyError };

inline const char* to_string(EpisodeStatus s) {
  switch (s) {
    case EpisodeStatus::kCompleted: return "completed";
    case EpisodeStatus::kSafetyStop: return "safety_stop";
    case EpisodeStatus::kRobotError: return "robot_error";
    case EpisodeStatus::kPlanningFailed: return "planning_failed";
    case EpisodeStatus::kPolicyError: return "policy_error";
  }
  return "?";
}

struct EpisodeResult {
  EpisodeStatus status = EpisodeStatus::kCompleted;
  std::string message;  // why it ended (names the step and the limit or error)
  std::vector<policy::PlanStep> plan;
  std::vector<StepRecord> steps;  // one per step that got as far as computing a command
  int capture_steps = 0;          // commands that took the end effector to ExecutorOptions::capture_pose and back
  std::string open_loop_why;      // EpisodePlan::open_loop_why: why a residual or actions episode ran open loop

  bool ok() const { return status == EpisodeStatus::kCompleted; }
};

namespace detail {

inline const char* wait_result_name(WaitResult w) {
  switch (w) {
    case WaitResult::kDone: return "done";
    case WaitResult::kTimeout: return "timeout";
    case WaitResult::kStopped: return "stopped";
  }
  return "?";
}

inline nlohmann::json vector_json(const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }

// {"p":[x,y,z],"q":[w,x,y,z]}, the quaternion with w >= 0 so that equal rotations log equally.
inline nlohmann::json pose_json(const Pose& pose) {
  Eigen::Quaterniond q(pose.linear());
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  nlohmann::json j;
  j["p"] = vector_json(pose.translation());
  j["q"] = nlohmann::json::array({q.w(), q.x(), q.y(), q.z()});
  return j;
}

inline nlohmann::json pose_gripper_json(const Pose& pose, double gripper) {
  nlohmann::json j;
  j["pose"] = pose_json(pose);
  j["gripper"] = gripper;
  return j;
}

inline void append_message(std::string& to, const std::string& what) {
  if (what.empty()) return;
  to += (to.empty() ? "" : "; ") + what;
}

}  // namespace detail

// One JSON object per step; non-finite numbers come out as null (JSON has no NaN).
inline nlohmann::json to_json(const StepRecord& r) {
  nlohmann::json j;
  j["step"] = r.step;
  j["time"] = r.time;
  j["mode"] = policy::to_string(r.mode);
  j["phase"] = policy::to_string(r.phase);
  j["planned"] = detail::pose_gripper_json(r.planned_pose, r.planned_gripper);
  j["residual"] = {{"translation", detail::vector_json(r.residual.translation)},
                   {"rotation", detail::vector_json(r.residual.rotation)},
                   {"gripper", r.residual.gripper}};
  j["residual_limited"] = r.residual_limited;
  j["commanded"] = detail::pose_gripper_json(r.commanded_pose, r.commanded_gripper);
  j["sent"] = {{"pose", r.pose_sent ? detail::pose_json(r.sent_pose) : nlohmann::json(nullptr)},
               {"gripper", r.gripper_sent ? nlohmann::json(r.sent_gripper) : nlohmann::json(nullptr)}};
  j["measured"] = detail::pose_gripper_json(r.measured_pose, r.measured_gripper);
  j["events"] = nlohmann::json::array();
  for (const LimitEvent e : r.events) j["events"].push_back(to_string(e));
  j["message"] = r.message;
  j["wait"] = r.wait ? nlohmann::json(detail::wait_result_name(*r.wait)) : nlohmann::json(nullptr);
  return j;
}

// nlohmann's conversion hook, so that `nlohmann::json j = result.steps;` works.
inline void to_json(nlohmann::json& j, const StepRecord& r) { j = to_json(r); }

// How move_in_steps ended: kCompleted at the target; kPlanningFailed when a step is out of the arm's reach (nothing
// was sent) or the move needs more than its step limit; kSafetyStop when SafeRobot refused a step or the robot was
// stopped; kRobotError when the robot threw.
struct MoveResult {
  EpisodeStatus status = EpisodeStatus::kCompleted;
  std::string message;  // names the step ("step 3 of 5: ...")
  int steps = 0;        // commands sent
  bool ok() const { return status == EpisodeStatus::kCompleted; }
};

// Moves the end effector from its measured pose to `target` along the straight path (translation shared evenly,
// rotation slerped) in as few steps as keep each within 0.9 of SafeRobot's per-command limits, one per `period`,
// each waited for up to `wait_s`. Every step is asked of why_unreachable before the first is sent, and each is sent
// after a capture (SafeRobot limits a step from the last measured pose). Leaves the robot where it got to.
inline MoveResult move_in_steps(SafeRobot& robot, const Pose& target, double period, double wait_s, int max_steps) {
  MoveResult out;
  const auto end = [&out](EpisodeStatus status, std::string message) {
    out.status = status;
    out.message = std::move(message);
    return out;
  };
  std::string at = "start";
  try {
    const Pose from = robot.capture().ee_in_base;
    const SafetyLimits& limits = robot.limits();
    const double distance = (target.translation() - from.translation()).norm();
    const Eigen::Quaterniond q0(from.linear()), q1(target.linear());
    const double angle = q0.angularDistance(q1);
    const double n_real = std::ceil(std::max(distance / (0.9 * limits.max_translation_per_command),
                                             angle / (0.9 * limits.max_rotation_per_command)));
    if (!(n_real <= max_steps)) {
      return end(EpisodeStatus::kPlanningFailed, std::to_string(distance) + " m and " + std::to_string(angle) +
                                                     " rad away: more than " + std::to_string(max_steps) + " steps");
    }
    const int n = std::max(1, static_cast<int>(n_real));
    std::vector<Pose> path(static_cast<size_t>(n), target);
    for (int k = 1; k < n; ++k) {
      const double s = static_cast<double>(k) / n;
      Pose& p = path[static_cast<size_t>(k - 1)];
      p.linear() = q0.slerp(s, q1).toRotationMatrix();
      p.translation() = (1.0 - s) * from.translation() + s * target.translation();
    }
    const auto step_name = [n](int k) { return "step " + std::to_string(k + 1) + " of " + std::to_string(n); };
    for (int k = 0; k < n; ++k) {
      if (auto why = robot.why_unreachable(path[static_cast<size_t>(k)])) {
        return end(EpisodeStatus::kPlanningFailed, step_name(k) + ": " + *why);
      }
    }
    for (int k = 0; k < n; ++k) {
      at = step_name(k);
      if (k > 0) robot.capture();
      const CommandReport report = robot.command_ee_pose(path[static_cast<size_t>(k)], period);
      if (!report.sent) {
        return end(EpisodeStatus::kSafetyStop,
                   at + ": " + (report.message.empty() ? "the robot refused the pose command" : report.message));
      }
      ++out.steps;
      if (robot.wait(report.id, wait_s) == WaitResult::kStopped) {
        return end(EpisodeStatus::kSafetyStop, at + ": the robot was stopped during the step");
      }
    }
  } catch (const std::exception& e) {
    return end(EpisodeStatus::kRobotError, at + ": " + e.what());
  }
  return out;
}

class Executor {
 public:
  // A pose command may take this many periods before the loop moves on (the next command supersedes it).
  static constexpr double kWaitPeriods = 2.0;
  // The most commands the move to a capture pose may take (at 5 Hz, 40 s).
  static constexpr int kMaxCaptureSteps = 200;

  // `robot` must outlive the executor.
  explicit Executor(SafeRobot& robot, ExecutorOptions options = {}) : robot_(robot), options_(std::move(options)) {
    options_.validate();
  }

  const ExecutorOptions& options() const { return options_; }

  // One episode. `corrector` may be null only in kOpenLoop mode (where it is never called). Throws InvalidArgument
  // for such misuse and IoError when the log cannot be written, before touching the robot where it can; an exception
  // from on_frame or a failed log write mid-episode stops the robot and is rethrown. Everything else is a status.
  // The robot is activated if needed, left active, and stopped at the end of every episode (so that SafeRobot's
  // watchdog does not later report the finished episode as a hung loop).
  EpisodeResult run(const Planner& planner, Corrector* corrector) {
    if (!planner) throw InvalidArgument("Executor::run: the planner is empty");
    if (options_.mode != policy::ControlMode::kOpenLoop) {
      if (corrector == nullptr) {
        throw InvalidArgument(std::string("Executor::run: ") + policy::to_string(options_.mode) +
                              " mode needs a corrector (null given)");
      }
      if (corrector->horizon() <= 0) {
        throw InvalidArgument("Executor::run: the corrector's horizon must be positive (got " +
                              std::to_string(corrector->horizon()) + ")");
      }
    }
    return run_episode(
        [&planner](const Observation& first) {
          return EpisodePlan{planner(first), nullptr};
        },
        corrector);
  }

  // One episode whose corrector the planner makes with the plan (null in open loop is fine). A corrector missing
  // in the residual or actions mode ends the episode as kPlanningFailed, a non-positive horizon as kPolicyError.
  EpisodeResult run(const EpisodePlanner& planner) {
    if (!planner) throw InvalidArgument("Executor::run: the planner is empty");
    return run_episode(planner, nullptr);
  }

 private:
  using End = std::optional<std::pair<EpisodeStatus, std::string>>;

  EpisodeResult run_episode(const EpisodePlanner& planner, Corrector* given) {
    std::ofstream log;
    if (!options_.log_path.empty()) {
      log.open(options_.log_path, std::ios::out | std::ios::trunc);
      if (!log) throw IoError(options_.log_path + ": cannot open the episode log for writing");
    }
    EpisodeResult result;
    try {
      episode(planner, given, log, result);
    } catch (...) {
      // Only the caller's on_frame and the log writer get here: robot, planner and corrector failures are statuses.
      halt();
      throw;
    }
    return result;
  }

  void episode(const EpisodePlanner& planner, Corrector* given, std::ofstream& log, EpisodeResult& result) {
    const double period = 1.0 / options_.control_rate_hz;
    Observation obs;
    if (!guard(result, "activate", [&] {
          if (!robot_.is_active()) robot_.activate();
        })) {
      return;
    }
    if (options_.capture_pose) {
      if (!capture_at(result, *options_.capture_pose, period, obs)) return;
    } else if (!guard(result, "step 0: capture", [&] { obs = robot_.capture(); })) {
      return;
    }
    EpisodePlan plan;
    try {
      plan = planner(obs);
    } catch (const std::exception& e) {
      return fail(result, EpisodeStatus::kPlanningFailed, std::string("planner: ") + e.what());
    }
    result.plan = std::move(plan.steps);
    if (const std::string why = check_plan(result.plan); !why.empty()) {
      return fail(result, EpisodeStatus::kPlanningFailed, why);
    }
    if (plan.extra_steps < 0 || plan.extra_steps > static_cast<int>(result.plan.size())) {
      return fail(result, EpisodeStatus::kPlanningFailed,
                  "planner: " + std::to_string(plan.extra_steps) + " extra steps for a plan of " +
                      std::to_string(result.plan.size()));
    }
    const int steps = options_.max_steps + plan.extra_steps;
    const Pose turn = plan.corrector_turn;
    if (!t2a::is_rigid(turn)) {
      return fail(result, EpisodeStatus::kPlanningFailed, "planner: corrector_turn is not a rigid transform");
    }
    Corrector* corrector = plan.corrector ? plan.corrector.get() : given;
    result.open_loop_why = plan.open_loop_why;
    const policy::ControlMode mode = plan.open_loop_why.empty() ? options_.mode : policy::ControlMode::kOpenLoop;
    int horizon = 0;
    if (mode != policy::ControlMode::kOpenLoop) {
      if (corrector == nullptr) {
        return fail(result, EpisodeStatus::kPlanningFailed,
                    std::string("planner: made no corrector for the ") + policy::to_string(options_.mode) + " mode");
      }
      horizon = corrector->horizon();
      if (horizon <= 0) {
        return fail(result, EpisodeStatus::kPolicyError,
                    "the corrector's horizon must be positive (got " + std::to_string(horizon) + ")");
      }
    }
    Pose to_corrector = Pose::Identity();  // this robot's end-effector poses -> the corrector's
    if (mode != policy::ControlMode::kOpenLoop && corrector != nullptr) {
      std::optional<ToolFrame> trained;
      try {
        trained = corrector->tool_frame();
        if (trained) trained->validate();
      } catch (const std::exception& e) {
        return fail(result, EpisodeStatus::kPolicyError, std::string("the corrector's tool frame: ") + e.what());
      }
      if (trained &&
          !guard(result, "tool frame", [&] { to_corrector = end_effector_offset(robot_.tool_frame(), *trained); })) {
        return;
      }
    }
    // This robot's base and end effector -> the corrector's (its base frame, the plan as planned, its gripper), and
    // back.
    to_corrector = turn * to_corrector;
    const Pose base_to_corrector = options_.corrector_base.inverse(), from_corrector = to_corrector.inverse();
    const auto for_corrector = [&](policy::PlanStep step) {
      step.ee_in_base = base_to_corrector * step.ee_in_base * to_corrector;
      return step;
    };
    const auto for_robot = [&](policy::PlanStep step) {
      step.ee_in_base = options_.corrector_base * step.ee_in_base * from_corrector;
      return step;
    };
    size_t limit_log_seen = robot_.limit_log().size();

    for (int t = 0; t < steps; ++t) {
      const std::string at = "step " + std::to_string(t) + ": ";
      if (t > 0 && !guard(result, at + "capture", [&] { obs = robot_.capture(); })) return;
      StepRecord rec;
      rec.step = t;
      rec.time = obs.timestamp;
      rec.mode = t < plan.extra_steps ? policy::ControlMode::kOpenLoop : mode;
      rec.measured_pose = obs.ee_in_base;
      rec.measured_gripper = obs.gripper_opening;
      note_watchdog(rec, limit_log_seen);
      if (options_.on_frame) options_.on_frame(t, obs);

      const policy::PlanStep& planned = result.plan[std::min(static_cast<size_t>(t), result.plan.size() - 1)];
      rec.phase = planned.phase;
      rec.planned_pose = planned.ee_in_base;
      rec.planned_gripper = planned.gripper_opening;

      policy::PlanStep commanded = planned;
      if (mode != policy::ControlMode::kOpenLoop && t >= plan.extra_steps) {
        std::vector<policy::ActionDelta> out;
        try {
          std::vector<policy::PlanStep> window = policy::plan_window(result.plan, t, horizon);
          for (policy::PlanStep& step : window) step = for_corrector(step);
          out = corrector->predict(obs, t - plan.extra_steps, window);
        } catch (const std::exception& e) {
          return fail(result, EpisodeStatus::kPolicyError, at + "corrector: " + e.what());
        }
        if (out.size() != static_cast<size_t>(horizon)) {
          return fail(result, EpisodeStatus::kPolicyError,
                      at + "corrector returned " + std::to_string(out.size()) + " actions, expected its horizon " +
                          std::to_string(horizon));
        }
        for (size_t k = 0; k < out.size(); ++k) {
          if (!out[k].all_finite()) {
            return fail(result, EpisodeStatus::kPolicyError,
                        at + "corrector action " + std::to_string(k) + " is not finite; nothing was sent");
          }
        }
        rec.residual = out.front();  // receding horizon: only the first of the h actions is carried out
        if (mode == policy::ControlMode::kResidual) {
          policy::ActionDelta applied = out.front();
          rec.residual_limited =
              policy::limit_translation(applied, options_.residual_limits.translation(planned.phase));
          commanded = for_robot(policy::compose(for_corrector(planned), applied));
        } else {
          commanded = for_robot(policy::absolute_action(out.front(), planned.phase));
        }
      }
      rec.commanded_pose = commanded.ee_in_base;
      rec.commanded_gripper = commanded.gripper_opening;

      End end;
      try {
        end = execute(rec, commanded, period);
      } catch (const std::exception& e) {
        end = std::make_pair(EpisodeStatus::kRobotError, std::string("robot: ") + e.what());
        detail::append_message(rec.message, e.what());
      }
      result.steps.push_back(rec);
      if (log.is_open()) write_line(log, rec);
      if (end) return fail(result, end->first, at + end->second);
    }
    if (!guard(result, "stop at the end", [&] { robot_.stop(); })) return;
    result.status = EpisodeStatus::kCompleted;
    result.message = std::to_string(steps) + " steps";
  }

  // Sends the step's pose and gripper commands and waits for the pose. Returns how the episode ends, if it does.
  End execute(StepRecord& rec, const policy::PlanStep& commanded, double period) {
    const CommandReport pose = robot_.command_ee_pose(commanded.ee_in_base, period);
    take_events(rec, pose);
    if (!pose.sent) {
      if (pose.events.empty()) {
        return std::make_pair(EpisodeStatus::kRobotError, std::string("the robot refused the pose command"));
      }
      if (options_.stop_on_rejected_command) {
        return std::make_pair(EpisodeStatus::kSafetyStop, "pose command rejected: " + pose.message);
      }
      return std::nullopt;  // the gripper stays in step with the arm: it is not moved either
    }
    rec.pose_sent = true;
    rec.sent_pose = pose.sent_pose;
    const CommandReport gripper = robot_.command_gripper(commanded.gripper_opening);
    take_events(rec, gripper);
    if (gripper.sent) {
      rec.gripper_sent = true;
      rec.sent_gripper = gripper.sent_gripper;
    } else if (options_.stop_on_rejected_command) {
      return std::make_pair(EpisodeStatus::kSafetyStop, "gripper command rejected: " + gripper.message);
    }
    rec.wait = robot_.wait(pose.id, kWaitPeriods * period);
    if (*rec.wait == WaitResult::kStopped) {
      // Someone else (an e-stop, the adapter's own checks) stopped the robot: do not move it again.
      detail::append_message(rec.message, "the robot was stopped during the step");
      return std::make_pair(EpisodeStatus::kSafetyStop, std::string("the robot was stopped during the step"));
    }
    return std::nullopt;  // a timeout is logged; the next command supersedes the late one
  }

  // o_0 for a camera on the arm: the hand goes to the capture pose (move_in_steps), the image is taken there, and
  // the hand comes back to where it was, so that the plan starts where it would have without the detour (the grasp
  // keeps the starting orientation, open_loop_plan.hpp). `obs` gets the capture pose's images and camera pose and
  // the end effector and gripper as measured back at the start. The robot is stopped there (holding the pose), so
  // that planning time does not read as a hung loop to SafeRobot's watchdog. Returns false with the episode failed.
  bool capture_at(EpisodeResult& result, const Pose& capture_pose, double period, Observation& obs) {
    Pose start = Pose::Identity();
    if (!guard(result, "capture pose: capture", [&] { start = robot_.capture().ee_in_base; })) return false;
    for (const bool there : {true, false}) {
      const MoveResult moved =
          move_in_steps(robot_, there ? capture_pose : start, period, kWaitPeriods * period, kMaxCaptureSteps);
      result.capture_steps += moved.steps;
      if (!moved.ok()) {
        fail(result, moved.status,
             std::string(there ? "capture pose: " : "back from the capture pose: ") + moved.message);
        return false;
      }
      if (there && !guard(result, "step 0: capture at the capture pose", [&] { obs = robot_.capture(); })) {
        return false;
      }
    }
    return guard(result, "step 0: capture back at the start", [&] {
      const Observation back = robot_.capture();
      obs.ee_in_base = back.ee_in_base;
      obs.gripper_opening = back.gripper_opening;
      robot_.stop();
    });
  }

  static std::string check_plan(const std::vector<policy::PlanStep>& plan) {
    if (plan.empty()) return "the planner returned an empty plan";
    for (size_t i = 0; i < plan.size(); ++i) {
      if (!plan[i].ee_in_base.matrix().allFinite() || !std::isfinite(plan[i].gripper_opening)) {
        return "plan step " + std::to_string(i) + " is not finite";
      }
    }
    return {};
  }

  static void take_events(StepRecord& rec, const CommandReport& report) {
    rec.events.insert(rec.events.end(), report.events.begin(), report.events.end());
    detail::append_message(rec.message, report.message);
  }

  // A watchdog stop (checked by SafeRobot in capture() or by its thread) shows up in the next step's record.
  void note_watchdog(StepRecord& rec, size_t& seen) {
    const std::vector<LimitRecord> log = robot_.limit_log();
    for (size_t i = seen; i < log.size(); ++i) {
      if (log[i].event != LimitEvent::kWatchdog) continue;
      rec.events.push_back(LimitEvent::kWatchdog);
      detail::append_message(rec.message, std::string(to_string(LimitEvent::kWatchdog)) + ": " + log[i].message);
    }
    seen = log.size();
  }

  void write_line(std::ofstream& log, const StepRecord& rec) {
    log << to_json(rec).dump() << '\n';
    log.flush();  // a crashed run still leaves every finished step on disk
    if (!log) {
      throw IoError(options_.log_path + ": cannot write the episode log (step " + std::to_string(rec.step) + ")");
    }
  }

  // Runs a robot call; a thrown exception ends the episode as kRobotError.
  template <typename F>
  bool guard(EpisodeResult& result, const std::string& what, F&& call) {
    try {
      call();
      return true;
    } catch (const std::exception& e) {
      fail(result, EpisodeStatus::kRobotError, what + ": " + e.what());
      return false;
    }
  }

  void fail(EpisodeResult& result, EpisodeStatus status, std::string message) {
    result.status = status;
    result.message = std::move(message);
    if (const std::string why = halt(); !why.empty()) result.message += "; stop() failed too: " + why;
  }

  // Stops the robot without throwing its error: returns the message of a failed stop(), empty when it worked.
  std::string halt() {
    try {
      robot_.stop();
      return {};
    } catch (const std::exception& e) {
      return e.what();
    } catch (...) {
      return "unknown exception";
    }
  }

  SafeRobot& robot_;
  ExecutorOptions options_;
};

}  // namespace t2a::robot
