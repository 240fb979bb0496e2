// t2a-run: one episode of the full pipeline on the simulated robot (t2a-run --help lists the flags; every pipeline
// default is the main job's, pipeline::PipelineConfig::recommended()). Prints success, the final object error
// against the goal, and where the log and images are.
#include <t2a_sim/cli.hpp>
#include <t2a_sim/episode.hpp>

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

int main(int argc, char** argv) {
  CLI::App app{"One episode of the full pipeline on the simulated robot; prints success and the object's error.",
               "t2a-run"};
  std::string task_file, policy_weights, mode, out_dir;
  bool frames = false;
  unsigned seed = 0;
  t2a::sim::EpisodeFlags flags;
  app.add_option("--task", task_file, "the task (examples/sim/tasks/*.json)")->required()->check(CLI::ExistingFile);
  flags.add_to(app);
  app.add_option("--policy-weights", policy_weights, "the residual (or actions) policy (safetensors)")
      ->check(CLI::ExistingFile);
  app.add_option("--mode", mode, "open-loop, residual or actions (default: the policy's mode, else open-loop)")
      ->check(CLI::IsMember({"open-loop", "residual", "actions"}));
  app.add_option("--seed", seed, "the episode's seed (start jitter, sampler, variation)")
      ->check(CLI::Range(0L, (1L << 31) - 1));
  app.add_option("--out", out_dir, "where to write the log and images (default: t2a-run-out/TASK)");
  app.add_flag("--frames", frames, "also every step's image under OUT/frames");
  if (const int rc = t2a::cli::parse(app, argc, argv, t2a::cli::pipeline_renames()); rc >= 0) return rc;
  try {
    const auto task = t2a::sim::load_task(task_file);
    t2a::sim::EpisodeConfig config;
    const auto predictor = flags.apply(config, "t2a-run");
    std::unique_ptr<t2a::policy::ResidualPolicy> policy;
    if (!policy_weights.empty()) {
      t2a::sim::warn_if_untrained(policy_weights, "t2a-run");
      policy = std::make_unique<t2a::policy::ResidualPolicy>(
          t2a::policy::ResidualPolicy::load(policy_weights, flags.compute.policy_options()));
      config.policy = policy.get();
    }
    auto& executor = config.pipeline.executor;
    executor.mode = !mode.empty() ? t2a::policy::control_mode_from_string(mode)
                    : policy      ? policy->mode()
                                  : t2a::policy::ControlMode::kOpenLoop;
    if (executor.mode != t2a::policy::ControlMode::kOpenLoop && !policy) {
      throw t2a::InvalidArgument(std::string("--mode ") + t2a::policy::to_string(executor.mode) +
                                 " needs --policy-weights");
    }
    config.seed = seed;
    config.out_dir = !out_dir.empty() ? out_dir : "t2a-run-out/" + task.name;
    config.save_frames = frames;

    const auto out = t2a::sim::run_episode(task, config);
    const auto& s = out.success;
    std::printf("task        %s (%s): %s\n", task.name.c_str(), task.level.c_str(), task.description.c_str());
    std::printf("plan        %s, %zu control steps%s%s\n", t2a::sim::to_string(config.plan_source), out.run.plan.size(),
                out.plan_message.empty() ? "" : "; ", out.plan_message.c_str());
    if (out.tracks && !out.run.plan.empty()) {
      std::printf("motion      %s", t2a::policy::to_string(out.motion_model));
      const t2a::policy::MotionModelEvidence& m = out.motion_evidence;
      if (m.tested) {
        std::printf(
            " (auto: %s; at step %d the full motion lifts the object %.1f cm and tilts it %.1f deg,\n"
            "            its lowest points %.1f cm above the table, its tracks %.2f px from it and %.2f px\n"
            "            from the planar refit)",
            m.leaves_support ? "it leaves the table" : "it stays on the table", m.step, 100.0 * m.lift,
            m.tilt * 180.0 / M_PI, 100.0 * m.lowest, m.full_rms_px, m.planar_rms_px);
      }
      std::printf("\n");
    }
    if (out.alignment)
      std::printf("alignment   %s (%.0f ms)\n", out.alignment->message.c_str(), 1e3 * out.align_seconds);
    if (out.parallax_points > 0)
      std::printf("parallax    %d object ends moved by %.2f px (median) to the start camera's view, planned again\n",
                  out.parallax_points, out.parallax_px);
    if (out.refinement) {  // what the goal-image refinement did to the tracks
      const t2a::predict::EndpointRefinementReport& f = *out.refinement;
      std::printf("refinement  %d points", f.considered);
      if (f.changed > 0) std::printf(" (%d that the tracks keep still where the goal shows a change)", f.changed);
      std::printf(": %d matched in the goal", f.refined);
      if (f.held_still > 0) std::printf(", %d held still (their place unchanged)", f.held_still);
      if (f.undecided > 0)
        std::printf(", %d undecided (unchanged, but the goal shows them at the model's end too)", f.undecided);
      std::printf("; %d group%s, %d end%s moved to a group's map\n", f.groups, f.groups == 1 ? "" : "s", f.propagated,
                  f.propagated == 1 ? "" : "s");
      if (f.still_threshold > 0.0 || f.changed_threshold > 0.0) {
        std::printf(
            "            the goal's gain %.3f %.3f %.3f, difference noise %.2f grey levels: still at most %.1f,\n"
            "            changed at least %.1f\n",
            f.gain[0], f.gain[1], f.gain[2], f.noise, f.still_threshold, f.changed_threshold);
      }
      for (const t2a::predict::RegionMotion& g : f.regions) {
        std::printf(
            "region      %d px at (%.0f, %.0f), %d unplaced points: shift (%.1f, %.1f) px, turn %.1f deg (squash "
            "%.2f), scale %.3f, cost %.2f (no motion %.2f): ",
            g.pixels, g.cx, g.cy, g.seeds, g.dx, g.dy, g.turn_deg, g.squash, g.scale, g.cost, g.still_cost);
        if (std::isfinite(g.rival_cost)) {
          std::printf("\n            rival at shift (%.1f, %.1f) px cost %.2f: ", g.rival_dx, g.rival_dy, g.rival_cost);
        }
        if (g.found) {
          std::printf("%d ends moved\n", g.points);
        } else {
          std::printf("not taken\n");
        }
      }
      for (const t2a::predict::StillRegion& g : f.still_regions) {
        std::printf(
            "still test  %d px at (%.0f, %.0f), %d undecided points: no motion costs %.2f, the model's shift (%.1f, "
            "%.1f) px %.2f: %s\n",
            g.pixels, g.cx, g.cy, g.seeds, g.still_cost, g.model_dx, g.model_dy, g.model_cost,
            g.held ? "held at their start" : "kept");
      }
    }
    if (config.grasp == t2a::sim::GraspModel::kContact) {
      std::printf("grasp       contact (at the centre of the object's footprint, carried %.0f cm above the table)\n",
                  100.0 * t2a::sim::kContactCarryHeight);
    }
    std::printf("mode        %s", t2a::policy::to_string(executor.mode));
    if (executor.mode == t2a::policy::ControlMode::kResidual && executor.residual_limits.any()) {
      std::printf(" (residual translation at most %s)", t2a::cli::describe(executor.residual_limits).c_str());
    }
    std::printf("\n");
    std::printf("episode     %s: %s\n", t2a::robot::to_string(out.run.status), out.run.message.c_str());
    std::printf("timing      planning %.2f s, policy %.2f s over %zu steps\n", out.plan_seconds, out.policy_seconds,
                out.run.steps.size());
    std::printf("object      %s\n", t2a::sim::describe(s, task).c_str());
    std::printf("success     %s\n", s.success ? "yes" : "no");
    std::printf("wrote       %s/ (log.jsonl, start.png, goal.png, final.png%s%s)\n", config.out_dir.c_str(),
                out.tracks ? ", tracks.json, tracks.png" : "", config.save_frames ? ", frames/" : "");
    return s.success ? 0 : 3;
  } catch (const t2a::Error& e) {
    std::fprintf(stderr, "t2a-run: %s\n", e.what());
    return 1;
  }
}
