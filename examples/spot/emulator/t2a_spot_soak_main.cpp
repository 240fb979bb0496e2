// t2a-spot-soak: the Spot adapter's soak (soak.hpp). Many short episodes through t2a::spot::SpotRobot and the SDK
// against the Spot emulator, each with one fault (or none) drawn at random, injected at a random step and a random
// moment within it; then, over all of them, the motion commands that reached the robot after a fault had shown
// itself, and the episodes that ended without a stopped arm, a status naming the fault or the lease returned.
//   t2a-spot-soak --task examples/sim/tasks/drawer_open.json --task examples/sim/tasks/door_open.json --episodes 100
// One line per episode, a summary, and exit status 0 when every episode ended clean (1 otherwise). Not a CI job:
// 100 episodes take about ten minutes (plan source: the emulator's exact tracks, 12 steps each).
#include "emulator/soak.hpp"

#include <t2a_cli.hpp>

#include <nlohmann/json.hpp>

#include <cstdio>
#include <fstream>
#include <map>
#include <random>
#include <string>
#include <vector>

namespace {

namespace se = t2a::spot_emulator;

se::SoakFault parse_fault(const std::string& name) {
  for (se::SoakFault f : se::all_soak_faults()) {
    if (se::to_string(f) == name) return f;
  }
  std::string known;
  for (se::SoakFault f : se::all_soak_faults()) known += (known.empty() ? "" : ", ") + se::to_string(f);
  throw t2a::InvalidArgument("--fault " + name + ": not a fault (" + known + ")");
}

nlohmann::json to_json(const se::SoakEpisodeReport& r, int episode) {
  return {{"episode", episode},
          {"task", r.spec.task_path},
          {"fault", se::to_string(r.spec.fault)},
          {"fault_step", r.spec.fault_step},
          {"fault_delay_s", r.spec.fault_delay_s},
          {"seed", r.spec.seed},
          {"status", r.status},
          {"message", r.message},
          {"fault_shown", r.fault_shown},
          {"motion_commands", r.motion_commands},
          {"motion_commands_after_fault", r.motion_commands_after_fault},
          {"arm_stopped", r.arm_stopped},
          {"lease_holder", r.lease_holder},
          {"cause_named", r.cause_named},
          {"clean", r.clean()},
          {"why_not_clean", r.why_not_clean()},
          {"seconds", r.seconds}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"The Spot adapter's soak: emulated episodes with random faults at random moments.", "t2a-spot-soak"};
  std::vector<std::string> tasks, faults;
  int episodes = 100, max_steps = 12;
  unsigned seed = 0;
  std::string log_path;
  app.add_option("--task", tasks, "a task file, repeatable (episodes take them in turn)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--episodes", episodes, "how many")->check(CLI::Range(1, 100000))->capture_default_str();
  app.add_option("--seed", seed, "the soak's seed: faults, steps, moments and the start jitter")->capture_default_str();
  app.add_option("--max-steps", max_steps, "control steps per episode")
      ->check(CLI::Range(4, 200))
      ->capture_default_str();
  app.add_option("--fault", faults, "only these faults, repeatable (default: all of them, and none, in equal share)");
  app.add_option("--log", log_path, "one JSON line per episode");
  if (const int rc = t2a::cli::parse(app, argc, argv); rc >= 0) return rc;
  try {
    std::vector<se::SoakFault> pool;
    for (const std::string& f : faults) pool.push_back(parse_fault(f));
    if (pool.empty()) pool = se::all_soak_faults();
    std::ofstream log;
    if (!log_path.empty()) {
      log.open(log_path, std::ios::trunc);
      if (!log) throw t2a::IoError(log_path + ": cannot write");
    }
    std::mt19937 rng(seed);
    std::map<std::string, std::pair<int, int>> per_fault;  // fault -> (episodes, shown)
    int unclean = 0, shown = 0, not_stopped = 0, unnamed = 0;
    std::int64_t after_fault = 0;
    for (int k = 0; k < episodes; ++k) {
      se::SoakEpisodeSpec spec;
      spec.task_path = tasks[static_cast<size_t>(k) % tasks.size()];
      spec.fault = pool[std::uniform_int_distribution<size_t>(0, pool.size() - 1)(rng)];
      spec.max_steps = max_steps;
      // A third during the visit to the capture pose (its 22 commands), the rest in the control loop while it runs.
      const bool during_visit = std::uniform_int_distribution<int>(0, 2)(rng) == 0;
      spec.fault_step = during_visit ? -std::uniform_int_distribution<int>(1, 20)(rng)
                                     : std::uniform_int_distribution<int>(0, max_steps - 3)(rng);
      spec.fault_delay_s = std::uniform_real_distribution<double>(0.0, 0.3)(rng);
      spec.seed = static_cast<unsigned>(rng() & 0x7fffffff);
      const se::SoakEpisodeReport r = se::run_soak_episode(spec);
      std::printf("episode %3d  %-19s step %2d +%.2f s  %-12s %s%s  motion commands %lld (%lld after the fault)  %s\n",
                  k, se::to_string(spec.fault).c_str(), spec.fault_step, spec.fault_delay_s, r.status.c_str(),
                  r.fault_shown ? "shown" : "not shown", r.arm_stopped ? ", arm stopped" : ", ARM MOVING",
                  static_cast<long long>(r.motion_commands), static_cast<long long>(r.motion_commands_after_fault),
                  r.clean() ? "clean" : ("NOT CLEAN: " + r.why_not_clean()).c_str());
      std::printf("             %s\n", r.message.c_str());
      std::fflush(stdout);
      if (log) log << to_json(r, k).dump() << "\n" << std::flush;
      auto& pf = per_fault[se::to_string(spec.fault)];
      ++pf.first;
      pf.second += r.fault_shown;
      shown += r.fault_shown && spec.fault != se::SoakFault::kNone;
      unclean += !r.clean();
      not_stopped += !r.arm_stopped;
      unnamed += !r.cause_named;
      after_fault += r.motion_commands_after_fault;
    }
    std::printf("\nfault                 episodes  shown\n");
    for (const auto& [name, counts] : per_fault) {
      std::printf("%-21s %8d %6d\n", name.c_str(), counts.first, counts.second);
    }
    std::printf(
        "\nsoak: %d episodes, %d with a fault that showed; motion commands after a fault %lld; "
        "episodes without a stopped arm %d, without the fault named %d; not clean %d\n",
        episodes, shown, static_cast<long long>(after_fault), not_stopped, unnamed, unclean);
    return unclean == 0 ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "t2a-spot-soak: %s\n", e.what());
    return 1;
  }
}
