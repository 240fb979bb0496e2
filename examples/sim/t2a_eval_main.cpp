// t2a-eval: every task K times per mode, a success table by generalisation level (like the paper's Table 2)
// and the mean object error.
//   t2a-eval [--tasks DIR] [--episodes K] [--track-weights M.safetensors | --oracle-tracks | --expert]
//            [--policy-weights R.safetensors] [--actions-weights A.safetensors] [--steps N] [--jitter M]
//            [--sampler ddpm|ddim|dpmpp] [--sampling-steps N] [--threads T] [--json OUT.json]
// Episode k of a task uses seed k (start-state jitter and sampler noise), so runs are repeatable.
#include <t2a_sim/cli.hpp>
#include <t2a_sim/episode.hpp>

#include <track2act/diffusion/samplers.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

const char* kUsage =
    "usage: t2a-eval [--tasks DIR] [--episodes K] [--track-weights M.safetensors | --oracle-tracks | --expert]\n"
    "                [--policy-weights R.safetensors] [--actions-weights A.safetensors] [--steps N] [--jitter M]\n"
    "                [--sampler ddpm|ddim|dpmpp] [--sampling-steps N] [--threads T] [--json OUT.json]\n";


struct Cell {
  int episodes = 0, successes = 0;
  double error_sum = 0.0;  // object error: m for free objects and drawers, rad for doors
};

}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::string> a;
  const std::vector<std::string> known = {"--tasks", "--episodes", "--track-weights", "--oracle-tracks", "--expert",
                                          "--policy-weights", "--actions-weights", "--steps", "--jitter",
                                          "--sampler", "--sampling-steps", "--threads", "--json"};
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    if (std::find(known.begin(), known.end(), k) == known.end()) {
      std::fprintf(stderr, "t2a-eval: unknown option '%s'\n%s", k.c_str(), kUsage);
      return 2;
    }
    if (k == "--oracle-tracks" || k == "--expert") {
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
    const int episodes = a.count("--episodes") ? static_cast<int>(t2a::sim::parse_int_flag("--episodes", a["--episodes"], 1, 100000)) : 5;
    const int threads = a.count("--threads") ? static_cast<int>(t2a::sim::parse_int_flag("--threads", a["--threads"], 0, 256)) : 0;

    t2a::sim::EpisodeConfig base;
    base.max_steps = a.count("--steps") ? static_cast<int>(t2a::sim::parse_int_flag("--steps", a["--steps"], 1, 10000)) : 50;
    base.position_jitter = 0.02;
    if (a.count("--jitter")) {
      char* end = nullptr;
      base.position_jitter = std::strtod(a["--jitter"].c_str(), &end);
      if (*end != '\0' || !(base.position_jitter >= 0.0 && base.position_jitter <= 0.1)) {
        throw t2a::InvalidArgument("--jitter must be metres in 0..0.1, got '" + a["--jitter"] + "'");
      }
    }
    const auto predictor = t2a::sim::choose_plan_source(a, base, threads, "t2a-eval");
    std::vector<std::pair<t2a::policy::ControlMode, std::unique_ptr<t2a::policy::ResidualPolicy>>> modes;
    modes.emplace_back(t2a::policy::ControlMode::kOpenLoop, nullptr);
    t2a::policy::ResidualPolicyOptions po;
    po.num_threads = threads;
    if (a.count("--policy-weights")) {
      t2a::sim::warn_if_untrained(a["--policy-weights"], "t2a-eval");
      modes.emplace_back(t2a::policy::ControlMode::kResidual, std::make_unique<t2a::policy::ResidualPolicy>(
                                                                   t2a::policy::ResidualPolicy::load(a["--policy-weights"], po)));
    }
    if (a.count("--actions-weights")) {
      t2a::sim::warn_if_untrained(a["--actions-weights"], "t2a-eval");
      modes.emplace_back(t2a::policy::ControlMode::kActions, std::make_unique<t2a::policy::ResidualPolicy>(
                                                                  t2a::policy::ResidualPolicy::load(a["--actions-weights"], po)));
    }

    const std::vector<std::string> levels = {"MG", "G", "CG", "TG"};
    std::map<std::string, std::map<std::string, Cell>> table;  // mode -> level -> cell
    nlohmann::json records = nlohmann::json::array();
    for (const auto& file : files) {
      const auto task = t2a::sim::load_task(file);
      for (const auto& [mode, policy] : modes) {
        for (int k = 0; k < episodes; ++k) {
          t2a::sim::EpisodeConfig c = base;
          c.mode = mode;
          c.policy = policy.get();
          c.seed = static_cast<unsigned>(k);
          const auto out = t2a::sim::run_episode(task, c);
          const auto kind = task.scene.object(task.goal.object).kind;
          const double error = t2a::sim::is_articulated(kind) ? out.success.joint_error : out.success.position_error;
          Cell& cell = table[t2a::policy::to_string(mode)][task.level];
          ++cell.episodes;
          cell.successes += out.success.success ? 1 : 0;
          cell.error_sum += error;
          std::fprintf(stderr, "%-18s %-4s %-9s #%-3d %-8s %-15s error %.3f\n", task.name.c_str(), task.level.c_str(),
                       t2a::policy::to_string(mode), k, out.success.success ? "success" : "fail",
                       t2a::robot::to_string(out.run.status), error);
          records.push_back({{"task", task.name}, {"level", task.level}, {"mode", t2a::policy::to_string(mode)},
                             {"seed", k}, {"success", out.success.success}, {"status", t2a::robot::to_string(out.run.status)},
                             {"message", out.run.message}, {"error", error}, {"plan_seconds", out.plan_seconds},
                             {"policy_seconds", out.policy_seconds}});
        }
      }
    }
    std::printf("\nsuccess rate by level (%d episodes per task and mode, plans from %s)\n", episodes,
                t2a::sim::to_string(base.plan_source));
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
