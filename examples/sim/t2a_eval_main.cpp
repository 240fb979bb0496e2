// t2a-eval: every task K times per mode, a success table by generalisation level (like the paper's Table 2)
// and the mean object error.
//   t2a-eval [--tasks DIR] [--episodes K] [--track-weights M.safetensors | --oracle-tracks | --expert]
//            [--policy-weights R.safetensors] [--actions-weights A.safetensors] [--steps N] [--jitter M]
//            [--sampler ddpm|ddim|dpmpp] [--sampling-steps N] [--track-samples K] [--queries grid|change]
//            [--threads T] [--max-residual-cm X] [--skip-open-loop] [--first-seed S] [--json OUT.json]
//   t2a-eval --track-weights M.safetensors --delta ddpm:250,ddim:20,dpmpp:10 [--track-samples K] [--tasks DIR] ...
// --skip-open-loop: only the policy modes (open loop runs by default).
// Episode k of a task uses seed S + k (start-state jitter and sampler noise; S = --first-seed, default 0), so runs
// are repeatable, and a second set of seeds (say --first-seed 100) can choose between models that the reported
// seeds 0..K-1 then measure.
// --delta scores the track model alone on the same episodes: Δ per sampler against two baselines (track_eval.hpp);
// with --refine-endpoints, --refine-groups or --refine-changes each sampler's tracks are scored again after that
// refinement.
#include <t2a_sim/cli.hpp>
#include <t2a_sim/episode.hpp>
#include <t2a_sim/track_eval.hpp>

#include <track2act/diffusion/samplers.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

const char* kUsage =
    "usage: t2a-eval [--tasks DIR] [--episodes K] [--track-weights M.safetensors | --oracle-tracks | --expert]\n"
    "                [--policy-weights R.safetensors] [--actions-weights A.safetensors] [--steps N] [--jitter M]\n"
    "                [--sampler ddpm|ddim|dpmpp] [--sampling-steps N] [--track-samples K] [--queries grid|change]\n"
    "                [--threads T] [--precision fp32|bf16|auto] [--planar-motion]\n"
    "                [--refine-endpoints | --refine-groups | --refine-changes]\n"
    "                [--align-goal] [--max-residual-cm X] [--skip-open-loop] [--first-seed S] [--vary SPEC]\n"
    "                [--json OUT.json]\n"
    "       t2a-eval --track-weights M.safetensors --delta SAMPLER:STEPS[,SAMPLER:STEPS...] [--track-samples K]\n"
    "                [--tasks DIR] [--episodes K] [--jitter M] [--threads T] [--precision P] [--json OUT.json]\n"
    "                [--refine-endpoints | --refine-groups | --refine-changes]  (each sampler's tracks scored refined\n"
    "                too, \"+ref\")\n"
    "--first-seed S: episode k of every task uses seed S + k (default 0)\n"
    "--help: this text and the --vary factors\n"
    "--max-residual-cm X|X,Y,Z: residual translations longer than X cm are shortened to X, in every phase or\n"
    "                   by phase (pre-grasp, grasp, move; \"none\": no limit); default none\n"
    "--track-samples K: tracks are the per-coordinate median of K samples (default 1)\n"
    "--precision: the networks' products in fp32 (default, the reference) or bf16 (AVX512_BF16; auto: where present)\n"
    "--planar-motion: plans keep the objects on the table (only the horizontal part of each motion, turns about\n"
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
struct Cell {
  int episodes = 0, successes = 0;
  double error_sum = 0.0;  // object error: m for free objects and drawers, rad for doors
};

const std::vector<std::string> kLevels = {"MG", "G", "CG", "TG"};

// "ddpm:250,ddim:20" -> sampler options (every entry needs its step count).
std::vector<t2a::diffusion::SamplerOptions> parse_sampler_list(const std::string& list) {
  std::vector<t2a::diffusion::SamplerOptions> out;
  size_t begin = 0;
  while (begin <= list.size()) {
    const size_t end = std::min(list.find(',', begin), list.size());
    const std::string item = list.substr(begin, end - begin);
    const size_t colon = item.find(':');
    if (colon == std::string::npos) {
      throw t2a::InvalidArgument("--delta: expected SAMPLER:STEPS (e.g. ddim:20), got '" + item + "'");
    }
    t2a::diffusion::SamplerOptions o;
    o.kind = t2a::diffusion::parse_sampler(item.substr(0, colon));
    o.steps = static_cast<int>(t2a::sim::parse_int_flag("--delta steps", item.substr(colon + 1), 1, 1000));
    out.push_back(o);
    begin = end + 1;
  }
  return out;
}

struct DeltaCell {
  int episodes = 0, with_moving = 0;
  double all = 0.0, moving = 0.0;
  void add(const t2a::sim::DeltaScore& s) {
    ++episodes;
    all += s.all;
    if (s.has_moving) {
      ++with_moving;
      moving += s.moving;
    }
  }
};

// The track model alone: Δ of every sampler and of the two baselines on each task's K episodes, by level.
int run_delta_eval(const std::vector<std::string>& files, int episodes, unsigned first_seed, double jitter,
                   const t2a::sim::Variation& variation, t2a::predict::TrackPredictor& predictor,
                   const std::string& samplers, int track_samples,
                   const std::optional<t2a::predict::EndpointRefinementOptions>& refine, const std::string& json_path) {
  namespace sim = t2a::sim;
  const auto options = parse_sampler_list(samplers);
  std::vector<std::string> methods = {"no motion", "linear to GT"};
  std::vector<std::string> sampler_methods, refined_methods;  // with --refine-*: each sampler's tracks refined too
  for (const auto& o : options) {
    sampler_methods.push_back(std::string(t2a::diffusion::sampler_name(o.kind)) + "-" + std::to_string(o.steps));
    methods.push_back(sampler_methods.back());
    if (refine) {
      refined_methods.push_back(sampler_methods.back() + "+ref");
      methods.push_back(refined_methods.back());
    }
  }
  std::map<std::string, std::map<std::string, DeltaCell>> table;  // method -> level -> cell
  std::map<std::string, double> seconds;
  nlohmann::json records = nlohmann::json::array();
  for (const auto& file : files) {
    const auto task = sim::load_task(file);
    for (int k = 0; k < episodes; ++k) {
      const unsigned seed = first_seed + static_cast<unsigned>(k);
      const auto sample = sim::track_eval_sample(task, seed, jitter, 8, variation);
      nlohmann::json rec = {{"task", task.name},
                            {"level", task.level},
                            {"seed", seed},
                            {"moving_points", sim::moving_points(sample.ground_truth).size()}};
      auto score = [&](const std::string& method, const t2a::Tracks& tracks) {
        const auto s = sim::delta_score(tracks, sample.ground_truth);
        table[method][task.level].add(s);
        table[method]["all"].add(s);
        rec[method] = {{"delta", s.all}, {"delta_moving", s.has_moving ? nlohmann::json(s.moving) : nlohmann::json()}};
        return s;
      };
      score(methods[0], sim::no_motion_tracks(sample.ground_truth));
      score(methods[1], sim::linear_to_final_tracks(sample.ground_truth));
      std::string line;
      for (size_t i = 0; i < options.size(); ++i) {
        t2a::predict::PredictOptions po;
        po.sampler = options[i];
        po.seed = seed;
        po.samples = track_samples;
        const auto t0 = std::chrono::steady_clock::now();
        const auto tracks = predictor.predict(sample.start_rgb, sample.goal_rgb, sample.query, po);
        seconds[sampler_methods[i]] += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        const auto s = score(sampler_methods[i], tracks);
        char buf[96];
        std::snprintf(buf, sizeof buf, "  %s %.3f (moving %.3f)", sampler_methods[i].c_str(), s.all, s.moving);
        line += buf;
        if (refine) {
          auto refined = tracks;
          t2a::predict::refine_endpoints(sample.start_rgb, sample.goal_rgb, refined, *refine);
          const auto r = score(refined_methods[i], refined);
          std::snprintf(buf, sizeof buf, "  refined %.3f (moving %.3f)", r.all, r.moving);
          line += buf;
        }
      }
      std::fprintf(stderr, "%-18s %-4s #%-3u%s\n", task.name.c_str(), task.level.c_str(), seed, line.c_str());
      records.push_back(rec);
    }
  }
  std::printf(
      "\ntrack metric Delta by level (%d episodes per task; all 400 grid points / the moving points only;\n"
      "128-px pixels; moving: true final displacement >= %.0f px)\n",
      episodes, static_cast<double>(sim::kMovingPx));
  std::printf("%-14s", "method");
  for (const auto& l : kLevels) std::printf(" %13s", l.c_str());
  std::printf(" %13s %10s\n", "all", "s/predict");
  for (const auto& m : methods) {
    std::printf("%-14s", m.c_str());
    for (const auto& l : kLevels) {
      const DeltaCell c = table[m][l];
      if (c.episodes == 0) {
        std::printf(" %13s", "-");
      } else {
        std::printf("  %.3f/%.3f", c.all / c.episodes, c.with_moving ? c.moving / c.with_moving : 0.0);
      }
    }
    const DeltaCell c = table[m]["all"];
    std::printf("  %.3f/%.3f", c.all / std::max(c.episodes, 1), c.with_moving ? c.moving / c.with_moving : 0.0);
    if (seconds.count(m)) std::printf(" %10.2f", seconds[m] / std::max(c.episodes, 1));
    std::printf("\n");
  }
  if (!json_path.empty()) {
    std::ofstream f(json_path);
    if (!f) throw t2a::IoError(json_path + ": cannot open for writing");
    f << records.dump(1) << "\n";
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::string> a;
  const std::vector<std::string> known = {"--tasks",
                                          "--episodes",
                                          "--track-weights",
                                          "--oracle-tracks",
                                          "--expert",
                                          "--policy-weights",
                                          "--actions-weights",
                                          "--steps",
                                          "--jitter",
                                          "--sampler",
                                          "--sampling-steps",
                                          "--queries",
                                          "--threads",
                                          "--json",
                                          "--delta",
                                          "--skip-open-loop",
                                          "--track-samples",
                                          "--precision",
                                          "--planar-motion",
                                          "--refine-endpoints",
                                          "--refine-groups",
                                          "--first-seed",
                                          "--max-residual-cm",
                                          "--refine-changes",
                                          "--vary",
                                          "--align-goal",
                                          "--help"};
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    if (std::find(known.begin(), known.end(), k) == known.end()) {
      std::fprintf(stderr, "t2a-eval: unknown option '%s'\n%s", k.c_str(), kUsage);
      return 2;
    }
    if (k == "--help") {
      std::printf("%s%s", kUsage, t2a::sim::variation_usage().c_str());
      return 0;
    }
    if (k == "--oracle-tracks" || k == "--expert" || k == "--skip-open-loop" || k == "--planar-motion" ||
        k == "--refine-endpoints" || k == "--refine-groups" || k == "--refine-changes" || k == "--align-goal") {
      a[k] = "1";
    } else if (i + 1 < argc) {
      a[k] = argv[++i];
    } else {
      std::fprintf(stderr, "t2a-eval: %s needs a value\n%s", k.c_str(), kUsage);
      return 2;
    }
  }
  try {
    const std::string dir = a.count("--tasks") ? a["--tasks"] : T2A_DEFAULT_TASK_DIR;
    if (!fs::is_directory(dir)) throw t2a::IoError(dir + ": not a folder of task files");
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(dir))
      if (e.path().extension() == ".json") files.push_back(e.path().string());
    std::sort(files.begin(), files.end());
    if (files.empty()) throw t2a::IoError(dir + ": no task files (*.json)");
    const int episodes = a.count("--episodes")
                             ? static_cast<int>(t2a::sim::parse_int_flag("--episodes", a["--episodes"], 1, 100000))
                             : 5;
    // Seeds up to 2^31 - 1 - episodes, so that the last one fits the simulator's unsigned seed.
    const unsigned first_seed = a.count("--first-seed")
                                    ? static_cast<unsigned>(t2a::sim::parse_int_flag("--first-seed", a["--first-seed"],
                                                                                     0, (1L << 31) - 1 - episodes))
                                    : 0U;
    const int threads =
        a.count("--threads") ? static_cast<int>(t2a::sim::parse_int_flag("--threads", a["--threads"], 0, 256)) : 0;

    t2a::sim::EpisodeConfig base;
    base.max_steps =
        a.count("--steps") ? static_cast<int>(t2a::sim::parse_int_flag("--steps", a["--steps"], 1, 10000)) : 50;
    base.position_jitter = 0.02;
    if (a.count("--jitter")) {
      char* end = nullptr;
      base.position_jitter = std::strtod(a["--jitter"].c_str(), &end);
      if (*end != '\0' || !(base.position_jitter >= 0.0 && base.position_jitter <= 0.1)) {
        throw t2a::InvalidArgument("--jitter must be metres in 0..0.1, got '" + a["--jitter"] + "'");
      }
    }
    const auto predictor = t2a::sim::choose_plan_source(a, base, threads, "t2a-eval");
    t2a::sim::residual_limit_flag(a, base);
    t2a::sim::variation_flag(a, base);
    if (base.variation.any()) std::fprintf(stderr, "t2a-eval: variation %s\n", to_string(base.variation).c_str());
    if (a.count("--delta")) {
      if (!predictor) throw t2a::InvalidArgument("--delta scores a track model: it needs --track-weights");
      return run_delta_eval(files, episodes, first_seed, base.position_jitter, base.variation, *predictor, a["--delta"],
                            base.predict_options.samples, base.refine_endpoints, a.count("--json") ? a["--json"] : "");
    }
    std::vector<std::pair<t2a::policy::ControlMode, std::unique_ptr<t2a::policy::ResidualPolicy>>> modes;
    if (!a.count("--skip-open-loop")) modes.emplace_back(t2a::policy::ControlMode::kOpenLoop, nullptr);
    t2a::policy::ResidualPolicyOptions po;
    po.num_threads = threads;
    po.precision = t2a::sim::precision_flag(a);
    if (a.count("--policy-weights")) {
      t2a::sim::warn_if_untrained(a["--policy-weights"], "t2a-eval");
      modes.emplace_back(
          t2a::policy::ControlMode::kResidual,
          std::make_unique<t2a::policy::ResidualPolicy>(t2a::policy::ResidualPolicy::load(a["--policy-weights"], po)));
    }
    if (a.count("--actions-weights")) {
      t2a::sim::warn_if_untrained(a["--actions-weights"], "t2a-eval");
      modes.emplace_back(
          t2a::policy::ControlMode::kActions,
          std::make_unique<t2a::policy::ResidualPolicy>(t2a::policy::ResidualPolicy::load(a["--actions-weights"], po)));
    }
    if (modes.empty()) {
      throw t2a::InvalidArgument("--skip-open-loop leaves no mode: give --policy-weights or --actions-weights");
    }

    const std::vector<std::string>& levels = kLevels;
    std::map<std::string, std::map<std::string, Cell>> table;  // mode -> level -> cell
    nlohmann::json records = nlohmann::json::array();
    for (const auto& file : files) {
      const auto task = t2a::sim::load_task(file);
      for (const auto& [mode, policy] : modes) {
        for (int k = 0; k < episodes; ++k) {
          t2a::sim::EpisodeConfig c = base;
          c.mode = mode;
          c.policy = policy.get();
          c.seed = first_seed + static_cast<unsigned>(k);
          const auto out = t2a::sim::run_episode(task, c);
          const auto kind = task.scene.object(task.goal.object).kind;
          const double error = t2a::sim::is_articulated(kind) ? out.success.joint_error : out.success.position_error;
          Cell& cell = table[t2a::policy::to_string(mode)][task.level];
          ++cell.episodes;
          cell.successes += out.success.success ? 1 : 0;
          cell.error_sum += error;
          std::fprintf(stderr, "%-18s %-4s %-9s #%-3u %-8s %-15s error %.3f\n", task.name.c_str(), task.level.c_str(),
                       t2a::policy::to_string(mode), c.seed, out.success.success ? "success" : "fail",
                       t2a::robot::to_string(out.run.status), error);
          records.push_back({{"task", task.name},
                             {"level", task.level},
                             {"mode", t2a::policy::to_string(mode)},
                             {"seed", c.seed},
                             {"success", out.success.success},
                             {"status", t2a::robot::to_string(out.run.status)},
                             {"message", out.run.message},
                             {"error", error},
                             {"plan_seconds", out.plan_seconds},
                             {"policy_seconds", out.policy_seconds}});
          if (out.alignment) {
            const t2a::predict::GoalAlignmentReport& g = *out.alignment;
            records.back()["alignment"] = {{"applied", g.applied}, {"shift_px", g.shift_px},
                                           {"inliers", g.inliers}, {"matches", g.matches},
                                           {"cells", g.cells},     {"rms_px", g.rms_px},
                                           {"message", g.message}, {"seconds", out.align_seconds}};
          }
        }
      }
    }
    std::printf("\nsuccess rate by level (%d episodes per task and mode, plans from %s, variation %s)\n", episodes,
                t2a::sim::to_string(base.plan_source), to_string(base.variation).c_str());
    std::printf("%-10s", "mode");
    for (const auto& l : levels) std::printf(" %12s", l.c_str());
    std::printf(" %12s %14s\n", "all", "mean error");
    for (const auto& [mode, policy] : modes) {
      const std::string m = t2a::policy::to_string(mode);
      std::printf("%-10s", m.c_str());
      Cell all;
      for (const auto& l : levels) {
        const Cell c = table[m][l];
        all.episodes += c.episodes, all.successes += c.successes, all.error_sum += c.error_sum;
        if (c.episodes == 0) {
          std::printf(" %12s", "-");
        } else {
          std::printf("  %3d%% (%2d/%-2d)", 100 * c.successes / c.episodes, c.successes, c.episodes);
        }
      }
      std::printf("  %3d%% (%d/%d) %12.3f\n", all.episodes ? 100 * all.successes / all.episodes : 0, all.successes,
                  all.episodes, all.episodes ? all.error_sum / all.episodes : 0.0);
    }
    std::printf("(error: metres for free objects and drawers, radians for doors)\n");
    if (a.count("--json")) {
      std::ofstream f(a["--json"]);
      if (!f) throw t2a::IoError(a["--json"] + ": cannot open for writing");
      f << records.dump(1) << "\n";
    }
    return 0;
  } catch (const t2a::Error& e) {
    std::fprintf(stderr, "t2a-eval: %s\n", e.what());
    return 1;
  }
}
