// run_episode (episode.hpp): the one translation unit of the examples that compiles the planner; the track-based
// episodes are the library's pipeline::run_pipeline over the simulated robot.
#include "episode.hpp"

#include <track2act/io/overlay.hpp>
#include <track2act/io/tracks_io.hpp>
#include <track2act/pipeline/run_pipeline.hpp>
#include <track2act/policy/plan_from_tracks.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <utility>

namespace t2a::sim {

namespace {

robot::ExecutorOptions executor_options(const EpisodeConfig& config) {
  namespace fs = std::filesystem;
  robot::ExecutorOptions eo = config.pipeline.executor;
  if (!config.out_dir.empty()) {
    fs::create_directories(config.out_dir);
    eo.log_path = config.out_dir + "/log.jsonl";
    if (config.save_frames) {
      fs::create_directories(config.out_dir + "/frames");
      eo.on_frame = [out_dir = config.out_dir](int step, const robot::Observation& o) {
        char name[32];
        std::snprintf(name, sizeof name, "/frames/%03d.png", step);
        io::save_png(o.rgb, out_dir + name);
      };
    }
  }
  return eo;
}

}  // namespace

EpisodeOutcome run_episode(const TaskSpec& task_in, const EpisodeConfig& config) {
  const Variation variation = task_in.variation.overridden_by(config.variation);
  const TaskSpec task =
      varied_task(jittered(task_in, config.seed, config.position_jitter, config.yaw_jitter), variation, config.seed);
  if (config.plan_source == PlanSource::kTrackModel && config.predictor == nullptr) {
    throw InvalidArgument("run_episode: the track-model plan source needs a TrackPredictor");
  }
  const policy::ControlMode mode = config.pipeline.executor.mode;
  if (mode != policy::ControlMode::kOpenLoop && config.policy == nullptr) {
    throw InvalidArgument(std::string("run_episode: the ") + policy::to_string(mode) +
                          " mode needs residual-policy weights");
  }
  if (config.plan_source == PlanSource::kExpert && mode != policy::ControlMode::kOpenLoop) {
    throw InvalidArgument("run_episode: the residual policy needs predicted or oracle tracks (not the expert plan)");
  }
  if (config.policy != nullptr && mode != policy::ControlMode::kOpenLoop && config.policy->mode() != mode) {
    throw InvalidArgument(std::string("run_episode: the policy weights were trained for the ") +
                          policy::to_string(config.policy->mode()) + " mode, not " + policy::to_string(mode));
  }
  SceneSpec scene = task.scene;
  scene.gripper_on_weld = config.grasp == GraspModel::kContact;
  SimWorld world(scene);
  CameraSensor sensor(variation, config.seed);
  EpisodeStart start = prepare_episode(world, task, config.track_horizon, variation, config.seed, &sensor);
  const Pose start_pose = start.object_start;
  const std::vector<SimState>& states = start.states;
  EpisodeOutcome outcome;
  outcome.goal_rgb = std::move(start.goal_rgb);

  SimRobotOptions robot_options;
  robot_options.grasp = config.grasp;
  SimRobot sim_robot(world, robot_options);
  if (variation.any_sensor()) {
    sim_robot.set_sensor([&sensor](RgbdFrame& frame) {
      sensor.depth(frame.depth, frame.rgb);  // before the colour noise: dark surfaces as the scene has them
      sensor.colour(frame.rgb);
    });
  }
  robot::SafeRobot robot(sim_robot, config.limits, [&world] { return world.time(); });
  if (config.plan_source == PlanSource::kExpert) {
    const robot::Planner expert = [&](const robot::Observation& first) {
      outcome.start_rgb = first.rgb;
      const auto t0 = std::chrono::steady_clock::now();
      auto steps = policy::densify_plan(expert_waypoints(world, task, first.ee_in_base), first.ee_in_base,
                                        first.gripper_opening, config.pipeline.planner.densify);
      outcome.plan_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      return steps;
    };
    robot::Executor executor(robot, executor_options(config));
    outcome.run = executor.run(expert, nullptr);
  } else {
    pipeline::PipelineConfig pc = config.pipeline;
    if (pc.change_queries) pc.change_queries->seed = config.seed;
    if (config.grasp == GraspModel::kContact && config.contact_planner) contact_grasp_planner(pc.planner);
    pc.executor = executor_options(config);
    pipeline::TrackSource source;
    if (config.plan_source == PlanSource::kTrackModel) {
      predict::PredictOptions o = config.predict_options;
      o.seed = config.seed;
      source = pipeline::predicted_tracks(*config.predictor, o);
    } else {
      source = [&world, &states](const io::Image&, const io::Image&, const Points2f& queries) {
        return world.ground_truth_tracks(queries, states);
      };
    }
    const pipeline::CorrectorFactory corrector =
        config.policy ? pipeline::policy_corrector(*config.policy) : pipeline::CorrectorFactory{};
    pipeline::PipelineResult r = pipeline::run_pipeline(robot, outcome.goal_rgb, source, corrector, pc);
    outcome.run = std::move(r.run);
    outcome.start_rgb = std::move(r.start_rgb);
    outcome.tracks = std::move(r.tracks);
    if (pc.refine_endpoints && outcome.tracks) outcome.refinement = r.refinement;
    if (pc.align_goal && outcome.tracks) outcome.alignment = r.alignment;
    outcome.aligned_goal_rgb = std::move(r.aligned_goal);
    outcome.align_seconds = r.align_seconds;
    outcome.parallax_points = r.parallax_points;
    outcome.parallax_px = r.parallax_px;
    outcome.plan_message = std::move(r.plan_message);
    outcome.motion_model = r.motion_model;
    outcome.motion_evidence = r.motion_evidence;
    outcome.plan_seconds = r.track_seconds + r.plan_seconds;
    outcome.policy_seconds = r.policy_seconds;
  }
  sim_robot.run_for(0.5);  // let the scene come to rest before judging it
  outcome.success = evaluate(world, task, start_pose);
  outcome.final_rgb = world.render().rgb;
  if (!config.out_dir.empty()) {
    if (!outcome.start_rgb.empty()) io::save_png(outcome.start_rgb, config.out_dir + "/start.png");
    io::save_png(outcome.goal_rgb, config.out_dir + "/goal.png");
    if (!outcome.aligned_goal_rgb.empty()) io::save_png(outcome.aligned_goal_rgb, config.out_dir + "/goal_aligned.png");
    io::save_png(outcome.final_rgb, config.out_dir + "/final.png");
    if (outcome.tracks) {
      io::save_tracks_json(*outcome.tracks, config.out_dir + "/tracks.json");
      io::save_png(io::draw_tracks(outcome.start_rgb, *outcome.tracks), config.out_dir + "/tracks.png");
    }
  }
  return outcome;
}

}  // namespace t2a::sim
