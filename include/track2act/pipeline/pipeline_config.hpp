// pipeline::PipelineConfig: the settings of one run_pipeline episode, and the recommended ones (what the main job
// runs). Options only: configuration code includes this without the planner's solvers (run_pipeline.hpp).
#pragma once

#include <track2act/policy/track_planner_options.hpp>
#include <track2act/predict/endpoint_refinement.hpp>
#include <track2act/predict/goal_alignment.hpp>
#include <track2act/predict/query_points.hpp>
#include <track2act/robot/executor.hpp>

#include <optional>

namespace t2a::pipeline {

struct PipelineConfig {
  // Set: the goal image is first registered onto o_0's view of the still scene (the camera's motion measured from
  // the two images and o_0's depth, predict::align_goal_to_start); the queries, the track source, the refinement
  // and the corrector all take the aligned goal. Where the camera did not move, the goal stays as it is.
  std::optional<predict::GoalAlignmentOptions> align_goal;
  // Empty: the reference's 20 x 20 grid; set: a share of the points where the goal differs from o_0.
  std::optional<predict::ChangeQueryOptions> change_queries;
  // Set: the tracks' ends are refined against the goal image where the source moves them (refine_endpoints).
  std::optional<predict::EndpointRefinementOptions> refine_endpoints;
  policy::TrackPlannerOptions planner;  // run_pipeline sets planner.plan.tool to the robot's tool frame
  robot::ExecutorOptions executor;      // the mode (open loop, residual, actions), rate, steps, log, on_frame
  // Every plan step is asked of the robot (RobotInterface::why_unreachable) before anything moves. True: a plan with
  // a step the arm cannot take is turned half a turn about the tool's approach axis (ToolFrame::half_turned: the
  // jaws exchanged, the same grasp for a parallel-jaw gripper) when every step of that one can be taken; the hand
  // first rolls there in place, at 0.9 of SafeRobot's rotation per command. A plan that still cannot be followed
  // ends the episode as a planning failure naming the step.
  bool half_turn_for_reach = true;
  // Where the robot's camera rides on the arm (RobotInterface::capture_pose, or executor.capture_pose set), the start
  // image is taken at the capture pose, and every later image from wherever the hand is. True: a corrector trained
  // on a fixed camera (Corrector::trained_on_arm_camera() false) is not run, and the episode goes open loop, saying
  // why (EpisodeResult::open_loop_why); false: it is given the moving camera's images anyway.
  bool open_loop_on_arm_camera = true;

  // What the main job runs, and what every example program starts from (docs/results.md measures it): the goal
  // aligned onto o_0's view, the tracks' ends refined against the goal with its changes ("changes", its region stage
  // included), plans that keep the objects on the table unless their tracks show them leaving it
  // (MotionModel::kAuto), and the residual mode with its trust region (2 mm through the approach and the grasp, 5 mm
  // in the move); track it with the predictor's default PredictOptions (DDPM, 250 steps).
  static constexpr const char* kRecommendedRefinement = "changes";  // predict::EndpointRefinementOptions::preset's
  static PipelineConfig recommended() {
    PipelineConfig c;
    c.align_goal = predict::GoalAlignmentOptions{};
    c.refine_endpoints = predict::EndpointRefinementOptions::preset(kRecommendedRefinement);
    c.planner.motion = policy::MotionModel::kAuto;
    c.executor.mode = policy::ControlMode::kResidual;
    c.executor.residual_limits = {0.002, 0.002, 0.005};
    return c;
  }
};

}  // namespace t2a::pipeline
