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

#include <track2act/io/image.hpp>
#include <track2act/io/overlay.hpp>
#include <track2act/io/tracks_io.hpp>
#include <track2act/policy/plan_from_tracks.hpp>
#include <track2act/policy/residual_policy.hpp>
#include <track2act/predict/query_points.hpp>
#include <track2act/predict/track_predictor.hpp>
#include <track2act/robot/executor.hpp>
#include <track2act/robot/policy_corrector.hpp>
#include <track2act/robot/safety.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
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

struct EpisodeConfig {
  PlanSource plan_source = PlanSource::kOracleTracks;
  predict::TrackPredictor* predictor = nullptr;  // for kTrackModel
  predict::PredictOptions predict_options;
  policy::ResidualPolicy* policy = nullptr;      // for the residual and actions modes
  policy::ControlMode mode = policy::ControlMode::kOpenLoop;
  int max_steps = 50;
  unsigned seed = 0;           // start-state jitter (and the sampler's seed)
  double position_jitter = 0.0;  // m, uniform on each axis of every object's table position
  double yaw_jitter = 0.0;       // rad
  int track_horizon = 8;       // H of oracle tracks
  // Where tracks are asked for (predicted and oracle alike): empty, the reference's 20x20 grid; set, a quarter of
  // the points where the goal image differs from the first observation (predict::change_focused_queries).
  std::optional<predict::ChangeQueryOptions> change_queries;
  policy::TrackPlannerOptions planner;
  robot::SafetyLimits limits = default_limits();
  std::string out_dir;         // empty: write nothing
  bool save_frames = false;    // every step's RGB as PNG under out_dir/frames

  static robot::SafetyLimits default_limits() {
    robot::SafetyLimits l;
    l.workspace = Eigen::AlignedBox3d(Eigen::Vector3d(0.05, -0.6, 0.0), Eigen::Vector3d(1.2, 0.6, 0.8));
    l.max_translation_per_command = 0.05;  // 0.25 m/s at 5 Hz
    l.max_rotation_per_command = 0.3;
    l.watchdog_timeout = 1.0;  // s of simulation time
    return l;
  }
};

struct EpisodeOutcome {
  robot::EpisodeResult run;
  SuccessReport success;
  std::optional<Tracks> tracks;  // the tracks the plan was made from
  std::string plan_message;      // the planner's note or failure
  double plan_seconds = 0.0;     // wall time of the first-step planning (tracks + geometry)
  double policy_seconds = 0.0;   // wall time of all corrector calls
  io::Image start_rgb, goal_rgb, final_rgb;
};

// The task's scene with every object's start moved by the seed's jitter (seed 0 with zero jitter: as written).
inline TaskSpec jittered(const TaskSpec& task, unsigned seed, double position_jitter, double yaw_jitter) {
  TaskSpec t = task;
  if (position_jitter <= 0.0 && yaw_jitter <= 0.0) return t;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (auto& o : t.scene.objects) {
    o.position += position_jitter * Eigen::Vector2d(u(rng), u(rng));
    o.yaw += yaw_jitter * u(rng);
  }
  return t;
}

namespace detail {

// Times the wrapped corrector's calls.
class TimedCorrector final : public robot::Corrector {
 public:
  TimedCorrector(robot::Corrector& inner, double& seconds) : inner_(inner), seconds_(seconds) {}
  int horizon() const override { return inner_.horizon(); }
  std::vector<policy::ActionDelta> predict(const robot::Observation& now, int step,
                                           const std::vector<policy::PlanStep>& window) override {
    const auto t0 = std::chrono::steady_clock::now();
    auto out = inner_.predict(now, step, window);
    seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return out;
  }

 private:
  robot::Corrector& inner_;
  double& seconds_;
};

}  // namespace detail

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

inline EpisodeOutcome run_episode(const TaskSpec& task_in, const EpisodeConfig& config) {
  namespace fs = std::filesystem;
  const TaskSpec task = jittered(task_in, config.seed, config.position_jitter, config.yaw_jitter);
  if (config.plan_source == PlanSource::kTrackModel && config.predictor == nullptr) {
    throw InvalidArgument("run_episode: the track-model plan source needs a TrackPredictor");
  }
  if (config.mode != policy::ControlMode::kOpenLoop && config.policy == nullptr) {
    throw InvalidArgument(std::string("run_episode: the ") + policy::to_string(config.mode) +
                          " mode needs residual-policy weights");
  }
  if (config.policy != nullptr && config.mode != policy::ControlMode::kOpenLoop &&
      config.policy->mode() != config.mode) {
    throw InvalidArgument(std::string("run_episode: the policy weights were trained for the ") +
                          policy::to_string(config.policy->mode()) + " mode, not " + policy::to_string(config.mode));
  }
  SimWorld world(task.scene);
  world.step(50);  // free objects settle on the table
  const Pose start_pose = world.body_pose(task.goal.object);
  const auto states = interpolated_states(world, task, config.track_horizon);
  world.restore(states.back());
  EpisodeOutcome outcome;
  outcome.goal_rgb = world.render().rgb;
  world.restore(states.front());

  SimRobot sim_robot(world);
  robot::SafeRobot robot(sim_robot, config.limits, [&world] { return world.time(); });
  std::unique_ptr<robot::PolicyCorrector> corrector;

  robot::Planner planner = [&](const robot::Observation& first) -> std::vector<policy::PlanStep> {
    const auto t0 = std::chrono::steady_clock::now();
    struct Timer {  // records the planning time however the planner ends
      std::chrono::steady_clock::time_point t0;
      double& seconds;
      ~Timer() { seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); }
    } timer{t0, outcome.plan_seconds};
    outcome.start_rgb = first.rgb;
    std::vector<policy::PlanStep> steps;
    if (config.plan_source == PlanSource::kExpert) {
      steps = policy::densify_plan(expert_waypoints(world, task, first.ee_in_base), first.ee_in_base,
                                   first.gripper_opening, config.planner.densify);
    } else {
      Points2f queries = default_query_grid(first.rgb.size());
      if (config.change_queries) {
        predict::ChangeQueryOptions qo = *config.change_queries;
        qo.seed = config.seed;
        queries = predict::change_focused_queries(first.rgb, outcome.goal_rgb, qo).points;
      }
      if (config.plan_source == PlanSource::kTrackModel) {
        predict::PredictOptions o = config.predict_options;
        o.seed = config.seed;
        outcome.tracks = config.predictor->predict(first.rgb, outcome.goal_rgb, queries, o);
      } else {
        outcome.tracks = world.ground_truth_tracks(queries, states);
      }
      policy::TrackPlannerOptions po = config.planner;
      po.plan.grasp_backoff = pinch_in_gripper(world).z();  // the pinch point, not the wrist, at the object
      const auto plan = policy::plan_from_tracks(*outcome.tracks, first.depth, first.intrinsics, first.camera_to_base,
                                                 first.ee_in_base, first.gripper_opening, po);
      outcome.plan_message = plan.message;
      if (!plan.ok) throw Error(plan.message);
      steps = plan.steps;
      if (config.policy != nullptr && config.mode != policy::ControlMode::kOpenLoop) {
        corrector = std::make_unique<robot::PolicyCorrector>(*config.policy, outcome.goal_rgb, *outcome.tracks);
      }
    }
    return steps;
  };

  // The corrector exists only once the planner has run: a forwarding corrector bridges the two.
  struct Deferred final : robot::Corrector {
    std::unique_ptr<robot::PolicyCorrector>& inner;
    int h;
    Deferred(std::unique_ptr<robot::PolicyCorrector>& c, int horizon) : inner(c), h(horizon) {}
    int horizon() const override { return h; }
    std::vector<policy::ActionDelta> predict(const robot::Observation& now, int step,
                                             const std::vector<policy::PlanStep>& window) override {
      if (!inner) throw Error("the residual policy needs predicted or oracle tracks (not the expert plan)");
      return inner->predict(now, step, window);
    }
  };
  Deferred deferred(corrector, config.policy ? config.policy->plan_horizon() : 1);
  detail::TimedCorrector timed(deferred, outcome.policy_seconds);

  robot::ExecutorOptions eo;
  eo.mode = config.mode;
  eo.max_steps = config.max_steps;
  if (!config.out_dir.empty()) {
    fs::create_directories(config.out_dir);
    eo.log_path = config.out_dir + "/log.jsonl";
    if (config.save_frames) {
      fs::create_directories(config.out_dir + "/frames");
      eo.on_frame = [&config](int step, const robot::Observation& o) {
        char name[32];
        std::snprintf(name, sizeof name, "/frames/%03d.png", step);
        io::save_png(o.rgb, config.out_dir + name);
      };
    }
  }
  robot::Executor executor(robot, eo);
  outcome.run = executor.run(planner, config.mode == policy::ControlMode::kOpenLoop ? nullptr : &timed);
  sim_robot.run_for(0.5);  // let the scene come to rest before judging it
  outcome.success = evaluate(world, task, start_pose);
  outcome.final_rgb = world.render().rgb;
  if (!config.out_dir.empty()) {
    if (!outcome.start_rgb.empty()) io::save_png(outcome.start_rgb, config.out_dir + "/start.png");
    io::save_png(outcome.goal_rgb, config.out_dir + "/goal.png");
    io::save_png(outcome.final_rgb, config.out_dir + "/final.png");
    if (outcome.tracks) {
      io::save_tracks_json(*outcome.tracks, config.out_dir + "/tracks.json");
      io::save_png(io::draw_tracks(outcome.start_rgb, *outcome.tracks), config.out_dir + "/tracks.png");
    }
  }
  return outcome;
}

}  // namespace t2a::sim
