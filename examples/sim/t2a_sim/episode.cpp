// run_episode (episode.hpp): the one translation unit of the examples that compiles the planner.
#include "episode.hpp"

#include <track2act/io/overlay.hpp>
#include <track2act/io/tracks_io.hpp>
#include <track2act/policy/plan_from_tracks.hpp>
#include <track2act/robot/policy_corrector.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>

namespace t2a::sim {

namespace {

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

}  // namespace

EpisodeOutcome run_episode(const TaskSpec& task_in, const EpisodeConfig& config) {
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
  TimedCorrector timed(deferred, outcome.policy_seconds);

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
