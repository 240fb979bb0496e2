// make_demo_episode (dataset.hpp): the examples' other translation unit that compiles the planner, for the
// open-loop plans of the demonstrations (the one the residual is labelled against, and the oracle's).
#include "dataset.hpp"

#include <track2act/policy/plan_from_tracks.hpp>

#include <cmath>
#include <string>

namespace t2a::sim::dataset {

DemoEpisode make_demo_episode(std::uint32_t seed, const DemoOptions& options, int* redrawn) {
  if (options.steps < 1) throw InvalidArgument("make_demo_episode: need at least one step");
  if (!(options.track_scale_min >= 0.0 && options.track_scale_min <= options.track_scale_max) ||
      !(options.track_noise >= 0.0) || !std::isfinite(options.track_scale_max) || !std::isfinite(options.track_noise)) {
    throw InvalidArgument("make_demo_episode: need 0 <= track_scale_min <= track_scale_max and track_noise >= 0, got " +
                          std::to_string(options.track_scale_min) + ", " + std::to_string(options.track_scale_max) +
                          ", " + std::to_string(options.track_noise));
  }
  if (!(options.exact_fraction >= 0.0 && options.exact_fraction <= 1.0)) {
    throw InvalidArgument("make_demo_episode: exact_fraction must be in [0, 1], got " +
                          std::to_string(options.exact_fraction));
  }
  if (!(options.predicted_fraction >= 0.0 && options.predicted_fraction <= 1.0)) {
    throw InvalidArgument("make_demo_episode: predicted_fraction must be in [0, 1], got " +
                          std::to_string(options.predicted_fraction));
  }
  if (options.predicted_fraction > 0.0 && !options.predict_tracks) {
    throw InvalidArgument("make_demo_episode: predicted_fraction > 0 needs predict_tracks (a track model)");
  }
  for (std::uint32_t attempt = 0;; ++attempt) {
    if (attempt > 50) throw Error("make_demo_episode: no plannable scene after 50 draws");
    const std::uint32_t scene_seed = attempt == 0 ? seed : derived_seed(seed, 101, attempt);
    DemoEpisode ep;
    ep.task = random_task(scene_seed);
    ep.seed = scene_seed;
    SimWorld world(ep.task.scene);
    world.step(50);
    const Pose start_pose = world.body_pose(ep.task.goal.object);
    const auto states = interpolated_states(world, ep.task, kHorizon);
    world.restore(states.back());
    const io::Image goal_rgb = world.render().rgb;
    ep.goal = detail::to_model_image(goal_rgb);
    world.restore(states.front());

    SimRobot sim_robot(world);
    robot::SafeRobot robot(sim_robot, default_sim_limits(), [&world] { return world.time(); });
    robot.activate();
    robot::Observation obs = robot.capture();

    // The exact-track plan (as episode.hpp's oracle source, default grid): scenes without one are re-drawn.
    const Tracks grid_tracks = world.ground_truth_tracks(default_query_grid(obs.rgb.size()), states);
    policy::TrackPlannerOptions po;
    po.plan.tool = sim_robot.tool_frame();
    po.motion = options.planar_motion ? policy::MotionModel::kPlanar : policy::MotionModel::kFull;
    const auto plan_of = [&](const Tracks& tracks) {
      return policy::plan_from_tracks(tracks, obs.depth, obs.intrinsics, obs.camera_to_base, obs.ee_in_base,
                                      obs.gripper_opening, po);
    };
    const auto exact = plan_of(grid_tracks);
    if (!exact.ok || exact.steps.empty()) {
      if (redrawn) ++*redrawn;
      continue;
    }

    // ā: from degraded tracks (kOraclePlan), else the exact plan.
    Tracks plan_tracks = grid_tracks;
    auto plan = exact;
    bool from_prediction = false;
    if (options.demonstrator == Demonstrator::kOraclePlan && options.predicted_fraction > 0.0) {
      std::mt19937 pick(derived_seed(scene_seed, 302, 0));
      if (std::uniform_real_distribution<double>(0.0, 1.0)(pick) < options.predicted_fraction) {
        Tracks predicted = options.predict_tracks(obs.rgb, goal_rgb, default_query_grid(obs.rgb.size()), scene_seed);
        if (options.refine_endpoints)
          predict::refine_endpoints(obs.rgb, goal_rgb, predicted, *options.refine_endpoints);
        auto p = plan_of(predicted);
        if (p.ok && !p.steps.empty()) {
          plan_tracks = predicted;
          plan = std::move(p);
          ep.plan_source = "predicted";
          ep.track_scale = 0.0;  // not a degradation
          from_prediction = true;
        }
      }
    }
    if (options.demonstrator == Demonstrator::kOraclePlan && !from_prediction) {
      std::mt19937 track_rng(derived_seed(scene_seed, 301, 0));
      // Drawn only when asked for, so that exact_fraction 0 gives the demonstrations of before bit for bit.
      const bool exact_scale = options.exact_fraction > 0.0 &&
                               std::uniform_real_distribution<double>(0.0, 1.0)(track_rng) < options.exact_fraction;
      for (int draw = 0; draw < 3; ++draw) {
        const double scale = exact_scale ? 1.0
                                         : std::uniform_real_distribution<double>(options.track_scale_min,
                                                                                  options.track_scale_max)(track_rng);
        const Tracks degraded = detail::degraded_tracks(grid_tracks, scale, options.track_noise, track_rng);
        auto p = plan_of(degraded);
        if (p.ok && !p.steps.empty()) {
          plan_tracks = degraded;
          plan = std::move(p);
          ep.track_scale = scale;
          ep.plan_source = exact_scale ? "exact" : "degraded";
          break;
        }
      }
    }
    ep.tracks = detail::to_model_pixels(plan_tracks);
    for (int t = 0; t < options.steps; ++t) {
      ep.plan.push_back(plan.steps[std::min(static_cast<size_t>(t), plan.steps.size() - 1)]);
    }

    // The demonstrator's path: the exact plan, one entry per control step, or the expert's densified waypoints,
    // followed from the measured pose. Dwell entries (the gripper closing) get no noise.
    const bool follow_plan = options.demonstrator == Demonstrator::kOraclePlan;
    const auto dense = follow_plan ? exact.steps
                                   : policy::densify_plan(expert_waypoints(world, ep.task, obs.ee_in_base),
                                                          obs.ee_in_base, obs.gripper_opening, po.densify);
    std::vector<bool> quiet(dense.size(), false);
    for (size_t i = 0; i < dense.size(); ++i) {
      const bool changes = i == 0 ? dense[i].gripper_opening != obs.gripper_opening
                                  : dense[i].gripper_opening != dense[i - 1].gripper_opening;
      const bool dwell = i > 0 && dense[i].ee_in_base.isApprox(dense[i - 1].ee_in_base, 1e-12);
      quiet[i] = changes || dwell;
    }
    std::mt19937 rng(derived_seed(scene_seed, 300, 0));
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    size_t k = 0;
    const double period = 0.2;  // 5 Hz
    ep.length = 0;
    for (int t = 0; t < options.steps; ++t) {
      if (t > 0) obs = robot.capture();
      ep.images.push_back(detail::to_model_image(obs.rgb));
      bool reached = true;
      if (follow_plan) k = std::min(static_cast<size_t>(t), dense.size() - 1);
      policy::PlanStep label = dense[k];
      if (!follow_plan) {
        label.ee_in_base = detail::step_toward(obs.ee_in_base, dense[k].ee_in_base, options.max_step_translation,
                                               options.max_step_rotation, reached);
        if (!reached) label.gripper_opening = k == 0 ? obs.gripper_opening : dense[k - 1].gripper_opening;
      }
      ep.label.push_back(label);
      const bool is_quiet = quiet[k];
      if (!follow_plan && reached && k + 1 < dense.size()) ++k;

      policy::PlanStep executed = label;
      const double r = unit(rng), r2 = unit(rng);
      bool perturbed = false;
      if (!is_quiet && r < options.noise_fraction) {
        executed.ee_in_base.translation() += detail::gaussian3(rng, options.noise_translation);
        executed.ee_in_base.linear() =
            geometry::so3_exp(detail::gaussian3(rng, options.noise_rotation)) * executed.ee_in_base.linear();
        perturbed = true;
      }
      if (!is_quiet && label.phase != policy::PlanPhase::kGrasp && r2 < options.kick_fraction) {
        executed.ee_in_base.translation() += detail::gaussian3(rng, options.kick_translation);
        executed.ee_in_base.linear() =
            geometry::so3_exp(detail::gaussian3(rng, options.kick_rotation)) * executed.ee_in_base.linear();
        perturbed = true;
      }
      ep.perturbed_steps += perturbed;
      const auto report = robot.command_ee_pose(executed.ee_in_base, period);
      if (!report.sent) break;  // rejected (clamping is the default, so this does not happen)
      robot.command_gripper(label.gripper_opening);
      robot.wait(report.id, 3 * period);
      ep.length = t + 1;
    }
    // Steps past the end of a cut episode repeat its last entries.
    while (static_cast<int>(ep.images.size()) < options.steps) ep.images.push_back(ep.images.back());
    while (static_cast<int>(ep.label.size()) < options.steps) ep.label.push_back(ep.label.back());
    sim_robot.run_for(0.5);  // let the scene come to rest before judging it
    ep.report = evaluate(world, ep.task, start_pose);
    ep.success = ep.report.success;
    ep.meta = task_json(ep.task, scene_seed);
    ep.meta["success"] = ep.success;
    ep.meta["length"] = ep.length;
    ep.meta["perturbed_steps"] = ep.perturbed_steps;
    ep.meta["plan_steps"] = plan.steps.size();
    ep.meta["demonstrator"] = to_string(options.demonstrator);
    ep.meta["demonstrator_steps"] = dense.size();
    ep.meta["track_scale"] = ep.track_scale;
    ep.meta["plan_source"] = ep.plan_source;
    ep.meta["final_error"] = {{"joint", ep.report.joint_error},
                              {"position", ep.report.position_error},
                              {"rotation", ep.report.rotation_error}};
    if (!plan.message.empty()) ep.meta["plan_message"] = plan.message;
    return ep;
  }
}

}  // namespace t2a::sim::dataset
