// SpotRobot: track2act's RobotInterface over the Boston Dynamics Spot C++ SDK (compiled against spot-cpp-sdk
// 5.1.1 and tested through it against the Spot emulator, emulator/; not yet run on a robot, see README.md).
// Frames: the base is the gravity-aligned body frame ("flat_body" in the SDK), poses are Eigen::Isometry3d in
// metres; the end effector is the SDK's "hand" frame (the default ArmCartesianCommand tool frame), which approaches
// along its x axis and closes its jaws along z (tool_frame(): ToolFrame::approach_along_x); the camera is
// the hand colour camera's sensor frame (x right, y down, z forward). Depth arrives as uint16 aligned to the colour
// image and is converted with the source's depth_scale (raw / depth_scale = metres). The gripper opening fraction
// maps linearly to the claw angle.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/pose.hpp>
#include <track2act/geometry/camera.hpp>
#include <track2act/io/image.hpp>
#include <track2act/robot/robot_interface.hpp>

#include "openssl_at_exit.hpp"
#include "spot_arm_kinematics.hpp"

// Spot C++ SDK (https://github.com/boston-dynamics/spot-cpp-sdk, cpp/bosdyn/...).
#include <bosdyn/api/geometry.pb.h>
#include <bosdyn/api/image.pb.h>
#include <bosdyn/api/robot_command.pb.h>
#include "bosdyn/client/error_codes/rpc_error_code.h"
#include "bosdyn/client/estop/estop_client.h"
#include "bosdyn/client/estop/estop_endpoint.h"
#include "bosdyn/client/estop/estop_keepalive.h"
#include "bosdyn/client/image/image_client.h"
#include "bosdyn/client/lease/lease_client.h"
#include "bosdyn/client/lease/lease_keepalive.h"
#include "bosdyn/client/lease/lease_resources.h"
#include "bosdyn/client/robot_command/robot_command_builder.h"
#include "bosdyn/client/robot_command/robot_command_client.h"
#include "bosdyn/client/robot_command/robot_command_helpers.h"
#include "bosdyn/client/robot_state/robot_state_client.h"
#include "bosdyn/client/sdk/client_sdk.h"
#include "bosdyn/client/time_sync/time_sync_helpers.h"
#include "bosdyn/common/status.h"
#include "bosdyn/common/time.h"
#include "bosdyn/math/api_common_frames.h"
#include "bosdyn/math/frame_helpers.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

namespace t2a::spot {

// ---- Conversions (free functions, no robot needed) ----

// bosdyn::api::SE3Pose (position x,y,z; rotation quaternion x,y,z,w) -> Isometry3d. An all-zero quaternion (an unset
// proto field) reads as the identity rotation.
inline robot::Pose pose_from_proto(const ::bosdyn::api::SE3Pose& p) {
  Eigen::Quaterniond q(p.rotation().w(), p.rotation().x(), p.rotation().y(), p.rotation().z());
  robot::Pose out = robot::Pose::Identity();
  if (q.norm() > 1e-12) out.linear() = q.normalized().toRotationMatrix();
  out.translation() = Eigen::Vector3d(p.position().x(), p.position().y(), p.position().z());
  return out;
}

// Isometry3d -> bosdyn::api::SE3Pose (the rotation is re-normalised as a unit quaternion).
inline ::bosdyn::api::SE3Pose pose_to_proto(const robot::Pose& pose) {
  const Eigen::Quaterniond q = Eigen::Quaterniond(pose.linear()).normalized();
  ::bosdyn::api::SE3Pose p;
  p.mutable_position()->set_x(pose.translation().x());
  p.mutable_position()->set_y(pose.translation().y());
  p.mutable_position()->set_z(pose.translation().z());
  p.mutable_rotation()->set_w(q.w());
  p.mutable_rotation()->set_x(q.x());
  p.mutable_rotation()->set_y(q.y());
  p.mutable_rotation()->set_z(q.z());
  return p;
}

// a_tform_b from a frame tree snapshot (maps frame-b points to frame a); NotFoundError when either frame is missing.
// bosdyn/math/frame_helpers.h: bool get_a_tform_b(const FrameTreeSnapshot&, const std::string&, const std::string&,
// SE3Pose*).
inline robot::Pose a_tform_b(const ::bosdyn::api::FrameTreeSnapshot& snapshot, const std::string& frame_a,
                             const std::string& frame_b) {
  ::bosdyn::api::SE3Pose p;
  if (!::bosdyn::api::get_a_tform_b(snapshot, frame_a, frame_b, &p)) {
    throw NotFoundError("Spot: no transform " + frame_a + " <- " + frame_b + " in the frame tree snapshot");
  }
  return pose_from_proto(p);
}

// Pinhole intrinsics of an image source (ImageSource.pinhole.intrinsics: focal_length, principal_point, in pixels).
// FormatError when the source has no pinhole model (e.g. a fisheye body camera) or a non-positive focal length.
inline geometry::PinholeCamera intrinsics_from_source(const ::bosdyn::api::ImageSource& source) {
  if (!source.has_pinhole()) {
    throw FormatError("Spot: image source '" + source.name() + "' has no pinhole camera model");
  }
  const auto& k = source.pinhole().intrinsics();
  const geometry::PinholeCamera cam(k.focal_length().x(), k.focal_length().y(), k.principal_point().x(),
                                    k.principal_point().y());
  if (!cam.is_valid()) {
    throw FormatError("Spot: image source '" + source.name() +
                      "' has invalid intrinsics fx = " + std::to_string(cam.fx) + ", fy = " + std::to_string(cam.fy));
  }
  return cam;
}

// A colour image (JPEG, or RAW greyscale / RGB / RGBA 8-bit) -> 8-bit RGB. FormatError for anything else.
inline io::Image rgb_from_image(const ::bosdyn::api::Image& image, const std::string& source) {
  const std::string& data = image.data();
  const auto* bytes = reinterpret_cast<const std::uint8_t*>(data.data());
  if (image.format() == ::bosdyn::api::Image::FORMAT_JPEG) return io::decode_image(bytes, data.size(), 3, source);
  if (image.format() != ::bosdyn::api::Image::FORMAT_RAW) {
    throw FormatError("Spot: " + source + ": colour image format " + std::to_string(static_cast<int>(image.format())) +
                      " is neither JPEG nor RAW");
  }
  int channels = 0;
  switch (image.pixel_format()) {
    case ::bosdyn::api::Image::PIXEL_FORMAT_GREYSCALE_U8: channels = 1; break;
    case ::bosdyn::api::Image::PIXEL_FORMAT_RGB_U8: channels = 3; break;
    case ::bosdyn::api::Image::PIXEL_FORMAT_RGBA_U8: channels = 4; break;
    default:
      throw FormatError("Spot: " + source + ": RAW pixel format " +
                        std::to_string(static_cast<int>(image.pixel_format())) + " is not an 8-bit colour format");
  }
  const int w = image.cols(), h = image.rows();
  if (w <= 0 || h <= 0 || data.size() != static_cast<size_t>(w) * static_cast<size_t>(h) * channels) {
    throw FormatError("Spot: " + source + ": " + std::to_string(data.size()) + " bytes for a " + std::to_string(w) +
                      "x" + std::to_string(h) + "x" + std::to_string(channels) + " image");
  }
  io::Image rgb(w, h, 3);
  for (size_t i = 0, n = static_cast<size_t>(w) * h; i < n; ++i) {
    for (int c = 0; c < 3; ++c) rgb.pixels[3 * i + c] = bytes[i * channels + (channels == 1 ? 0 : c)];
  }
  return rgb;
}

// A depth ImageResponse (RAW, PIXEL_FORMAT_DEPTH_U16, little-endian) -> metres with the source's depth_scale
// (ImageSource.depth_scale = the raw value of one metre, so metres = raw / depth_scale); 0 stays "no reading".
inline robot::DepthImage depth_from_image_response(const ::bosdyn::api::ImageResponse& response) {
  const auto& image = response.shot().image();
  const std::string& source = response.source().name();
  if (image.format() != ::bosdyn::api::Image::FORMAT_RAW ||
      image.pixel_format() != ::bosdyn::api::Image::PIXEL_FORMAT_DEPTH_U16) {
    throw FormatError("Spot: " + source + ": depth must be RAW DEPTH_U16 (got format " +
                      std::to_string(static_cast<int>(image.format())) + ", pixel format " +
                      std::to_string(static_cast<int>(image.pixel_format())) + ")");
  }
  const int w = image.cols(), h = image.rows();
  const std::string& data = image.data();
  if (w <= 0 || h <= 0 || data.size() != static_cast<size_t>(w) * static_cast<size_t>(h) * 2) {
    throw FormatError("Spot: " + source + ": " + std::to_string(data.size()) + " bytes for a " + std::to_string(w) +
                      "x" + std::to_string(h) + " uint16 depth image");
  }
  const double scale = response.source().depth_scale();
  if (!(scale > 0.0) || !std::isfinite(scale)) {
    throw FormatError("Spot: " + source + ": depth_scale " + std::to_string(scale) + " is not positive");
  }
  io::Image16 raw(w, h, 1);
  const auto* b = reinterpret_cast<const std::uint8_t*>(data.data());
  for (size_t i = 0; i < raw.pixels.size(); ++i) {
    raw.pixels[i] = static_cast<std::uint16_t>(b[2 * i] | (b[2 * i + 1] << 8));
  }
  return robot::depth_from_u16(raw, 1.0 / scale);
}

// Claw gripper angle for an opening fraction: 0 (closed) -> 0 rad, 1 (open) -> open_angle (the SDK's
// ClawGripperOpenCommand uses -1.5708 rad, robot_command_builder.cpp); clamped to 0..1.
inline double claw_angle_from_opening(double opening, double open_angle) {
  return std::clamp(opening, 0.0, 1.0) * open_angle;
}

// Seconds -> the SDK's Duration (std::chrono::nanoseconds, bosdyn/common/time.h).
inline ::bosdyn::common::Duration to_sdk_duration(double seconds) {
  return std::chrono::duration_cast<::bosdyn::common::Duration>(std::chrono::duration<double>(seconds));
}

// What a failed SDK call was: talking to the robot, or a request the robot refused.
enum class SdkCall { kCommunication, kRequest };

// A non-OK SDK Status -> IoError (RPC / communication failures, and every kCommunication call) or InvalidArgument
// (a request the robot refused), with the SDK's message.
inline void check(const ::bosdyn::common::Status& status, const std::string& what,
                  SdkCall call = SdkCall::kCommunication) {
  if (status) return;
  const std::string message = "Spot: " + what + ": " + status.DebugString();
  if (call == SdkCall::kCommunication || status.Is<::bosdyn::client::RPCErrorCode>()) throw IoError(message);
  throw InvalidArgument(message);
}

// ---- The adapter ----

struct SpotRobotOptions {
  std::string address;               // robot IP or hostname
  std::string username, password;    // from_env(): BOSDYN_CLIENT_USERNAME / BOSDYN_CLIENT_PASSWORD
  int port = 0;                      // secure port; 0: the SDK's default (443)
  std::string root_certificate_pem;  // the robot's root CA (PEM); empty: the SDK's built-in Boston Dynamics root
  std::string client_name = "t2a-spot";
  std::string rgb_source = "hand_color_image";
  std::string depth_source = "hand_depth_in_hand_color_frame";    // depth registered to the colour camera
  std::string base_frame = ::bosdyn::api::kGravAlignedBodyFrame;  // "flat_body": the grav-aligned body frame
  std::string hand_frame = ::bosdyn::api::kHandFrame;             // "hand"
  double jpeg_quality = 90.0;                                     // percent, for the colour image
  bool own_estop = false;        // true: register this program as the robot's only E-Stop endpoint
  double estop_timeout_s = 9.0;  // own E-Stop: no check-in for this long -> the robot settles and cuts power
  bool take_lease = false;       // true: TakeLease (forcibly) instead of AcquireLease
  bool stand_and_ready = true;   // activate(): stand and unstow the arm to "ready"
  bool stow_on_deactivate = true;
  bool power_off_on_deactivate = true;  // safe power off (the robot sits first)
  double power_timeout_s = 60.0;
  double arm_timeout_s = 10.0;  // ready / stow moves
  double time_sync_timeout_s = 5.0;
  // Every RPC of the adapter's clients (the SDK's default is 30 s): a service that answers later than this (slow or
  // hung) is an error naming the call, not a control loop that waits half a minute for one image.
  double rpc_timeout_s = 5.0;
  double feedback_poll_s = 0.05;     // wait(): RobotCommandFeedback polling period
  double claw_open_angle = -1.5708;  // rad at opening 1 (the SDK's ClawGripperOpenCommand)
  // m from the hand frame's origin (just in front of the palm plate) to where the jaws close on an object, along the
  // hand's x axis: the tool point that the planner puts at the object.
  double tool_reach = 0.0;
  // rad: why_unreachable() takes a plan's pose as reachable only with every joint this far inside its limits, so that
  // the closed loop's corrections around the plan do not run the arm into a limit (on the emulated door, a plan just
  // inside the wrist roll's limit stalled once the residual policy corrected it).
  double reach_margin = 0.2;
  // The hand's pose in base_frame from which the hand camera (rgb_source rides on the hand) takes the pipeline's
  // start image: RobotInterface::capture_pose, which the executor moves to before o_0. The goal image must be taken
  // from this pose too (`t2a-spot ROBOT --capture-pose ...` moves there and captures). Choose it where the camera
  // sees the workspace as the track model's training camera saw its scenes. Unset: the start image is taken
  // wherever the hand is, and the pipeline treats the camera as fixed (the constructor says so on stderr).
  std::optional<robot::Pose> capture_pose;

  // Options for `address` with credentials from the environment (as the SDK's own examples expect).
  static SpotRobotOptions from_env(std::string address) {
    SpotRobotOptions o;
    o.address = std::move(address);
    if (const char* u = std::getenv("BOSDYN_CLIENT_USERNAME")) o.username = u;
    if (const char* p = std::getenv("BOSDYN_CLIENT_PASSWORD")) o.password = p;
    return o;
  }
};

class SpotRobot final : public robot::RobotInterface {
 public:
  // Connects, authenticates, creates the clients and starts time sync. Takes no lease and moves nothing.
  explicit SpotRobot(SpotRobotOptions options) : options_(std::move(options)) {
    skip_openssl_cleanup_at_exit();  // before the SDK opens its first TLS channel
    if (options_.address.empty()) throw InvalidArgument("SpotRobot: no robot address");
    if (!(options_.tool_reach >= 0.0 && options_.tool_reach <= 0.5)) {
      throw InvalidArgument("SpotRobot: tool_reach must be in [0, 0.5] m, not " + std::to_string(options_.tool_reach));
    }
    if (!(options_.reach_margin >= 0.0 && options_.reach_margin <= 0.5)) {
      throw InvalidArgument("SpotRobot: reach_margin must be in [0, 0.5] rad, not " +
                            std::to_string(options_.reach_margin));
    }
    if (!(options_.rpc_timeout_s >= 0.1 && options_.rpc_timeout_s <= 60.0)) {
      throw InvalidArgument("SpotRobot: rpc_timeout_s must be in [0.1, 60] s, not " +
                            std::to_string(options_.rpc_timeout_s));
    }
    if (options_.username.empty() || options_.password.empty()) {
      throw InvalidArgument("SpotRobot: no credentials; set BOSDYN_CLIENT_USERNAME and BOSDYN_CLIENT_PASSWORD");
    }
    if (options_.capture_pose && !t2a::is_rigid(*options_.capture_pose)) {
      throw InvalidArgument("SpotRobot: capture_pose must be a finite rigid transform");
    }
    if (!options_.capture_pose && options_.rgb_source.rfind("hand", 0) == 0) {
      std::fprintf(stderr,
                   "SpotRobot: %s rides on the hand and no capture_pose is set: the start image is taken wherever "
                   "the hand is, and a corrector trained on a fixed camera is given this moving camera's images\n",
                   options_.rgb_source.c_str());
    }
    // bosdyn/client/sdk/client_sdk.h: CreateStandardSDK, ClientSdk::CreateRobot -> Result<unique_ptr<Robot>>.
    sdk_ = ::bosdyn::client::CreateStandardSDK(options_.client_name);
    // client_sdk.h: LoadRobotCert(pem) replaces the root certificate robots made afterwards trust.
    if (!options_.root_certificate_pem.empty()) sdk_->LoadRobotCert(options_.root_certificate_pem);
    ::bosdyn::client::Result<std::unique_ptr<::bosdyn::client::Robot>> created = sdk_->CreateRobot(options_.address);
    check(created.status, "cannot create a robot for " + options_.address);
    robot_ = std::move(created.response);
    // robot.h: UpdateSecureChannelPort(port) applies to the channels made afterwards (all of them: none exist yet).
    if (options_.port > 0) robot_->UpdateSecureChannelPort(options_.port);
    // bosdyn/client/robot/robot.h: Robot::Authenticate(username, password) -> Status.
    check(robot_->Authenticate(options_.username, options_.password), "authentication failed");

    command_client_ = ensure_client<::bosdyn::client::RobotCommandClient>("robot command");  // robot_command_client.h
    image_client_ = ensure_client<::bosdyn::client::ImageClient>("image");                   // image/image_client.h
    state_client_ = ensure_client<::bosdyn::client::RobotStateClient>("robot state");        // robot_state_client.h
    lease_client_ = ensure_client<::bosdyn::client::LeaseClient>("lease");                   // lease/lease_client.h

    // robot.h: GetTimeSyncThread -> Result<shared_ptr<TimeSyncThread>> starts a new thread on every call (and
    // destroys the previous one with its endpoint), so it is called once and its endpoint given to the command
    // client; time_sync_helpers.h: TimeSyncThread::WaitForSync(Duration) -> bool, GetEndpoint().
    ::bosdyn::client::Result<std::shared_ptr<::bosdyn::client::TimeSyncThread>> thread = robot_->GetTimeSyncThread();
    check(thread.status, "cannot start time sync");
    time_sync_ = thread.response;
    if (!time_sync_->WaitForSync(to_sdk_duration(options_.time_sync_timeout_s))) {
      throw IoError("Spot: time sync not established within " + std::to_string(options_.time_sync_timeout_s) + " s");
    }
    command_client_->AddTimeSyncEndpoint(time_sync_->GetEndpoint());
  }

  ~SpotRobot() override {
    try {
      deactivate();
    } catch (...) {
      // Destructors must not throw; deactivate() already released what it could.
    }
  }
  SpotRobot(const SpotRobot&) = delete;
  SpotRobot& operator=(const SpotRobot&) = delete;

  const SpotRobotOptions& options() const { return options_; }
  ::bosdyn::client::Robot& sdk_robot() { return *robot_; }

  // E-Stop (own endpoint or a check that an external one allows motion), body lease with keep-alive, motor power,
  // then (stand_and_ready) stand and arm "ready". Anything that fails releases what was taken and throws.
  void activate() override {
    if (active_) return;
    try {
      if (options_.own_estop) start_own_estop();
      wait_until_not_estopped();
      take_body_lease();
      // robot.h: Robot::PowerOnMotors(Duration timeout, double update_frequency) -> Status (blocks).
      check(robot_->PowerOnMotors(to_sdk_duration(options_.power_timeout_s), 1.0), "cannot power on the motors");
      if (options_.stand_and_ready) {
        // robot_command_builder.h: ArmReadyCommand(const RobotCommand& build_on_command) -> Result<RobotCommand>,
        // StandCommand() -> RobotCommand; robot_command_helpers.h: BlockUntilArmArrives(client, int id, Duration).
        ::bosdyn::client::Result<::bosdyn::api::RobotCommand> ready =
            ::bosdyn::client::ArmReadyCommand(::bosdyn::client::StandCommand());
        check(ready.status, "cannot build the stand + arm ready command", SdkCall::kRequest);
        const std::uint32_t id = send(ready.response, "stand + arm ready");
        check(::bosdyn::client::BlockUntilArmArrives(*command_client_, static_cast<int>(id), arm_timeout()).status,
              "arm did not reach ready", SdkCall::kRequest);
      }
      std::lock_guard<std::mutex> lock(mutex_);
      active_ = true;
      stopped_.reset();
    } catch (...) {
      try {
        release_control();
      } catch (...) {
        // Keep the original failure; release_control() already did what it could.
      }
      throw;
    }
  }

  // Stops, stows the arm and powers off safely (as configured), then stops the keep-alives and returns the lease.
  // Everything is attempted; the first failure is thrown afterwards as IoError.
  void deactivate() override {
    if (!active_ && !lease_keepalive_ && !estop_keepalive_) return;
    std::string first_error;
    auto attempt = [&](auto&& step) {
      try {
        step();
      } catch (const std::exception& e) {
        if (first_error.empty()) first_error = e.what();
      }
    };
    if (active_) {
      attempt([&] { stop(); });
      if (options_.stow_on_deactivate) {
        attempt([&] {
          ::bosdyn::api::RobotCommand stow = ::bosdyn::client::ArmStowCommand();
          const std::uint32_t id = send(stow, "arm stow");
          check(::bosdyn::client::BlockUntilArmArrives(*command_client_, static_cast<int>(id), arm_timeout()).status,
                "arm did not stow", SdkCall::kRequest);
        });
      }
      if (options_.power_off_on_deactivate) {
        // robot.h: Robot::PowerOffMotors(bool cut_immediately, Duration timeout, double update_frequency).
        attempt([&] {
          check(robot_->PowerOffMotors(false, to_sdk_duration(options_.power_timeout_s), 1.0),
                "cannot power off safely");
        });
      }
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      active_ = false;
    }
    attempt([&] { release_control(); });
    if (!first_error.empty()) throw IoError(first_error);
  }

  bool is_active() const override {
    std::lock_guard<std::mutex> lock(mutex_);
    return active_;
  }

  // The hand frame approaches along x and its jaws close along z; the tool point is tool_reach along x.
  ToolFrame tool_frame() const override { return ToolFrame::approach_along_x(options_.tool_reach); }

  std::optional<robot::Pose> capture_pose() const override { return options_.capture_pose; }

  // SpotArm's kinematics (spot_arm_kinematics.hpp) from the body's pose at the last capture: out of reach, or only
  // beyond a joint's limit. The body is taken to stand where it stood (the adapter does not walk).
  std::optional<std::string> why_unreachable(const robot::Pose& hand_in_base) const override {
    robot::Pose body;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      body = body_in_base_;
    }
    const SpotArmKinematics::Solution s =
        SpotArmKinematics::inverse(body.inverse() * hand_in_base, SpotArmJoints{}, options_.reach_margin);
    if (s.joints) return std::nullopt;
    return "SpotArm: " + s.why_not;
  }

  // One GetImage call for colour + aligned depth, then one GetRobotState call for the hand pose and gripper.
  // camera_to_base comes from the image's own frame tree snapshot (at the image's acquisition time), ee_in_base
  // and the gripper from the latest robot state; timestamp is the image acquisition time on the robot's clock.
  robot::Observation capture() override {
    ::bosdyn::api::GetImageRequest request;
    ::bosdyn::api::ImageRequest* colour = request.add_image_requests();
    colour->set_image_source_name(options_.rgb_source);
    colour->set_quality_percent(options_.jpeg_quality);
    colour->set_image_format(::bosdyn::api::Image::FORMAT_JPEG);
    ::bosdyn::api::ImageRequest* depth = request.add_image_requests();
    depth->set_image_source_name(options_.depth_source);
    depth->set_image_format(::bosdyn::api::Image::FORMAT_RAW);
    // image_client.h: ImageClient::GetImage(GetImageRequest&) -> Result<GetImageResponse>.
    ::bosdyn::client::GetImageResultType images = image_client_->GetImage(request);
    check(images.status, "GetImage(" + options_.rgb_source + ", " + options_.depth_source + ") failed");
    const auto& responses = images.response.image_responses();
    if (responses.size() != 2) {
      throw IoError("Spot: GetImage returned " + std::to_string(responses.size()) + " images for 2 requests");
    }
    for (const auto& r : responses) {
      if (r.status() != ::bosdyn::api::ImageResponse::STATUS_OK) {
        throw IoError("Spot: image source '" + r.source().name() +
                      "': " + ::bosdyn::api::ImageResponse::Status_Name(r.status()));
      }
    }
    const ::bosdyn::api::ImageResponse& rgb_response = responses.Get(0);
    const ::bosdyn::api::ImageResponse& depth_response = responses.Get(1);

    robot::Observation obs;
    obs.rgb = rgb_from_image(rgb_response.shot().image(), options_.rgb_source);
    obs.depth = depth_from_image_response(depth_response);
    if (obs.depth.width != obs.rgb.width || obs.depth.height != obs.rgb.height) {
      throw FormatError("Spot: depth " + std::to_string(obs.depth.width) + "x" + std::to_string(obs.depth.height) +
                        " (" + options_.depth_source + ") is not the size of the colour image " +
                        std::to_string(obs.rgb.width) + "x" + std::to_string(obs.rgb.height) + " (" +
                        options_.rgb_source + ")");
    }
    obs.intrinsics = intrinsics_from_source(rgb_response.source());
    obs.camera_to_base = a_tform_b(rgb_response.shot().transforms_snapshot(), options_.base_frame,
                                   rgb_response.shot().frame_name_image_sensor());
    obs.timestamp =
        ::bosdyn::common::NsecToSec(::bosdyn::common::TimestampToNsec(rgb_response.shot().acquisition_time()));

    // robot_state_client.h: RobotStateClient::GetRobotState() -> Result<RobotStateResponse>.
    ::bosdyn::client::RobotStateResultType state = state_client_->GetRobotState();
    check(state.status, "GetRobotState failed");
    const auto& robot_state = state.response.robot_state();
    obs.ee_in_base =
        a_tform_b(robot_state.kinematic_state().transforms_snapshot(), options_.base_frame, options_.hand_frame);
    obs.gripper_opening = std::clamp(robot_state.manipulator_state().gripper_open_percentage() / 100.0, 0.0, 1.0);
    {
      const robot::Pose body = a_tform_b(robot_state.kinematic_state().transforms_snapshot(), options_.base_frame,
                                         ::bosdyn::api::kBodyFrame);
      std::lock_guard<std::mutex> lock(mutex_);
      body_in_base_ = body;
    }
    return obs;
  }

  // ArmCartesianCommand of the hand in the base frame, one trajectory point at `duration_s`; returns at once.
  robot::CommandId send_ee_pose(const robot::Pose& target_in_base, double duration_s) override {
    if (!is_active()) return robot::kNoCommand;
    if (!target_in_base.matrix().allFinite() || !(duration_s > 0.0) || !std::isfinite(duration_s)) {
      throw InvalidArgument("SpotRobot::send_ee_pose: the target must be finite and the duration positive");
    }
    // robot_command_builder.h: ArmPoseCommandFromPose(const SE3Pose&, const std::string& frame, double seconds).
    ::bosdyn::api::RobotCommand command =
        ::bosdyn::client::ArmPoseCommandFromPose(pose_to_proto(target_in_base), options_.base_frame, duration_s);
    const robot::CommandId id = send(command, "arm pose command");
    std::lock_guard<std::mutex> lock(mutex_);
    last_pose_id_ = id;
    return id;
  }

  // Polls RobotCommandFeedback: done when the Cartesian trajectory completed (or a newer command replaced it),
  // stopped after stop() or when the trajectory was cancelled, timeout otherwise; an IoError naming the status when
  // the robot timed the command out, froze it or cannot carry it out, or when the trajectory stalled (the arm makes
  // no progress towards its goal: an obstacle or a joint limit), which the next target would only push harder.
  robot::WaitResult wait(robot::CommandId id, double timeout_s) override {
    if (id == robot::kNoCommand) return robot::WaitResult::kStopped;
    using Clock = std::chrono::steady_clock;
    const auto seconds = [](double s) {
      return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(std::max(s, 0.0)));
    };
    const Clock::time_point deadline = Clock::now() + seconds(timeout_s);
    ::bosdyn::api::RobotCommandFeedbackRequest request;
    request.set_robot_command_id(static_cast<std::uint32_t>(id));
    for (;;) {
      if (was_stopped(id)) return robot::WaitResult::kStopped;
      // robot_command_client.h: RobotCommandFeedback(RobotCommandFeedbackRequest&) -> Result<...FeedbackResponse>.
      ::bosdyn::client::RobotCommandFeedbackResultType feedback = command_client_->RobotCommandFeedback(request);
      if (feedback.status) {
        const auto& arm = feedback.response.feedback().synchronized_feedback().arm_command_feedback();
        switch (arm.status()) {
          case ::bosdyn::api::RobotCommandFeedbackStatus::STATUS_COMMAND_OVERRIDDEN:
            return was_stopped(id) ? robot::WaitResult::kStopped : robot::WaitResult::kDone;
          case ::bosdyn::api::RobotCommandFeedbackStatus::STATUS_COMMAND_TIMED_OUT:
          case ::bosdyn::api::RobotCommandFeedbackStatus::STATUS_ROBOT_FROZEN:
          case ::bosdyn::api::RobotCommandFeedbackStatus::STATUS_INCOMPATIBLE_HARDWARE:
            // The robot ended the command itself: an error whose status the episode's message carries.
            throw IoError("Spot: arm command " + std::to_string(id) + " ended by the robot: " +
                          ::bosdyn::api::RobotCommandFeedbackStatus::Status_Name(arm.status()) + estop_note());
          default: break;
        }
        if (arm.has_arm_cartesian_feedback()) {
          const auto s = arm.arm_cartesian_feedback().status();
          if (s == ::bosdyn::api::ArmCartesianCommand::Feedback::STATUS_TRAJECTORY_COMPLETE) {
            return robot::WaitResult::kDone;
          }
          if (s == ::bosdyn::api::ArmCartesianCommand::Feedback::STATUS_TRAJECTORY_CANCELLED) {
            return robot::WaitResult::kStopped;
          }
          if (s == ::bosdyn::api::ArmCartesianCommand::Feedback::STATUS_TRAJECTORY_STALLED) {
            throw IoError("Spot: arm command " + std::to_string(id) +
                          " stalled: STATUS_TRAJECTORY_STALLED (no progress towards the goal: an obstacle or a joint "
                          "limit)");
          }
        }
      } else if (feedback.status.code() != ::bosdyn::client::RPCErrorCode::TimedOutError) {
        check(feedback.status, "RobotCommandFeedback(" + std::to_string(id) + ") failed");
      }
      const Clock::time_point now = Clock::now();
      if (now >= deadline) return robot::WaitResult::kTimeout;
      std::this_thread::sleep_for(std::min(deadline - now, seconds(options_.feedback_poll_s)));
    }
  }

  // ClawGripperCommand to the angle for `opening` (0 closed .. 1 open); returns at once.
  void set_gripper(double opening) override {
    if (!is_active()) return;
    if (!std::isfinite(opening)) throw InvalidArgument("SpotRobot::set_gripper: opening is not finite");
    // robot_command_builder.h: ClawGripperOpenAngleCommand(double gripper_q) -> RobotCommand.
    ::bosdyn::api::RobotCommand command =
        ::bosdyn::client::ClawGripperOpenAngleCommand(claw_angle_from_opening(opening, options_.claw_open_angle));
    send(command, "claw gripper command");
  }

  // ArmStopCommand: the arm stops in place with minimal motion; the body keeps standing, the lease is kept.
  void stop() override {
    if (!is_active()) return;
    ::bosdyn::api::RobotCommand command;
    command.mutable_synchronized_command()->mutable_arm_command()->mutable_arm_stop_command();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (last_pose_id_ != robot::kNoCommand) stopped_ = last_pose_id_;
    }
    send(command, "arm stop command");
  }

 private:
  template <class Client>
  Client* ensure_client(const std::string& what) {
    // robot.h: Robot::EnsureServiceClient<T>(const std::string& service_name, ...) -> Result<T*>.
    ::bosdyn::client::Result<Client*> r = robot_->EnsureServiceClient<Client>(Client::GetDefaultServiceName());
    check(r.status, "cannot create the " + what + " client");
    // service_client.h: ServiceClient::SetRPCParameters(const RPCParameters&) sets the client's default deadline.
    ::bosdyn::client::RPCParameters rpc;
    rpc.timeout =
        std::chrono::duration_cast<::bosdyn::common::Duration>(std::chrono::duration<double>(options_.rpc_timeout_s));
    r.response->SetRPCParameters(rpc);
    return r.response;
  }

  // robot_command_client.h: RobotCommand(RobotCommand&, Lease* = nullptr, ...) -> Result<RobotCommandResponse>;
  // the lease comes from the robot's lease wallet (filled by AcquireLease / TakeLease).
  std::uint32_t send(::bosdyn::api::RobotCommand& command, const std::string& what) {
    ::bosdyn::client::RobotCommandResultType r = command_client_->RobotCommand(command);
    if (!r.status) check(r.status, what + " refused" + estop_note(), SdkCall::kRequest);
    return r.response.robot_command_id();
  }

  // " (the robot is E-stopped: ...)" when an E-Stop is engaged, so that a frozen arm or a refused command names its
  // cause rather than only its symptom (ROBOT_FROZEN, NOT_POWERED_ON); empty when not, or when that cannot be read.
  // estop_client.h: EstopClient::GetEstopStatus() -> Result<GetEstopSystemStatusResponse>, stop_level.
  std::string estop_note() {
    try {
      if (estop_client_ == nullptr) estop_client_ = ensure_client<::bosdyn::client::EstopClient>("E-Stop");
      const auto status = estop_client_->GetEstopStatus();
      if (!status.status) return {};
      const ::bosdyn::api::EstopStopLevel level = status.response.status().stop_level();
      if (level == ::bosdyn::api::ESTOP_LEVEL_NONE) return {};
      return std::string(" (the robot is E-stopped: ") + ::bosdyn::api::EstopStopLevel_Name(level) + ")";
    } catch (const std::exception&) {
      return {};
    }
  }

  // robot_command_helpers.h: BlockUntilArmArrives(client, id, Duration timeout, Duration poll) (the int overload is
  // deprecated); a zero timeout would wait forever, so at least 1 ms.
  ::bosdyn::common::Duration arm_timeout() const { return to_sdk_duration(std::max(options_.arm_timeout_s, 1e-3)); }

  bool was_stopped(robot::CommandId id) const {
    std::lock_guard<std::mutex> lock(mutex_);
    return stopped_ && *stopped_ == id;
  }

  // estop_endpoint.h: EstopEndpoint(EstopClient*, name, Duration estop_timeout, ...), ForceSimpleSetup() -> Status;
  // estop_keepalive.h: EstopKeepAlive(EstopEndpoint*) checks in at ESTOP_LEVEL_NONE from its own thread.
  void start_own_estop() {
    estop_client_ = ensure_client<::bosdyn::client::EstopClient>("E-Stop");  // estop/estop_client.h
    estop_endpoint_ = std::make_unique<::bosdyn::client::EstopEndpoint>(estop_client_, options_.client_name,
                                                                        to_sdk_duration(options_.estop_timeout_s));
    check(estop_endpoint_->ForceSimpleSetup(), "cannot register the E-Stop endpoint");
    estop_keepalive_ = std::make_unique<::bosdyn::client::EstopKeepAlive>(estop_endpoint_.get());
  }

  // robot.h: Robot::IsEstopped() -> Result<bool>. Gives a fresh E-Stop keep-alive a few seconds to check in.
  void wait_until_not_estopped() {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(3);
    for (;;) {
      ::bosdyn::client::Result<bool> estopped = robot_->IsEstopped();
      check(estopped.status, "cannot read the E-Stop state");
      if (!estopped.response) return;
      if (std::chrono::steady_clock::now() >= deadline) {
        throw IoError(options_.own_estop
                          ? "Spot: the robot is still E-stopped after registering this program's E-Stop endpoint"
                          : "Spot: the robot is E-stopped; run an E-Stop client (tablet or the SDK's estop example) "
                            "that allows motion, or set own_estop");
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }

  // lease_client.h: AcquireLease / TakeLease(const std::string& resource) -> Result<...LeaseResponse> (lease in the
  // wallet); lease_keepalive.h: LeaseKeepAlive(LeaseClient*, wallet = nullptr, resource = kBodyResource, 2 s).
  void take_body_lease() {
    if (options_.take_lease) {
      ::bosdyn::client::TakeLeaseResultType r = lease_client_->TakeLease(::bosdyn::client::kBodyResource);
      check(r.status, "cannot take the body lease", SdkCall::kRequest);
      lease_ = r.response.lease();
    } else {
      ::bosdyn::client::AcquireLeaseResultType r = lease_client_->AcquireLease(::bosdyn::client::kBodyResource);
      check(r.status, "cannot acquire the body lease (another client holds it? set take_lease)", SdkCall::kRequest);
      lease_ = r.response.lease();
    }
    lease_keepalive_ = std::make_unique<::bosdyn::client::LeaseKeepAlive>(lease_client_);
  }

  // Stops the lease keep-alive and returns the lease (lease_client.h: ReturnLease(ReturnLeaseRequest&)), then stops
  // the E-Stop keep-alive. The endpoint stays registered: with no check-ins the robot settles and cuts power.
  void release_control() {
    std::string error;
    if (lease_keepalive_) {
      lease_keepalive_.reset();
      if (lease_) {
        ::bosdyn::api::ReturnLeaseRequest request;
        *request.mutable_lease() = *lease_;
        ::bosdyn::client::ReturnLeaseResultType r = lease_client_->ReturnLease(request);
        if (!r.status) error = "Spot: cannot return the lease: " + r.status.DebugString();
        lease_.reset();
      }
    }
    estop_keepalive_.reset();
    estop_endpoint_.reset();
    if (!error.empty()) throw IoError(error);
  }

  SpotRobotOptions options_;
  // Declaration order is destruction order reversed: keep-alives go first, the SDK object last.
  std::unique_ptr<::bosdyn::client::ClientSdk> sdk_;
  std::unique_ptr<::bosdyn::client::Robot> robot_;
  std::shared_ptr<::bosdyn::client::TimeSyncThread> time_sync_;     // also held by robot_
  robot::Pose body_in_base_ = robot::Pose::Identity();              // from the last capture's robot state
  ::bosdyn::client::RobotCommandClient* command_client_ = nullptr;  // owned by robot_
  ::bosdyn::client::ImageClient* image_client_ = nullptr;
  ::bosdyn::client::RobotStateClient* state_client_ = nullptr;
  ::bosdyn::client::LeaseClient* lease_client_ = nullptr;
  ::bosdyn::client::EstopClient* estop_client_ = nullptr;
  std::unique_ptr<::bosdyn::client::EstopEndpoint> estop_endpoint_;
  std::unique_ptr<::bosdyn::client::EstopKeepAlive> estop_keepalive_;
  std::optional<::bosdyn::api::Lease> lease_;
  std::unique_ptr<::bosdyn::client::LeaseKeepAlive> lease_keepalive_;

  mutable std::mutex mutex_;
  bool active_ = false;
  robot::CommandId last_pose_id_ = robot::kNoCommand;
  std::optional<robot::CommandId> stopped_;
};

}  // namespace t2a::spot
