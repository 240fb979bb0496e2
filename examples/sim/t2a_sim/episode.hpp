// One episode of the full pipeline on the simulated robot, shared by t2a-run, t2a-eval and the tests:
//   task -> scene (start jittered by the seed) -> goal image rendered from the goal state
//   first observation -> tracks (the track model, or the simulator's exact tracks as an oracle)
//   -> rigid motions, smoothing, open-loop plan (policy::plan_from_tracks), or the scripted expert's plan
//   -> Executor (open loop / residual / actions) over SimRobot behind SafeRobot -> success against the goal.
#pragma once

#include "expert.hpp"
#include "sim_robot.hpp"
#include "sim_world.hpp"
#include "tasks.hpp"
#include "variation.hpp"

#include <track2act/io/image.hpp>
#include <track2act/io/safetensors.hpp>
#include <track2act/pipeline/pipeline_config.hpp>
#include <track2act/policy/residual_policy.hpp>
#include <track2act/predict/track_predictor.hpp>
#include <track2act/robot/safety.hpp>

#include <cstdio>
#include <optional>
#include <random>
#include <string>
#include <vector>

namespace t2a::sim {

enum class PlanSource {
  kTrackModel,    // predicted tracks (the real pipeline)
  kOracleTracks,  // the simulator's exact tracks from start to goal (checks everything after the track model)
  kExpert,        // the scripted expert's plan from the true object state (checks the simulator and executor)
};

inline const char* to_string(PlanSource s) {
  switch (s) {
    case PlanSource::kTrackModel: return "track-model";
    case PlanSource::kOracleTracks: return "oracle-tracks";
    case PlanSource::kExpert: return "expert";
  }
  return "?";
}

// The planner's grasp for a contact grasp: the centre of the object's footprint (a pinch off a cylinder's axis
// tips it over) and the object carried kContactCarryHeight above the table (dragged along it, an object turns
// between the fingers). Measured in docs/results.md ("Contact grasps").
constexpr double kContactCarryHeight = 0.01;  // m
inline void contact_grasp_planner(policy::TrackPlannerOptions& planner) {
  planner.grasp_centre = policy::GraspCentre::kFootprint;
  planner.plan.carry_height = kContactCarryHeight;
}

struct EpisodeConfig {
  PlanSource plan_source = PlanSource::kOracleTracks;
  predict::TrackPredictor* predictor = nullptr;  // for kTrackModel
  predict::PredictOptions predict_options;       // its seed is set to `seed`
  policy::ResidualPolicy* policy = nullptr;      // for the residual and actions modes
  // The pipeline's stages and the executor (mode, control steps, trust region), the grasp planned for the simulated
  // gripper's tool frame (its pinch site); its log and frame callback are replaced by out_dir's, the change queries'
  // seed by `seed`. Default: open loop, the reference's grid, no refinement; the programs start from
  // PipelineConfig::recommended().
  pipeline::PipelineConfig pipeline;
  unsigned seed = 0;             // start-state jitter (and the sampler's seed)
  double position_jitter = 0.0;  // m, uniform on each axis of every object's table position
  double yaw_jitter = 0.0;       // rad
  int track_horizon = 8;         // H of oracle tracks
  // Scene and sensor variation (variation.hpp), drawn from the seed; the task file's own variation is overridden
  // by the factors this sets.
  Variation variation;
  // The simulated gripper's (SimRobotOptions::grasp). A contact grasp also sets the planner's grasp to what a
  // grasp held by friction needs (contact_grasp_planner: the footprint's centre, the object carried 1 cm up) unless
  // contact_planner is false (the pipeline's planner as it is).
  GraspModel grasp = GraspModel::kWeld;
  bool contact_planner = true;
  robot::SafetyLimits limits = default_limits();
  std::string out_dir;       // empty: write nothing
  bool save_frames = false;  // every step's RGB as PNG under out_dir/frames

  static robot::SafetyLimits default_limits() { return default_sim_limits(); }
};

struct EpisodeOutcome {
  robot::EpisodeResult run;
  SuccessReport success;
  std::optional<Tracks> tracks;                                 // the tracks the plan was made from
  std::optional<predict::EndpointRefinementReport> refinement;  // what the refinement did, where it ran
  std::optional<predict::GoalAlignmentReport> alignment;        // what the goal alignment found, where it ran
  io::Image aligned_goal_rgb;                                   // the goal the stages took, where alignment changed it
  double align_seconds = 0.0;                                   // wall time of the goal alignment
  int parallax_points = 0;   // object ends moved by the alignment's parallax correction (PipelineResult)
  double parallax_px = 0.0;  // their median move
  std::string plan_message;  // the planner's note or failure
  policy::MotionModel motion_model = policy::MotionModel::kFull;  // of the plan (PipelineResult)
  policy::MotionModelEvidence motion_evidence;                    // what the planner's kAuto weighed
  double plan_seconds = 0.0;    // wall time of the first-step planning (tracks + geometry)
  double policy_seconds = 0.0;  // wall time of all corrector calls
  io::Image start_rgb, goal_rgb, final_rgb;
};

// The task's scene with every object's start moved by the seed's jitter (seed 0 with zero jitter: as written).
inline TaskSpec jittered(const TaskSpec& task, unsigned seed, double position_jitter, double yaw_jitter) {
  TaskSpec t = task;
  if (position_jitter <= 0.0 && yaw_jitter <= 0.0) return t;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (auto& o : t.scene.objects) {
    // y before x, in statements of their own: the order g++ evaluated the former Vector2d(u(rng), u(rng)) in
    // (argument order is unspecified), so every compiler jitters alike and the published episodes stay the same.
    const double dy = u(rng), dx = u(rng);
    o.position += position_jitter * Eigen::Vector2d(dx, dy);
    o.yaw += yaw_jitter * u(rng);
  }
  return t;
}

// What an episode's scene starts from: the goal object's pose after settling, the states the oracle tracks follow
// (start to goal, `horizon` of them) and the goal image. `world` is left in the start state.
struct EpisodeStart {
  Pose object_start = Pose::Identity();
  std::vector<SimState> states;
  io::Image goal_rgb;
};

// The goal image under `variation` (seeded by `seed`): taken from the moved camera (camera-motion), with the goal's
// exposure and white balance, then through the sensor (noise, JPEG), which `sensor` carries on to the episode's
// captures.
inline EpisodeStart prepare_episode(SimWorld& world, const TaskSpec& task, int horizon, const Variation& variation = {},
                                    unsigned seed = 0, CameraSensor* sensor = nullptr) {
  world.step(50);  // free objects settle on the table
  EpisodeStart start;
  start.object_start = world.body_pose(task.goal.object);
  start.states = interpolated_states(world, task, horizon);
  world.restore(start.states.back());
  const CameraMotion motion = goal_camera_motion(variation, seed);
  start.goal_rgb = motion.moved() ? world.render_moved(motion.shift, motion.turn).rgb : world.render().rgb;
  apply_exposure(start.goal_rgb, variation, seed);
  if (sensor) sensor->colour(start.goal_rgb);
  world.restore(start.states.front());
  return start;
}

// Prints a loud warning when a weights file says it holds no trained model (metadata trained = "false").
inline void warn_if_untrained(const std::string& path, const char* program) {
  const auto file = io::SafeTensors::open(path);
  if (file.metadata_or("trained", "true") == "false") {
    std::fprintf(stderr,
                 "%s: WARNING: %s holds UNTRAINED weights (metadata trained = false): its predictions are "
                 "meaningless;\n         it is there to run the pipeline end to end, not to solve tasks.\n",
                 program, path.c_str());
  }
}

// One episode (the data flow at the top of this file). Compiled once, in episode.cpp: the planner's solvers (Eigen
// eigensolvers, Ceres, CGAL) cost a minute of compile time in every translation unit that includes them.
EpisodeOutcome run_episode(const TaskSpec& task, const EpisodeConfig& config);

}  // namespace t2a::sim
