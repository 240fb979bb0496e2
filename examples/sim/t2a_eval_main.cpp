// t2a-eval: every task K times per mode, a success table by generalisation level (like the paper's Table 2)
// and the mean object error (t2a-eval --help lists the flags; every pipeline default is the main job's,
// pipeline::PipelineConfig::recommended()). Episode k of a task uses seed S + k (start-state jitter, sampler noise
// and variation; S = --first-seed), so runs are repeatable, and a second set of seeds (say --first-seed 100) can
// choose between models that the reported seeds 0..K-1 then measure. --delta scores the track model alone on the
// same episodes: Δ per sampler against two baselines (track_eval.hpp); with a refinement (--refine) each sampler's
// tracks are scored again after it.
#include <t2a_sim/cli.hpp>
#include <t2a_sim/episode.hpp>
#include <t2a_sim/track_eval.hpp>

#include <track2act/diffusion/samplers.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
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
    o.steps = static_cast<int>(t2a::cli::parse_int("--delta steps", item.substr(colon + 1), 1, 1000));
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
  CLI::App app{"Every task K times per mode: a success table by generalisation level and the mean object error.",
               "t2a-eval"};
  std::string dir = T2A_DEFAULT_TASK_DIR, policy_weights, actions_weights, json_path, delta;
  int episodes = 5;
  long first_seed = 0;
  bool skip_open_loop = false;
  t2a::sim::EpisodeFlags flags;
  app.add_option("--tasks", dir, "a folder of task files (*.json)")->check(CLI::ExistingDirectory);
  app.add_option("--episodes", episodes, "episodes per task and mode")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  app.add_option("--first-seed", first_seed, "episode k of every task uses seed S + k")
      ->check(CLI::Range(0L, (1L << 31) - 1 - 100000))
      ->capture_default_str();
  flags.add_to(app);
  app.add_option("--policy-weights", policy_weights, "the residual policy: its mode is run too")
      ->check(CLI::ExistingFile);
  app.add_option("--actions-weights", actions_weights, "the actions policy (the ablation): its mode is run too")
      ->check(CLI::ExistingFile);
  app.add_flag("--skip-open-loop", skip_open_loop, "only the policies' modes");
  app.add_option("--delta", delta,
                 "SAMPLER:STEPS[,...]: score the track model alone (Δ per sampler) instead of running episodes");
  app.add_option("--json", json_path, "every episode's record (or the Δ table) as JSON");
  if (const int rc = t2a::cli::parse(app, argc, argv, t2a::cli::pipeline_renames()); rc >= 0) return rc;
  try {
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(dir))
      if (e.path().extension() == ".json") files.push_back(e.path().string());
    std::sort(files.begin(), files.end());
    if (files.empty()) throw t2a::IoError(dir + ": no task files (*.json)");

    t2a::sim::EpisodeConfig base;
    const auto predictor = flags.apply(base, "t2a-eval");
    if (base.variation.any()) std::fprintf(stderr, "t2a-eval: variation %s\n", to_string(base.variation).c_str());
    if (!delta.empty()) {
      if (!predictor) throw t2a::InvalidArgument("--delta scores a track model: it needs --track-weights");
      return run_delta_eval(files, episodes, static_cast<unsigned>(first_seed), base.position_jitter, base.variation,
                            *predictor, delta, base.predict_options.samples, base.pipeline.refine_endpoints, json_path);
    }
    std::vector<std::pair<t2a::policy::ControlMode, std::unique_ptr<t2a::policy::ResidualPolicy>>> modes;
    if (!skip_open_loop) modes.emplace_back(t2a::policy::ControlMode::kOpenLoop, nullptr);
    const t2a::policy::ResidualPolicyOptions po = flags.compute.policy_options();
    if (!policy_weights.empty()) {
      t2a::sim::warn_if_untrained(policy_weights, "t2a-eval");
      modes.emplace_back(
          t2a::policy::ControlMode::kResidual,
          std::make_unique<t2a::policy::ResidualPolicy>(t2a::policy::ResidualPolicy::load(policy_weights, po)));
    }
    if (!actions_weights.empty()) {
      t2a::sim::warn_if_untrained(actions_weights, "t2a-eval");
      modes.emplace_back(
          t2a::policy::ControlMode::kActions,
          std::make_unique<t2a::policy::ResidualPolicy>(t2a::policy::ResidualPolicy::load(actions_weights, po)));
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
          c.pipeline.executor.mode = mode;
          c.policy = policy.get();
          c.seed = static_cast<unsigned>(first_seed) + static_cast<unsigned>(k);
          const auto out = t2a::sim::run_episode(task, c);
          const auto kind = task.scene.object(task.goal.object).kind;
          const double error = t2a::sim::is_articulated(kind) ? out.success.joint_error : out.success.position_error;
          Cell& cell = table[t2a::policy::to_string(mode)][task.level];
          ++cell.episodes;
          cell.successes += out.success.success ? 1 : 0;
          cell.error_sum += error;
          const bool free_object = !t2a::sim::is_articulated(kind);
          const double rotation_deg = out.success.rotation_error * 180.0 / M_PI;
          std::fprintf(stderr, "%-18s %-4s %-9s #%-3u %-8s %-15s error %.3f", task.name.c_str(), task.level.c_str(),
                       t2a::policy::to_string(mode), c.seed, out.success.success ? "success" : "fail",
                       t2a::robot::to_string(out.run.status), error);
          if (free_object) std::fprintf(stderr, " rotation %.1f deg", rotation_deg);
          std::fprintf(stderr, "\n");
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
          if (free_object) records.back()["rotation_error_deg"] = rotation_deg;
          if (out.tracks && !out.run.plan.empty()) {  // planned from tracks: what the plan's motions are
            const t2a::policy::MotionModelEvidence& m = out.motion_evidence;
            records.back()["motion"] = {{"model", t2a::policy::to_string(out.motion_model)}};
            if (m.tested) {
              records.back()["motion"].update({{"leaves_support", m.leaves_support},
                                               {"step", m.step},
                                               {"lift_m", m.lift},
                                               {"tilt_deg", m.tilt * 180.0 / M_PI},
                                               {"full_rms_px", m.full_rms_px},
                                               {"planar_rms_px", m.planar_rms_px},
                                               {"lowest_m", m.lowest}});
            }
          }
          if (out.alignment) {
            const t2a::predict::GoalAlignmentReport& g = *out.alignment;
            records.back()["alignment"] = {{"applied", g.applied},
                                           {"shift_px", g.shift_px},
                                           {"inliers", g.inliers},
                                           {"matches", g.matches},
                                           {"cells", g.cells},
                                           {"rms_px", g.rms_px},
                                           {"message", g.message},
                                           {"seconds", out.align_seconds},
                                           {"parallax_points", out.parallax_points},
                                           {"parallax_px", out.parallax_px}};
          }
        }
      }
    }
    std::printf("\nsuccess rate by level (%d episodes per task and mode, plans from %s, variation %s, %s grasp)\n",
                episodes, t2a::sim::to_string(base.plan_source), to_string(base.variation).c_str(),
                t2a::sim::to_string(base.grasp));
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
    std::printf("(error: metres for free objects and drawers, radians for doors and lids)\n");
    if (!json_path.empty()) {
      std::ofstream f(json_path);
      if (!f) throw t2a::IoError(json_path + ": cannot open for writing");
      f << records.dump(1) << "\n";
    }
    return 0;
  } catch (const t2a::Error& e) {
    std::fprintf(stderr, "t2a-eval: %s\n", e.what());
    return 1;
  }
}
