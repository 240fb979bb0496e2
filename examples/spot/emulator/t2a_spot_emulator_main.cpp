// t2a-spot-emulator: the Spot emulator (spot_emulator.hpp) as a server process of its own, so that t2a-spot runs
// against it exactly as against a robot: an address, a port, a root certificate and credentials.
//   t2a-spot-emulator TASK.json --ca-out CA.pem [--goal-out GOAL.png] [--host 127.0.0.2] [--port P]
//                     [--port-file F] [--client-flags-out F] [--fixed-camera] [--seed S] [--jitter M]
//                     [--time-scale X] [--seconds N]
// It makes a certificate authority and a server certificate (openssl), writes the authority's certificate to
// CA.pem for the client's --root-cert, serves until SIGINT or SIGTERM (or N seconds), then judges the task as the
// simulator does and prints "success yes|no". Credentials: BOSDYN_CLIENT_USERNAME / BOSDYN_CLIENT_PASSWORD when
// set (t2a-spot reads the same variables), else the emulator's defaults (t2a / emulated). It prints (and writes to
// --client-flags-out) the flags that t2a-spot needs for this scene: the hand camera's capture pose and where the
// residual policy's training frame (the simulator's base frame) lies in flat_body.
//   t2a-spot-emulator examples/sim/tasks/drawer_open.json --ca-out ca.pem --goal-out goal.png --port 50051 &
//   t2a-spot 127.0.0.2 --port 50051 --root-cert ca.pem --own-estop --goal goal.png --tool-reach 0.06
//       --track-weights models/track_small_mw4.safetensors --policy-weights models/residual_small_mw.safetensors
//       $(cat flags.txt)
// (one command, with --client-flags-out flags.txt).
#include "emulator/spot_emulator.hpp"
#include "pose_flag.hpp"

#include <t2a_cli.hpp>

#include <track2act/io/image.hpp>

#include "t2a_sim/variation.hpp"

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <thread>

namespace {

std::atomic<bool> g_quit{false};
extern "C" void on_signal(int) { g_quit = true; }

void write_text(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
  if (!out) throw t2a::IoError(path + ": cannot write");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"The Spot emulator as a server: t2a-spot connects to it as to a robot.", "t2a-spot-emulator"};
  std::string task_path, ca_out, goal_out, port_file, client_flags_out;
  bool fixed_camera = false;
  t2a::spot_emulator::SpotEmulatorOptions options;
  double seconds = 0.0;
  app.add_option("TASK", task_path, "the task file (examples/sim/tasks/*.json)")->required()->check(CLI::ExistingFile);
  app.add_option("--ca-out", ca_out, "where to write the certificate authority that t2a-spot --root-cert trusts")
      ->required();
  app.add_option("--goal-out", goal_out, "where to write the goal image, JPEG-coded as the hand camera sends it");
  app.add_option("--host", options.host, "the loopback address to listen on (not 127.0.0.1 or localhost)")
      ->capture_default_str();
  app.add_option("--port", options.port, "the port (0: a free one, printed and written to --port-file)")
      ->check(CLI::Range(0, 65535));
  app.add_option("--port-file", port_file, "where to write the port once the server listens");
  app.add_option("--client-flags-out", client_flags_out,
                 "where to write t2a-spot's --capture-pose and --corrector-base for this scene");
  app.add_flag("--fixed-camera", fixed_camera, "images from the scene's fixed camera, not from a camera on the hand");
  options.position_jitter = 0.02;  // t2a-run's and t2a-eval's --jitter
  app.add_option("--seed", options.seed, "the seed of the start's jitter");
  app.add_option("--jitter", options.position_jitter, "each object's start moved by up to this on each axis, m")
      ->check(CLI::Range(0.0, 0.1))
      ->capture_default_str();
  app.add_option("--time-scale", options.time_scale, "simulated seconds per wall-clock second")
      ->check(CLI::Range(0.1, 10.0))
      ->capture_default_str();
  app.add_option("--seconds", seconds, "stop after this long (0: at SIGINT or SIGTERM)")->check(CLI::Range(0.0, 1e6));
  if (const int rc = t2a::cli::parse(app, argc, argv); rc >= 0) return rc;
  try {
    if (options.host == "127.0.0.1" || options.host == "localhost" || options.host == "::1") {
      throw t2a::InvalidArgument("--host " + options.host +
                                 ": the SDK bypasses its proxy for that name; use another loopback address, "
                                 "e.g. 127.0.0.2");
    }
    if (const char* u = std::getenv("BOSDYN_CLIENT_USERNAME")) options.username = u;
    if (const char* p = std::getenv("BOSDYN_CLIENT_PASSWORD")) options.password = p;
    const t2a::sim::TaskSpec task = t2a::sim::load_task(task_path);
    const t2a::spot_emulator::TestCertificate cert = t2a::spot_emulator::make_test_certificate();
    options.certificate_pem = cert.server_pem;
    options.private_key_pem = cert.key_pem;
    write_text(ca_out, cert.ca_pem);
    options.hand_camera = !fixed_camera;
    t2a::spot_emulator::SpotEmulator emulator(task, options);
    const std::string client_flags =
        (fixed_camera ? std::string() : "--capture-pose " + t2a::spot::pose_flag_text(emulator.capture_pose()) + " ") +
        "--corrector-base " + t2a::spot::pose_flag_text(t2a::spot_emulator::body_in_sim().inverse());
    if (!client_flags_out.empty()) write_text(client_flags_out, client_flags + "\n");
    if (!goal_out.empty()) {
      t2a::io::Image goal = emulator.goal_image();
      t2a::sim::apply_jpeg(goal, 90);  // t2a-spot's colour images are JPEG at 90
      t2a::io::save_png(goal, goal_out);
    }
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    std::printf("task       %s (%s): %s\n", task.name.c_str(), task.level.c_str(), task.description.c_str());
    std::printf("listening  %s:%d (tool reach %.3f m along the hand's x axis)\n", emulator.host().c_str(),
                emulator.port(), emulator.tool_reach());
    std::printf("t2a-spot   %s\n", client_flags.c_str());
    std::fflush(stdout);
    if (!port_file.empty()) write_text(port_file, std::to_string(emulator.port()) + "\n");
    const auto t0 = std::chrono::steady_clock::now();
    while (!g_quit) {
      if (seconds > 0.0 && std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() >= seconds) {
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    const t2a::sim::SuccessReport success = emulator.evaluate();
    const t2a::spot_emulator::SpotEmulatorStats stats = emulator.stats();
    std::printf("emulator   %lld RPCs, %lld images, %lld arm commands, %lld refused; lease %s\n",
                static_cast<long long>(stats.rpcs), static_cast<long long>(stats.images),
                static_cast<long long>(stats.arm_commands), static_cast<long long>(stats.refused_commands),
                emulator.lease_held() ? "still held" : "free");
    std::printf("success    %s: %s\n", success.success ? "yes" : "no", t2a::sim::describe(success, task).c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "t2a-spot-emulator: %s\n", e.what());
    return 1;
  }
}
