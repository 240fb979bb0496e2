// t2a-run: one episode of the full pipeline on the simulated robot.
//   t2a-run --task TASK.json [--track-weights M.safetensors | --oracle-tracks | --expert]
//           [--policy-weights R.safetensors] [--mode open-loop|residual|actions] [--steps N] [--seed S]
//           [--jitter M] [--sampler ddpm|ddim|dpmpp] [--sampling-steps N] [--track-samples K]
//           [--queries grid|change] [--threads T] [--planar-motion]
//           [--refine-endpoints | --refine-groups | --refine-changes]
//           [--align-goal] [--max-residual-cm X] [--out DIR] [--frames]
// Prints success, the final object error against the goal, and where the log and images are.
#include <t2a_sim/cli.hpp>
#include <t2a_sim/episode.hpp>

#include <track2act/diffusion/samplers.hpp>

#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>

namespace {

const char* kUsage =
    "usage: t2a-run --task TASK.json [--track-weights M.safetensors | --oracle-tracks | --expert]\n"
    "               [--policy-weights R.safetensors] [--mode open-loop|residual|actions] [--steps N] [--seed S]\n"
    "               [--jitter M] [--sampler ddpm|ddim|dpmpp] [--sampling-steps N] [--track-samples K]\n"
    "               [--queries grid|change] [--threads T] [--precision fp32|bf16|auto] [--planar-motion]\n"
    "               [--refine-endpoints | --refine-groups | --refine-changes] [--max-residual-cm X] [--out DIR]\n"
    "               [--frames] [--align-goal] [--vary SPEC (t2a-eval --help lists the factors)]\n"
    "--track-samples K: the plan's tracks are the per-coordinate median of K samples (default 1)\n"
    "--max-residual-cm X|X,Y,Z: residual translations longer than X cm are shortened to X, in every phase or\n"
    "                   by phase (pre-grasp, grasp, move; \"none\": no limit); default none\n"
    "--precision: the networks' products in fp32 (default, the reference) or bf16 (AVX512_BF16; auto: where present)\n"
    "--planar-motion: the plan keeps the object on the table (only the horizontal part of each motion, turns about\n"
    "                 the vertical)\n"
    "--refine-endpoints: where the track model moves a point, its track's end goes to the best match of its patch\n"
    "                    in the goal image (predict/endpoint_refinement.hpp)\n"
    "--refine-groups: --refine-endpoints with patches turned by up to 45 degrees, and each object's matched points\n"
    "                 lending their image motion (an affine map) to its other moving points\n"
    "--refine-changes: --refine-groups, and where the goal image shows a point's place unchanged the point stays;\n"
    "                  where it shows it changed the point is looked for even if the model keeps it still\n"
    "--align-goal: the goal image is first registered onto the start's view of the still scene, in case the camera\n"
    "             moved between them (its motion measured from the two images and the start's depth;\n"
    "             predict/goal_alignment.hpp); where it did not move, the goal is used as it is\n";
}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::string> a;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    if (k == "--oracle-tracks" || k == "--expert" || k == "--frames" || k == "--planar-motion" ||
        k == "--refine-endpoints" || k == "--refine-groups" || k == "--refine-changes" || k == "--align-goal") {
      a[k] = "1";
    } else if (k.rfind("--", 0) == 0 && i + 1 < argc) {
      a[k] = argv[++i];
    } else {
      std::fprintf(stderr, "t2a-run: unexpected argument '%s'\n%s", k.c_str(), kUsage);
      return 2;
    }
  }
  static const char* known[] = {"--task",
                                "--track-weights",
                                "--oracle-tracks",
                                "--expert",
                                "--policy-weights",
                                "--mode",
                                "--steps",
                                "--seed",
                                "--jitter",
                                "--sampler",
                                "--sampling-steps",
                                "--queries",
                                "--threads",
                                "--out",
                                "--frames",
                                "--track-samples",
                                "--precision",
                                "--planar-motion",
                                "--refine-endpoints",
                                "--refine-groups",
                                "--refine-changes",
                                "--max-residual-cm",
                                "--vary",
                                "--align-goal"};
  for (const auto& [k, v] : a) {
    bool ok = false;
    for (const char* n : known) ok = ok || k == n;
    if (!ok) {
      std::fprintf(stderr, "t2a-run: unknown option '%s'\n%s", k.c_str(), kUsage);
      return 2;
    }
  }
  if (!a.count("--task")) {
    std::fprintf(stderr, "t2a-run: --task is required\n%s", kUsage);
    return 2;
  }
  try {
    const auto task = t2a::sim::load_task(a["--task"]);
    t2a::sim::EpisodeConfig config;
    const int threads =
        a.count("--threads") ? static_cast<int>(t2a::sim::parse_int_flag("--threads", a["--threads"], 0, 256)) : 0;
    const auto predictor = t2a::sim::choose_plan_source(a, config, threads, "t2a-run");
    t2a::sim::residual_limit_flag(a, config);
    t2a::sim::variation_flag(a, config);
    std::unique_ptr<t2a::policy::ResidualPolicy> policy;
    if (a.count("--policy-weights")) {
      t2a::policy::ResidualPolicyOptions po;
      po.num_threads = threads;
      po.precision = t2a::sim::precision_flag(a);
      t2a::sim::warn_if_untrained(a["--policy-weights"], "t2a-run");
      policy =
          std::make_unique<t2a::policy::ResidualPolicy>(t2a::policy::ResidualPolicy::load(a["--policy-weights"], po));
      config.policy = policy.get();
    }
    config.mode = a.count("--mode") ? t2a::policy::control_mode_from_string(a["--mode"])
                  : policy          ? policy->mode()
                                    : t2a::policy::ControlMode::kOpenLoop;
    if (config.mode != t2a::policy::ControlMode::kOpenLoop && !policy) {
      throw t2a::InvalidArgument(std::string("--mode ") + t2a::policy::to_string(config.mode) +
                                 " needs --policy-weights");
    }
    config.max_steps =
        a.count("--steps") ? static_cast<int>(t2a::sim::parse_int_flag("--steps", a["--steps"], 1, 10000)) : 50;
    config.seed =
        a.count("--seed") ? static_cast<unsigned>(t2a::sim::parse_int_flag("--seed", a["--seed"], 0, 1L << 31)) : 0;
    if (a.count("--jitter")) {
      char* end = nullptr;
      config.position_jitter = std::strtod(a["--jitter"].c_str(), &end);
      if (*end != '\0' || !(config.position_jitter >= 0.0 && config.position_jitter <= 0.1)) {
        throw t2a::InvalidArgument("--jitter must be metres in 0..0.1, got '" + a["--jitter"] + "'");
      }
    }
    config.out_dir = a.count("--out") ? a["--out"] : "t2a-run-out/" + task.name;
    config.save_frames = a.count("--frames") > 0;

    const auto out = t2a::sim::run_episode(task, config);
    const auto& s = out.success;
    std::printf("task        %s (%s): %s\n", task.name.c_str(), task.level.c_str(), task.description.c_str());
    std::printf("plan        %s, %zu control steps%s%s\n", t2a::sim::to_string(config.plan_source), out.run.plan.size(),
                out.plan_message.empty() ? "" : "; ", out.plan_message.c_str());
    if (out.alignment)
      std::printf("alignment   %s (%.0f ms)\n", out.alignment->message.c_str(), 1e3 * out.align_seconds);
    if (out.refinement) {  // what the goal-image refinement did to the tracks
      const t2a::predict::EndpointRefinementReport& f = *out.refinement;
      std::printf("refinement  %d points", f.considered);
      if (f.changed > 0) std::printf(" (%d that the tracks keep still where the goal shows a change)", f.changed);
      std::printf(": %d matched in the goal", f.refined);
      if (f.held_still > 0) std::printf(", %d held still (their place unchanged)", f.held_still);
      std::printf("; %d group%s, %d end%s moved to a group's map\n", f.groups, f.groups == 1 ? "" : "s", f.propagated,
                  f.propagated == 1 ? "" : "s");
      if (f.still_threshold > 0.0 || f.changed_threshold > 0.0) {
        std::printf(
            "            the goal's gain %.3f %.3f %.3f, difference noise %.2f grey levels: still at most %.1f,\n"
            "            changed at least %.1f\n",
            f.gain[0], f.gain[1], f.gain[2], f.noise, f.still_threshold, f.changed_threshold);
      }
    }
    std::printf("mode        %s", t2a::policy::to_string(config.mode));
    if (config.mode == t2a::policy::ControlMode::kResidual && config.residual_limits.any()) {
      std::printf(" (residual translation at most %s)", t2a::sim::describe(config.residual_limits).c_str());
    }
    std::printf("\n");
    std::printf("episode     %s: %s\n", t2a::robot::to_string(out.run.status), out.run.message.c_str());
    std::printf("timing      planning %.2f s, policy %.2f s over %zu steps\n", out.plan_seconds, out.policy_seconds,
                out.run.steps.size());
    if (task.scene.object(task.goal.object).kind == t2a::sim::ObjectKind::kDrawer ||
        task.scene.object(task.goal.object).kind == t2a::sim::ObjectKind::kDoor) {
      std::printf("object      joint error %.3f (tolerance %.3f)\n", s.joint_error, task.success.joint_tolerance);
    } else {
      std::printf("object      position error %.3f m (tolerance %.3f), yaw error %.1f deg (tolerance %.1f)\n",
                  s.position_error, task.success.position_tolerance, s.yaw_error * 180 / M_PI,
                  task.success.yaw_tolerance * 180 / M_PI);
    }
    std::printf("success     %s\n", s.success ? "yes" : "no");
    std::printf("wrote       %s/ (log.jsonl, start.png, goal.png, final.png%s%s)\n", config.out_dir.c_str(),
                out.tracks ? ", tracks.json, tracks.png" : "", config.save_frames ? ", frames/" : "");
    return s.success ? 0 : 3;
  } catch (const t2a::Error& e) {
    std::fprintf(stderr, "t2a-run: %s\n", e.what());
    return 1;
  }
}
