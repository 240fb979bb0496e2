// SpotEmulator: an emulated Spot with an arm, so that the Spot adapter (../spot_robot.hpp) and the whole pipeline can
// run through the unmodified Spot C++ SDK without a robot. It is a gRPC server with TLS on a loopback address. Its
// services are generated from the SDK's own .proto files (the SDK's bosdyn_api library): auth, directory, robot id,
// time sync, lease, E-Stop, power, robot state, image and robot command. The MuJoCo simulated robot of
// examples/sim stands behind it:
//   - "hand_color_image" is the image of a camera on the hand (hand_camera, the default; or the scene's fixed
//     camera), as JPEG; at capture_pose() the hand camera sees the scene as the scene camera does, and the goal
//     image is that view of the goal state;
//   - "hand_depth_in_hand_color_frame" is its depth, as RAW DEPTH_U16 with depth_scale 1000 (millimetres);
//   - Spot's body stands behind the table (body_in_sim()); the frame tree puts the camera's sensor frame, "hand" and
//     the wrist link "arm0.link_wr1" in "flat_body" (at the body), and "odom" and "vision" elsewhere; "hand" follows
//     Spot's convention on the simulated gripper (x out of the gripper, its approach; z the direction the jaws
//     close), 0.19557 m along the wrist's x axis;
//   - arm Cartesian commands in flat_body move the gripper along the commanded trajectory of the tool frame (the
//     command's wrist_tform_tool, by default the hand), and arm_cartesian_feedback reports their progress; a goal
//     that Spot's arm cannot take (SpotArmKinematics: out of reach, or only beyond a joint's limit) is accepted and
//     reported STALLED, as Spot does, and the gripper stays; the robot state reports the arm's six joint angles
//     (the inverse kinematics of the hand's pose);
//   - the claw gripper opens and closes the simulated fingers.
// Physics runs on the emulator's own thread in (scaled) real time. Every access to the simulation goes through
// that thread, which is also the only one that renders.
//
// What is not emulated: the legs, walking, and the arm's dynamics (the gripper moves as the simulated one does; the
// chain only decides what is reachable, checked at each command's goal, not along the way). A stand and the
// ready / stow positions take 0.6 s (scaled as the physics; their feedback says in progress until then), and the
// arm stays where it is. Body cameras, mobility,
// grasping APIs and the rest of the SDK's services are absent. A method injects each failure the adapter must survive:
// another client holding the lease, an E-Stop, an arm that stalls or whose commands time out, malformed images, a
// slow image service and a dropped connection; its stats count the motion commands received after a fault showed.
#pragma once

#include "t2a_sim/tasks.hpp"

#include <track2act/core/image.hpp>
#include <track2act/core/pose.hpp>
#include <track2act/core/tracks.hpp>
#include <track2act/core/types.hpp>

#include <cstdint>
#include <memory>
#include <optional>
#include <string>

namespace t2a::spot_emulator {

// Where the emulated Spot stands: its body (and flat_body: the body stands level) in the simulation's base frame,
// 0.2 m behind that frame's origin and 0.15 m above the table top, its front legs before the table's near edge
// (x = 0.2 m) and the front of its body over the table, so that the arm reaches the drawer's and the door's handles
// with room to spare (chosen on the door, docs/results.md). Every pose the emulator reports or takes is in
// flat_body, so plans through it lie this far from the simulated robot's own.
Pose body_in_sim();

// The hand camera in the hand frame (camera frame: x right, y down, z forward). It sits on the jaws' side of the
// hand, 7 cm out along z and 3 cm forward, clear of the fingers, and looks 45 degrees off the hand's x axis towards
// its z axis; image x is the hand's -y. Spot's own hand camera looks along x: on this gripper that camera would have
// to be where SpotArm cannot take it to see the scene as the scene camera does (its wrist pitch beyond 1.8 rad).
Pose hand_to_camera();

struct SpotEmulatorOptions {
  // Not 127.0.0.1, "localhost" or "::1": for those exact names the SDK bypasses its proxy and looks for services at
  // fixed insecure ports instead. Every 127.x.y.z address is loopback on Linux.
  std::string host = "127.0.0.2";
  int port = 0;                                  // 0: a free port (SpotEmulator::port() says which)
  std::string certificate_pem, private_key_pem;  // the server's TLS certificate (chain) and key
  std::string username = "t2a", password = "emulated";
  double time_scale = 1.0;       // simulated seconds per wall-clock second
  double comms_timeout_s = 3.0;  // no RetainLease from the lease holder for this long: the arm stops
  int track_horizon = 8;         // states of the exact tracks (ground_truth_tracks)
  double position_jitter = 0.0;  // m: the start jitter of sim::run_episode, seeded by `seed`
  // The colour and depth images come from a camera riding on the hand (true) or from the scene's fixed camera.
  bool hand_camera = true;
  unsigned seed = 0;
};

// What GetImage does wrong (SpotEmulator::set_image_fault).
enum class ImageFault {
  kNone,
  kCorruptJpeg,        // the colour image is not a JPEG (its bytes cut to 64)
  kMissingDepth,       // the depth source answers STATUS_UNKNOWN_CAMERA, as for a camera the robot does not have
  kNoPinhole,          // the colour source has no pinhole model (as a fisheye camera)
  kDepthSizeMismatch,  // the depth image has half the colour image's columns and rows
};

// What the emulator has seen, for tests and the latency report.
struct SpotEmulatorStats {
  std::int64_t rpcs = 0;              // every RPC received
  std::int64_t images = 0;            // GetImage calls
  std::int64_t arm_commands = 0;      // arm Cartesian commands accepted
  std::int64_t refused_commands = 0;  // RobotCommand calls answered with an error status
  // Motion commands (arm Cartesian poses and gripper moves) received, accepted or refused; and of them, those
  // received after a fault had shown itself to the client: an image answer with the fault, a refused command or
  // lease retention (the SDK's keep-alive then drops the lease, and refuses the client's next command itself),
  // command feedback saying stalled, timed out or frozen, a dropped connection, an image answer held back past the
  // client's deadline. Stops, stows, sits and power-offs are the way out of a fault and are not counted.
  std::int64_t motion_commands = 0;
  std::int64_t motion_commands_after_fault = 0;
  bool fault_shown = false;
  // Arm poses that Spot's arm cannot take (SpotArmKinematics: out of reach or beyond a joint limit), and why the
  // last of them could not be taken.
  std::int64_t unreachable_commands = 0;
  std::string last_unreachable;
  bool arm_stopped_by_comms_loss = false;
  bool motors_cut_by_estop = false;
};

class SpotEmulator {
 public:
  // Builds the task's scene on the simulation thread (the start jittered as sim::run_episode does), renders the
  // goal image and starts the server. Throws t2a::Error when the server cannot listen or the scene cannot be built.
  SpotEmulator(const sim::TaskSpec& task, SpotEmulatorOptions options);
  ~SpotEmulator();
  SpotEmulator(const SpotEmulator&) = delete;
  SpotEmulator& operator=(const SpotEmulator&) = delete;

  const std::string& host() const;
  int port() const;
  const SpotEmulatorOptions& options() const;

  // The camera's image of the task's goal state (the pipeline's goal image).
  const io::Image& goal_image() const;
  // Where the emulated hand's jaws close (the gripper's pinch point): m along the hand frame's x axis, which is
  // Spot's approach axis (SpotRobotOptions::tool_reach for this robot).
  double tool_reach() const;
  // The hand's pose (flat_body) at which the hand camera sees the scene as the scene's camera does, so the view the
  // track model was trained on and the goal image's (SpotRobotOptions::capture_pose for this robot). SpotArm takes it
  // with every joint at least 0.35 rad inside its limits, and the straight path from the start there too.
  Pose capture_pose() const;
  // The simulator's exact tracks of `queries` from the start state to the goal state (an oracle track source), seen
  // by a camera at `camera` (flat_body), or where the camera was for the last image sent.
  Tracks ground_truth_tracks(const Points2f& queries, const std::optional<Pose>& camera = std::nullopt);
  // Lets the scene come to rest for 0.5 s of simulation, then judges the task as sim::run_episode does.
  sim::SuccessReport evaluate();
  // Spot's hand frame in flat_body (on the simulated gripper: x its approach axis, z its closing direction), and
  // whether an arm command still moves it.
  Pose hand_pose();
  bool arm_moving();
  SpotEmulatorStats stats() const;

  // ---- Failures to inject ----
  // Another client ("tablet") takes the body lease and keeps it: AcquireLease is refused, the adapter's commands
  // with the old lease are refused as STATUS_OLDER.
  void take_lease_elsewhere();
  // An E-Stop at CUT from an endpoint of the robot's own (as the tablet's stop button): the arm stops, the motors
  // lose power, commands are refused until released and powered on again.
  void set_estop(bool engaged);
  // Arm commands are accepted but the arm does not move; their feedback reports STALLED once their time is up.
  void stall_arm(bool stalled);
  // How GetImage answers from now on (ImageFault).
  void set_image_fault(ImageFault fault);
  // The depth source's depth_scale (raw units per metre, 100..10000; 1000 by default: millimetres), which its
  // DEPTH_U16 values then use.
  void set_depth_scale(double raw_per_metre);
  // Arm commands accepted from now on do not move the arm, and their feedback says STATUS_COMMAND_TIMED_OUT (as
  // for a command whose end time passed before the robot could carry it out).
  void time_out_arm(bool timed_out);
  // Every GetImage from now on answers `seconds` late (a slow service; longer than the client's RPC deadline: a hung
  // one), until it is set to 0 again. A held-back answer is cut short when the server stops.
  void delay_images(double seconds);
  // Whether a client holds the body lease (after a clean episode the adapter has returned it), and which ("" when
  // none; "tablet" after take_lease_elsewhere).
  bool lease_held() const;
  std::string lease_holder() const;
  // The server stops at once: every connection drops, new ones are refused. Without check-ins from the lease holder
  // the robot stops the arm after comms_timeout_s, as a real robot stops on a lost connection.
  void drop_connections();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// A certificate authority and a server certificate signed by it, for the names the SDK connects to
// (api.spot.robot, auth.spot.robot, id.spot.robot, *.spot.robot), made with the `openssl` command. The client loads
// `ca_pem` as its robot root certificate (SpotRobotOptions::root_certificate_pem).
struct TestCertificate {
  std::string ca_pem, server_pem, key_pem;
};
TestCertificate make_test_certificate();

}  // namespace t2a::spot_emulator
