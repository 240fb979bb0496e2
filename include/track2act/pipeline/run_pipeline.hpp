// The whole Track2Act pipeline as one call (docs/design.md §1), over any robot behind SafeRobot:
//   capture o_0 -> the goal image registered onto o_0's view where the camera moved (optional:
//      predict/goal_alignment.hpp; every later stage then sees the aligned goal)
//   -> query points (the 20 x 20 grid, or a share where the goal differs: change_focused_queries)
//   -> tracks from o_0's image to the goal image (a TrackSource: the track model, or any other source), their
//      ends optionally refined against the goal image (predict/endpoint_refinement.hpp)
//   -> rigid motions, SE(3) smoothing, open-loop plan from o_0's depth (policy::plan_from_tracks); where the goal
//      was aligned, planned again with the object's ends seen through the goal camera (correct_parallax)
//   -> Executor: open loop, or closed loop with the corrector a CorrectorFactory makes from the goal and the tracks
//      (open loop where the robot's camera rides on the arm and the corrector was trained on a fixed one).
// A robot whose camera rides on the arm names a capture pose (RobotInterface::capture_pose): o_0 is taken there, and
// the goal image must be taken from there too.
// Images and tracks are in pixels of the robot's camera image; poses in the robot base frame; the plan's grasp is
// for the robot's own tool frame (RobotInterface::tool_frame(), in place of config.planner.plan.tool), and every step
// is one the robot's arm can take (RobotInterface::why_unreachable; PipelineConfig::half_turn_for_reach). Failures of
// the robot, the track source, the planner or the corrector end the episode with a status (PipelineResult::run), as the
// Executor's do; misuse (a residual mode without a factory) throws InvalidArgument before the robot moves.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/image.hpp>
#include <track2act/core/tracks.hpp>
#include <track2act/pipeline/pipeline_config.hpp>
#include <track2act/pipeline/policy_corrector.hpp>
#include <track2act/policy/plan_from_tracks.hpp>
#include <track2act/policy/residual_policy.hpp>
#include <track2act/policy/track_planner_options.hpp>
#include <track2act/predict/endpoint_refinement.hpp>
#include <track2act/predict/goal_alignment.hpp>
#include <track2act/predict/query_points.hpp>
#include <track2act/predict/track_predictor.hpp>
#include <track2act/robot/executor.hpp>
#include <track2act/robot/safety.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace t2a::pipeline {

// Tracks from `start` to `goal` at `queries` (pixels of `start`), in pixels of `start`.
using TrackSource = std::function<Tracks(const io::Image& start, const io::Image& goal, const Points2f& queries)>;

// The corrector of one episode, made once its tracks are known.
using CorrectorFactory = std::function<std::unique_ptr<robot::Corrector>(const io::Image& goal, const Tracks& tracks)>;

// The track model as a TrackSource. `predictor` must outlive the returned function.
inline TrackSource predicted_tracks(predict::TrackPredictor& predictor, predict::PredictOptions options = {}) {
  return [&predictor, options](const io::Image& start, const io::Image& goal, const Points2f& queries) {
    return predictor.predict(start, goal, queries, options);
  };
}

// The residual (or actions) policy as a CorrectorFactory. `policy` must outlive the returned function.
inline CorrectorFactory policy_corrector(policy::ResidualPolicy& policy) {
  return [&policy](const io::Image& goal, const Tracks& tracks) -> std::unique_ptr<robot::Corrector> {
    return std::make_unique<PolicyCorrector>(policy, goal, tracks);
  };
}

struct PipelineResult {
  robot::EpisodeResult run;      // status, message, the plan and every step
  io::Image start_rgb;           // o_0's image
  Points2f queries;              // where tracks were asked for (empty when the episode ended before)
  std::optional<Tracks> tracks;  // the tracks the plan was made from
  std::string plan_message;      // plan_from_tracks' note or failure
  policy::MotionModel motion_model = policy::MotionModel::kFull;  // of the plan's motions (TrackPlan's)
  policy::MotionModelEvidence motion_evidence;                    // what MotionModel::kAuto weighed
  predict::EndpointRefinementReport refinement;                   // with PipelineConfig::refine_endpoints
  predict::GoalAlignmentReport alignment;                         // with PipelineConfig::align_goal
  io::Image aligned_goal;       // the goal every stage took, where alignment changed it
  int parallax_points = 0;      // object ends moved by the alignment's correct_parallax
  double parallax_px = 0.0;     // their median move
  double track_seconds = 0.0;   // wall time of the alignment, the track source and the refinement
  double align_seconds = 0.0;   // of which the goal alignment
  double plan_seconds = 0.0;    // of plan_from_tracks
  double policy_seconds = 0.0;  // of all corrector calls
  // The plan was turned half a turn about the tool's approach axis to be reachable, after `roll_steps` steps that
  // roll the hand there (PipelineConfig::half_turn_for_reach).
  bool half_turned = false;
  int roll_steps = 0;

  bool ok() const { return run.ok(); }
};

namespace detail {

// Adds the wrapped corrector's wall time to `seconds`.
class TimedCorrector final : public robot::Corrector {
 public:
  TimedCorrector(std::unique_ptr<robot::Corrector> inner, double& seconds)
      : inner_(std::move(inner)), seconds_(seconds) {}
  int horizon() const override { return inner_->horizon(); }
  std::optional<ToolFrame> tool_frame() const override { return inner_->tool_frame(); }
  bool trained_on_arm_camera() const override { return inner_->trained_on_arm_camera(); }
  std::vector<policy::ActionDelta> predict(const robot::Observation& now, int step,
                                           const std::vector<policy::PlanStep>& window) override {
    const auto t0 = std::chrono::steady_clock::now();
    auto out = inner_->predict(now, step, window);
    seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return out;
  }

 private:
  std::unique_ptr<robot::Corrector> inner_;
  double& seconds_;
};

inline double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// GoalAlignmentOptions::correct_parallax: each of the plan's object points ends where the start camera would see it
// at the plan's last motion (predict::moved_point_in_start_view), its earlier steps moved in proportion. Returns the
// moves in px (the ends the map has no value for stay).
inline std::vector<double> correct_object_ends(const predict::GoalAlignment& alignment,
                                               const geometry::PinholeCamera& camera, const policy::TrackPlan& plan,
                                               Tracks& tracks) {
  std::vector<double> moves;
  if (!alignment.report.applied || plan.motions.empty()) return moves;
  const geometry::Se3d& motion = plan.motions.back();
  const int last = tracks.horizon() - 1;
  for (size_t k = 0; k < plan.rigid.object_points.size(); ++k) {
    const int p = plan.rigid.object_points[k];
    const Eigen::Vector2d end(tracks.x(p, last), tracks.y(p, last));
    const Eigen::Vector2d u =
        predict::moved_point_in_start_view(alignment, camera, end, motion * plan.rigid.object_points_3d[k]);
    if (!u.allFinite()) continue;
    move_track_end(tracks, p, u.x(), u.y());
    moves.push_back((u - end).norm());
  }
  return moves;
}

// The first plan step that `robot` says its arm cannot take, as "step k: why"; empty when it can take them all.
inline std::string first_unreachable(const robot::RobotInterface& robot, const std::vector<policy::PlanStep>& steps) {
  for (size_t k = 0; k < steps.size(); ++k) {
    if (auto why = robot.why_unreachable(steps[k].ee_in_base)) return "step " + std::to_string(k) + ": " + *why;
  }
  return {};
}

// The plan as the arm can follow it: as it is, or (`allow_turn`) turned half a turn about the tool's approach axis,
// after as many steps as `max_rotation` needs to roll the hand there in place from `e0` (open, phase pre-grasp), in
// the direction whose steps the arm can take. Returns the note for the plan's message; throws Error naming the step
// when neither can be followed.
inline std::string fit_plan_to_reach(const robot::RobotInterface& robot, std::vector<policy::PlanStep>& steps,
                                     const Pose& e0, double max_rotation, bool allow_turn, bool& turned,
                                     int& roll_steps) {
  turned = false;
  roll_steps = 0;
  const std::string why = first_unreachable(robot, steps);
  if (why.empty()) return {};
  if (allow_turn && !steps.empty()) {
    const ToolFrame tool = robot.tool_frame();
    std::vector<policy::PlanStep> other = steps;
    for (policy::PlanStep& s : other) s.ee_in_base = tool.half_turned(s.ee_in_base);
    if (first_unreachable(robot, other).empty()) {
      constexpr double kHalfTurn = 3.14159265358979323846;
      const int n = std::max(1, static_cast<int>(std::ceil(kHalfTurn / max_rotation - 1e-9)));
      for (const double sign : {1.0, -1.0}) {
        std::vector<policy::PlanStep> roll;
        for (int i = 1; i <= n; ++i) {
          Pose turn = Pose::Identity();
          turn.linear() = Eigen::Matrix3d(Eigen::AngleAxisd(sign * kHalfTurn * i / n, Eigen::Vector3d::UnitZ()));
          roll.push_back(
              {tool.ee_pose(tool.tool_pose(e0) * turn), steps.front().gripper_opening, policy::PlanPhase::kPreGrasp});
        }
        if (!first_unreachable(robot, roll).empty()) continue;
        roll.insert(roll.end(), other.begin(), other.end());
        steps = std::move(roll);
        turned = true;
        roll_steps = n;
        return "turned half a turn about the tool's approach axis, rolled in place in " + std::to_string(n) +
               " steps first (as planned, the arm cannot take " + why + ")";
      }
    }
  }
  throw Error("the arm cannot follow the plan: " + why + (allow_turn ? " (nor turned about the approach axis)" : ""));
}

}  // namespace detail

// One episode towards `goal` (an image of the camera's view of the goal state). `corrector` may be empty only in
// open loop. `robot` must be in a state to start (the Executor activates it if needed).
inline PipelineResult run_pipeline(robot::SafeRobot& robot, const io::Image& goal, const TrackSource& tracks,
                                   const CorrectorFactory& corrector, const PipelineConfig& config) {
  if (!tracks) throw InvalidArgument("run_pipeline: the track source is empty");
  if (goal.empty() || goal.channels != 3) throw InvalidArgument("run_pipeline: the goal must be an 8-bit RGB image");
  const policy::ControlMode mode = config.executor.mode;
  if (mode != policy::ControlMode::kOpenLoop && !corrector) {
    throw InvalidArgument(std::string("run_pipeline: the ") + policy::to_string(mode) +
                          " mode needs a corrector factory (e.g. policy_corrector(policy))");
  }
  PipelineResult result;
  robot::ExecutorOptions executor_options = config.executor;
  if (!executor_options.capture_pose) executor_options.capture_pose = robot.capture_pose();
  const bool arm_camera = executor_options.capture_pose.has_value();
  policy::TrackPlannerOptions planner_options = config.planner;
  planner_options.plan.tool = robot.tool_frame();  // the grasp puts this robot's tool point at the object
  robot::EpisodePlanner planner = [&](const robot::Observation& first) {
    result.start_rgb = first.rgb;
    if (first.rgb.size() != goal.size()) {
      throw InvalidArgument("the goal image is " + std::to_string(goal.width) + "x" + std::to_string(goal.height) +
                            ", the camera's " + std::to_string(first.rgb.width) + "x" +
                            std::to_string(first.rgb.height));
    }
    auto t0 = std::chrono::steady_clock::now();
    predict::GoalAlignment alignment;
    if (config.align_goal) {
      alignment = predict::align_goal_to_start(first.rgb, first.depth, first.intrinsics, goal, *config.align_goal);
      result.alignment = alignment.report;
      if (result.alignment.applied) result.aligned_goal = std::move(alignment.goal);
      result.align_seconds = detail::seconds_since(t0);
    }
    const io::Image& target = result.alignment.applied ? result.aligned_goal : goal;
    result.queries = config.change_queries
                         ? predict::change_focused_queries(first.rgb, target, *config.change_queries).points
                         : default_query_grid(first.rgb.size());
    result.tracks = tracks(first.rgb, target, result.queries);
    if (config.refine_endpoints) {
      result.refinement = predict::refine_endpoints(first.rgb, target, *result.tracks, *config.refine_endpoints);
    }
    result.track_seconds = detail::seconds_since(t0);
    t0 = std::chrono::steady_clock::now();
    auto plan = policy::plan_from_tracks(*result.tracks, first.depth, first.intrinsics, first.camera_to_base,
                                         first.ee_in_base, first.gripper_opening, planner_options);
    if (plan.ok && config.align_goal && config.align_goal->correct_parallax && result.alignment.applied) {
      Tracks corrected = *result.tracks;
      std::vector<double> moves = detail::correct_object_ends(alignment, first.intrinsics, plan, corrected);
      if (!moves.empty()) {
        auto again = policy::plan_from_tracks(corrected, first.depth, first.intrinsics, first.camera_to_base,
                                              first.ee_in_base, first.gripper_opening, planner_options);
        if (again.ok) {  // else the first plan stands, with its tracks
          result.parallax_points = static_cast<int>(moves.size());
          result.parallax_px = predict::detail::median_of(moves);
          result.tracks = std::move(corrected);
          plan = std::move(again);
        }
      }
    }
    result.plan_seconds = detail::seconds_since(t0);
    result.plan_message = plan.message;
    result.motion_model = plan.motion_model;
    result.motion_evidence = plan.motion_evidence;
    if (!plan.ok) throw Error(plan.message);
    robot::EpisodePlan out;
    out.steps = plan.steps;
    const std::string reach =
        detail::fit_plan_to_reach(robot, out.steps, first.ee_in_base, 0.9 * robot.limits().max_rotation_per_command,
                                  config.half_turn_for_reach, result.half_turned, result.roll_steps);
    if (!reach.empty()) result.plan_message += (result.plan_message.empty() ? "" : "; ") + reach;
    out.extra_steps = result.roll_steps;  // the roll comes on top of the episode's steps, open loop
    if (result.half_turned) out.corrector_turn = robot.tool_frame().half_turn();  // the corrector sees it as planned
    if (mode != policy::ControlMode::kOpenLoop) {
      std::unique_ptr<robot::Corrector> made =
          corrector(result.alignment.applied ? result.aligned_goal : goal, *result.tracks);
      if (!made) throw Error("the corrector factory made no corrector");
      if (arm_camera && config.open_loop_on_arm_camera && !made->trained_on_arm_camera()) {
        out.open_loop_why =
            "the corrector was trained on a fixed camera, and this robot's camera rides on the arm (it would see "
            "viewpoints it never saw): open loop";
      } else {
        out.corrector = std::make_unique<detail::TimedCorrector>(std::move(made), result.policy_seconds);
      }
    }
    return out;
  };
  robot::Executor executor(robot, executor_options);
  result.run = executor.run(planner);
  return result;
}

// The same with the track model and, for the residual and actions modes, a policy (null in open loop).
inline PipelineResult run_pipeline(robot::SafeRobot& robot, const io::Image& goal, predict::TrackPredictor& predictor,
                                   policy::ResidualPolicy* policy, const PipelineConfig& config,
                                   const predict::PredictOptions& predict_options = {}) {
  const policy::ControlMode mode = config.executor.mode;
  if (policy != nullptr && mode != policy::ControlMode::kOpenLoop && policy->mode() != mode) {
    throw InvalidArgument(std::string("run_pipeline: the policy weights were trained for the ") +
                          policy::to_string(policy->mode()) + " mode, not " + policy::to_string(mode));
  }
  return run_pipeline(robot, goal, predicted_tracks(predictor, predict_options),
                      policy ? policy_corrector(*policy) : CorrectorFactory{}, config);
}

}  // namespace t2a::pipeline
