// The Spot adapter's soak: many short emulated episodes (emulated_episode.hpp), each with one fault injected at a
// random moment, and for each what a Spot owner needs to know afterwards: did the episode end with a status that
// names the cause, did the arm stop, was the lease returned, and how many motion commands reached the robot after
// the fault had shown itself to the adapter (SpotEmulatorStats::motion_commands_after_fault). t2a-spot-soak runs it.
#pragma once

#include "emulated_episode.hpp"

#include <string>
#include <vector>

namespace t2a::spot_emulator {

enum class SoakFault {
  kNone,               // a clean episode
  kDroppedConnection,  // the server goes away (SpotEmulator::drop_connections)
  kLeaseTaken,         // another client takes the body lease
  kEStop,              // an E-Stop from the robot's own endpoint
  kStalledArm,         // arm commands accepted, no progress: STALLED
  kTimedOutCommand,    // arm commands the robot reports COMMAND_TIMED_OUT
  kCorruptJpeg,        // a colour image that is not a JPEG
  kMissingDepth,       // no depth source
  kNoPinhole,          // a colour source without a pinhole model
  kDepthSizeMismatch,  // depth of another size than colour
  kSlowImages,         // every image answer 1 s late (within the adapter's RPC deadline: not a fault it must stop on)
  kHungImages,         // image answers held back 60 s (past the deadline)
};
const std::vector<SoakFault>& all_soak_faults();
std::string to_string(SoakFault fault);

struct SoakEpisodeSpec {
  std::string task_path;  // a task file (drawer or door: the plan source is the emulator's exact tracks)
  SoakFault fault = SoakFault::kNone;
  // Injected this long after the capture of this control step; a negative step -k: once the emulator has taken k
  // arm commands, during the hand's visit to the capture pose (before the first control step).
  int fault_step = 0;
  double fault_delay_s = 0.0;  // (wall clock, on a thread of its own: during the command, the wait or the capture)
  unsigned seed = 0;           // the start jitter's
  int max_steps = 12;
};

struct SoakEpisodeReport {
  SoakEpisodeSpec spec;
  std::string status, message;  // the pipeline's (robot::to_string(EpisodeStatus)), with deactivate's errors
  bool fault_shown = false;     // the fault reached the adapter before the episode ended
  std::int64_t motion_commands = 0, motion_commands_after_fault = 0;
  bool arm_stopped = false;  // after the episode (after the robot's comms timeout for a dropped connection)
  std::string lease_holder;  // after the episode ("" returned)
  bool cause_named = false;  // the message names the fault (or the episode completed without one)
  double seconds = 0.0;
  // Every check a soak asks of one episode: a stopped arm, no motion command after a shown fault, a status naming a
  // shown fault, the lease returned (or, as it must be, still with whoever took it or with the lost connection).
  bool clean() const;
  std::string why_not_clean() const;  // "" when clean
};

SoakEpisodeReport run_soak_episode(const SoakEpisodeSpec& spec);

}  // namespace t2a::spot_emulator
