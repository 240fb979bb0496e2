// run_soak_episode (soak.hpp): one emulated episode with one fault injected from a thread of its own.
#include "soak.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <thread>
#include <utility>

namespace t2a::spot_emulator {

const std::vector<SoakFault>& all_soak_faults() {
  static const std::vector<SoakFault> faults = {
      SoakFault::kNone,       SoakFault::kDroppedConnection, SoakFault::kLeaseTaken,  SoakFault::kEStop,
      SoakFault::kStalledArm, SoakFault::kTimedOutCommand,   SoakFault::kCorruptJpeg, SoakFault::kMissingDepth,
      SoakFault::kNoPinhole,  SoakFault::kDepthSizeMismatch, SoakFault::kSlowImages,  SoakFault::kHungImages};
  return faults;
}

std::string to_string(SoakFault fault) {
  switch (fault) {
    case SoakFault::kNone: return "none";
    case SoakFault::kDroppedConnection: return "dropped_connection";
    case SoakFault::kLeaseTaken: return "lease_taken";
    case SoakFault::kEStop: return "estop";
    case SoakFault::kStalledArm: return "stalled_arm";
    case SoakFault::kTimedOutCommand: return "timed_out_command";
    case SoakFault::kCorruptJpeg: return "corrupt_jpeg";
    case SoakFault::kMissingDepth: return "missing_depth";
    case SoakFault::kNoPinhole: return "no_pinhole";
    case SoakFault::kDepthSizeMismatch: return "depth_size_mismatch";
    case SoakFault::kSlowImages: return "slow_images";
    case SoakFault::kHungImages: return "hung_images";
  }
  return "unknown";
}

namespace {

void inject(SpotEmulator& emulator, SoakFault fault) {
  switch (fault) {
    case SoakFault::kNone: break;
    case SoakFault::kDroppedConnection: emulator.drop_connections(); break;
    case SoakFault::kLeaseTaken: emulator.take_lease_elsewhere(); break;
    case SoakFault::kEStop: emulator.set_estop(true); break;
    case SoakFault::kStalledArm: emulator.stall_arm(true); break;
    case SoakFault::kTimedOutCommand: emulator.time_out_arm(true); break;
    case SoakFault::kCorruptJpeg: emulator.set_image_fault(ImageFault::kCorruptJpeg); break;
    case SoakFault::kMissingDepth: emulator.set_image_fault(ImageFault::kMissingDepth); break;
    case SoakFault::kNoPinhole: emulator.set_image_fault(ImageFault::kNoPinhole); break;
    case SoakFault::kDepthSizeMismatch: emulator.set_image_fault(ImageFault::kDepthSizeMismatch); break;
    case SoakFault::kSlowImages: emulator.delay_images(1.0); break;
    case SoakFault::kHungImages: emulator.delay_images(60.0); break;
  }
}

// Words of which the episode's message must hold one once the fault has shown itself: the SDK's or the adapter's
// name for it.
std::vector<std::string> cause_words(SoakFault fault) {
  switch (fault) {
    case SoakFault::kNone:
    case SoakFault::kSlowImages: return {};
    case SoakFault::kDroppedConnection: return {"UNAVAILABLE", "Unavailable", "unavailable", "connect", "Socket"};
    case SoakFault::kLeaseTaken: return {"lease", "STATUS_OLDER"};
    case SoakFault::kEStop: return {"E-stop", "ROBOT_FROZEN", "NOT_POWERED_ON", "motors are off", "stopped"};
    case SoakFault::kStalledArm: return {"STATUS_TRAJECTORY_STALLED"};
    case SoakFault::kTimedOutCommand: return {"STATUS_COMMAND_TIMED_OUT"};
    case SoakFault::kCorruptJpeg: return {"hand_color_image"};
    case SoakFault::kMissingDepth: return {"STATUS_UNKNOWN_CAMERA"};
    case SoakFault::kNoPinhole: return {"no pinhole camera model"};
    case SoakFault::kDepthSizeMismatch: return {"is not the size of the colour image"};
    case SoakFault::kHungImages: return {"GetImage"};
  }
  return {};
}

bool names_cause(const SoakEpisodeReport& r) {
  const std::vector<std::string> words = cause_words(r.spec.fault);
  if (words.empty() || !r.fault_shown) return true;
  return std::any_of(words.begin(), words.end(),
                     [&](const std::string& w) { return r.message.find(w) != std::string::npos; });
}

}  // namespace

bool SoakEpisodeReport::clean() const { return why_not_clean().empty(); }

std::string SoakEpisodeReport::why_not_clean() const {
  std::string why;
  const auto add = [&why](const std::string& w) { why += (why.empty() ? "" : "; ") + w; };
  if (!arm_stopped) add("the arm still moves");
  if (motion_commands_after_fault > 0) {
    add(std::to_string(motion_commands_after_fault) + " motion commands after the fault showed");
  }
  if (status.empty()) add("no status");
  if (!cause_named) add("the message does not name the fault");
  // A fault that did not show left a normal ending to check; one that showed must not read as completed.
  if (fault_shown && spec.fault != SoakFault::kNone && spec.fault != SoakFault::kSlowImages && status == "completed") {
    add("completed after the fault showed");
  }
  const bool lease_elsewhere = spec.fault == SoakFault::kLeaseTaken && fault_shown;
  const bool connection_lost = spec.fault == SoakFault::kDroppedConnection && fault_shown;
  if (lease_elsewhere && lease_holder != "tablet") add("the lease is with '" + lease_holder + "', not the tablet");
  if (!lease_elsewhere && !connection_lost && !lease_holder.empty()) add("the lease was not returned");
  return why;
}

SoakEpisodeReport run_soak_episode(const SoakEpisodeSpec& spec) {
  SoakEpisodeReport report;
  report.spec = spec;
  EmulatedEpisodeConfig e;
  e.episode.plan_source = sim::PlanSource::kOracleTracks;
  e.episode.pipeline.executor.max_steps = spec.max_steps;
  e.episode.seed = spec.seed;
  e.episode.position_jitter = 0.02;
  std::thread injector;
  std::atomic<bool> ended{false};
  e.on_step = [&](SpotEmulator& emulator, int step) {
    if (step != spec.fault_step || spec.fault == SoakFault::kNone || injector.joinable()) return;
    injector = std::thread([&emulator, &spec] {
      std::this_thread::sleep_for(std::chrono::duration<double>(spec.fault_delay_s));
      inject(emulator, spec.fault);
    });
  };
  if (spec.fault_step < 0 && spec.fault != SoakFault::kNone) {
    // During the visit to the capture pose: once the emulator has taken -fault_step arm commands.
    e.before_connect = [&](SpotEmulator& emulator) {
      injector = std::thread([&emulator, &spec, &ended] {
        while (!ended && emulator.stats().arm_commands < -spec.fault_step) {
          std::this_thread::sleep_for(std::chrono::milliseconds(5));
        }
        if (ended) return;
        std::this_thread::sleep_for(std::chrono::duration<double>(spec.fault_delay_s));
        inject(emulator, spec.fault);
      });
    };
  }
  e.after_episode = [&](SpotEmulator& emulator) {
    ended = true;
    if (injector.joinable()) injector.join();
    if (spec.fault == SoakFault::kDroppedConnection) {
      // The robot stops the arm once the lease holder has been silent for its comms timeout.
      std::this_thread::sleep_for(std::chrono::duration<double>(emulator.options().comms_timeout_s + 0.5));
    }
    report.arm_stopped = !emulator.arm_moving();
    report.lease_holder = emulator.lease_holder();
  };
  const auto t0 = std::chrono::steady_clock::now();
  const EmulatedEpisodeResult r = run_emulated_episode(sim::load_task(spec.task_path), e);
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  report.status = r.connect_error.empty() ? robot::to_string(r.pipeline.run.status) : "connect_error";
  report.message = r.connect_error.empty() ? r.pipeline.run.message : r.connect_error;
  report.fault_shown = r.emulator.fault_shown;
  report.motion_commands = r.emulator.motion_commands;
  report.motion_commands_after_fault = r.emulator.motion_commands_after_fault;
  report.cause_named = names_cause(report);
  return report;
}

}  // namespace t2a::spot_emulator
