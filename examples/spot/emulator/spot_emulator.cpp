// SpotEmulator (spot_emulator.hpp): the simulation thread, the robot's state (lease, E-Stop, power, commands) and
// the gRPC services over them. Service handlers run on gRPC's threads: they take the state's mutex for the
// bookkeeping and reach the simulation only through SimThread::call, never while holding that mutex.
#include "spot_emulator.hpp"

#include "spot_arm_kinematics.hpp"
#include "spot_robot.hpp"

#include "t2a_sim/episode.hpp"

#include <track2act/core/error.hpp>

#include <bosdyn/api/auth_service.grpc.pb.h>
#include <bosdyn/api/directory_service.grpc.pb.h>
#include <bosdyn/api/estop_service.grpc.pb.h>
#include <bosdyn/api/image_service.grpc.pb.h>
#include <bosdyn/api/lease_service.grpc.pb.h>
#include <bosdyn/api/power_service.grpc.pb.h>
#include <bosdyn/api/robot_command_service.grpc.pb.h>
#include <bosdyn/api/robot_id_service.grpc.pb.h>
#include <bosdyn/api/robot_state_service.grpc.pb.h>
#include <bosdyn/api/time_sync_service.grpc.pb.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/security/server_credentials.h>
#include <stb/stb_image_write.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <exception>
#include <filesystem>
#include <fstream>
#include <functional>
#include <future>
#include <map>
#include <mutex>
#include <random>
#include <sstream>
#include <thread>
#include <type_traits>
#include <utility>
#include <vector>

namespace t2a::spot_emulator {

namespace api = ::bosdyn::api;
using SteadyClock = std::chrono::steady_clock;

Pose body_in_sim() {
  Pose p = Pose::Identity();
  p.translation() = Eigen::Vector3d(-0.2, 0.0, 0.15);
  return p;
}

Pose hand_to_camera() {
  Eigen::Matrix3d along_x;  // a camera looking along the hand's x axis, image up its z axis
  along_x.col(0) = -Eigen::Vector3d::UnitY();
  along_x.col(1) = -Eigen::Vector3d::UnitZ();
  along_x.col(2) = Eigen::Vector3d::UnitX();
  Pose p = Pose::Identity();
  p.linear() = Eigen::AngleAxisd(-0.25 * M_PI, Eigen::Vector3d::UnitY()).toRotationMatrix() * along_x;
  p.translation() = Eigen::Vector3d(0.03, 0.0, 0.07);
  return p;
}

namespace {

constexpr const char* kAuthority = "api.spot.robot";
constexpr const char* kColourSource = "hand_color_image";
constexpr const char* kDepthSource = "hand_depth_in_hand_color_frame";
constexpr const char* kSensorFrame = "hand_color_image_sensor";
constexpr const char* kClockId = "t2a-spot-emulator";
constexpr double kDepthScale = 1000.0;      // raw depth per metre, unless set_depth_scale changed it
constexpr double kPostureSeconds = 0.6;     // emulated seconds of a stand and of the arm's ready / stow moves
constexpr double kClawOpenAngle = -1.5708;  // rad at a fully open claw (the SDK's ClawGripperOpenCommand)
constexpr double kLeaseStaleSeconds = 5.0;  // a lease without RetainLease for this long may be acquired by others

// ---- Protobuf helpers ----

void set_timestamp(google::protobuf::Timestamp* t, std::chrono::system_clock::time_point when) {
  const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(when.time_since_epoch()).count();
  t->set_seconds(ns / 1000000000);
  t->set_nanos(static_cast<int>(ns % 1000000000));
}

void set_now(google::protobuf::Timestamp* t) { set_timestamp(t, std::chrono::system_clock::now()); }

double seconds_of(const google::protobuf::Duration& d) { return d.seconds() + 1e-9 * d.nanos(); }

void set_seconds(google::protobuf::Duration* d, double s) {
  const auto ns = static_cast<std::int64_t>(std::llround(s * 1e9));
  d->set_seconds(ns / 1000000000);
  d->set_nanos(static_cast<int>(ns % 1000000000));
}

// The common response header: the request's header echoed, the times, CODE_OK (the SDK treats an unset code as an
// error).
template <class Response, class Request>
void ok_header(Response* response, const Request& request) {
  api::ResponseHeader* h = response->mutable_header();
  *h->mutable_request_header() = request.header();
  set_now(h->mutable_request_received_timestamp());
  set_now(h->mutable_response_timestamp());
  h->mutable_error()->set_code(api::CommonError::CODE_OK);
}

template <class Response, class Request>
void error_header(Response* response, const Request& request, const std::string& message) {
  ok_header(response, request);
  response->mutable_header()->mutable_error()->set_code(api::CommonError::CODE_INVALID_REQUEST);
  response->mutable_header()->mutable_error()->set_message(message);
}

using spot::pose_to_proto;  // the adapter's conversion (spot_robot.hpp)

// SE3Pose -> Pose; std::nullopt for a non-finite pose or a rotation that is not (near) a unit quaternion.
std::optional<Pose> from_proto(const api::SE3Pose& p) {
  const Eigen::Quaterniond q(p.rotation().w(), p.rotation().x(), p.rotation().y(), p.rotation().z());
  const Eigen::Vector3d t(p.position().x(), p.position().y(), p.position().z());
  if (!t.allFinite() || !q.coeffs().allFinite() || std::abs(q.norm() - 1.0) > 1e-3) return std::nullopt;
  Pose out = Pose::Identity();
  out.linear() = q.normalized().toRotationMatrix();
  out.translation() = t;
  return out;
}

// Spot's hand frame on the simulated gripper (docs/design.md, "Tool frames"): the hand's x axis is the gripper's
// approach axis (its z), the hand's z axis the direction its jaws close (the gripper's y); the origins coincide.
// hand = gripper * gripper_to_hand().
Pose gripper_to_hand() {
  Pose p = Pose::Identity();
  p.linear().col(0) = Eigen::Vector3d::UnitZ();  // hand x
  p.linear().col(1) = Eigen::Vector3d::UnitX();  // hand y
  p.linear().col(2) = Eigen::Vector3d::UnitY();  // hand z
  return p;
}
Pose hand_of(const Pose& gripper) { return gripper * gripper_to_hand(); }
Pose gripper_of(const Pose& hand) { return hand * gripper_to_hand().inverse(); }

// The SDK's default wrist_tform_tool (arm_command.proto), which is where the hand frame sits on the wrist link
// arm0.link_wr1: 0.19557 m along the wrist's x axis, no turn.
Pose wrist_to_hand() {
  Pose p = Pose::Identity();
  p.translation() = Eigen::Vector3d(0.19557, 0.0, 0.0);
  return p;
}

// A pose of the simulation's base frame in flat_body (the frame the robot reports and takes poses in).
Pose in_flat_body(const Pose& in_sim) { return body_in_sim().inverse() * in_sim; }

// Where the standing robot's body is in its odometry frame and in its vision frame: fixed (it does not walk), and
// other than identity so that an adapter that took one of them for flat_body would be seen to.
Pose yawed(double x, double y, double z, double yaw) {
  Pose p = Pose::Identity();
  p.linear() = Eigen::Matrix3d(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
  p.translation() = Eigen::Vector3d(x, y, z);
  return p;
}
const Pose kBodyInOdom = yawed(1.2, -0.4, 0.52, 0.4);
const Pose kBodyInVision = yawed(-0.3, 2.0, 0.52, -1.1);

// The emulated robot's frame tree, as Spot's: "body" is the root; "flat_body" coincides with it (the body stands
// level); "odom" and "vision" are where the world frames lie seen from the body; "hand", the wrist link
// "arm0.link_wr1" and the camera sensor hang off flat_body. `hand` and `camera` are in flat_body.
void fill_frame_tree(api::FrameTreeSnapshot* tree, const Pose& hand, const Pose& camera) {
  auto& edges = *tree->mutable_child_to_parent_edge_map();
  edges["body"].set_parent_frame_name("");
  edges["body"].mutable_parent_tform_child()->mutable_rotation()->set_w(1.0);
  edges["flat_body"].set_parent_frame_name("body");
  edges["flat_body"].mutable_parent_tform_child()->mutable_rotation()->set_w(1.0);
  edges["odom"].set_parent_frame_name("body");
  *edges["odom"].mutable_parent_tform_child() = pose_to_proto(kBodyInOdom.inverse());
  edges["vision"].set_parent_frame_name("body");
  *edges["vision"].mutable_parent_tform_child() = pose_to_proto(kBodyInVision.inverse());
  edges["hand"].set_parent_frame_name("flat_body");
  *edges["hand"].mutable_parent_tform_child() = pose_to_proto(hand);
  edges["arm0.link_wr1"].set_parent_frame_name("flat_body");
  *edges["arm0.link_wr1"].mutable_parent_tform_child() = pose_to_proto(hand * wrist_to_hand().inverse());
  edges[kSensorFrame].set_parent_frame_name("flat_body");
  *edges[kSensorFrame].mutable_parent_tform_child() = pose_to_proto(camera);
}

std::string encode_jpeg(const io::Image& rgb, int quality) {
  std::string out;
  auto append = [](void* context, void* data, int size) {
    static_cast<std::string*>(context)->append(static_cast<const char*>(data), static_cast<size_t>(size));
  };
  if (!stbi_write_jpg_to_func(append, &out, rgb.width, rgb.height, 3, rgb.pixels.data(), std::clamp(quality, 1, 100))) {
    throw Error("SpotEmulator: JPEG encoding failed");
  }
  return out;
}

}  // namespace

// ---- The simulation thread ----

// Owns the world (and so the OpenGL context's use) on one thread; steps physics in scaled real time between the
// calls it runs.
class SimThread {
 public:
  struct Sim {
    explicit Sim(const sim::TaskSpec& t, int horizon) : task(t), world(t.scene), robot(world) {
      start = sim::prepare_episode(world, task, horizon);
      robot.activate();
    }
    sim::TaskSpec task;
    sim::SimWorld world;
    sim::SimRobot robot;
    sim::EpisodeStart start;
    bool hand_camera = false;              // the camera rides on the hand (SpotEmulatorOptions::hand_camera)
    Pose image_camera = Pose::Identity();  // where the camera was for the last image sent (simulation frame)

    // The camera's pose now (simulation frame), with the renderer's camera put there: on the hand where it rides
    // there, else the scene's fixed camera.
    Pose camera_now() {
      if (hand_camera) world.set_camera_pose(hand_of(robot.ee_pose()) * hand_to_camera());
      return world.camera_to_base();
    }
  };

  SimThread(const sim::TaskSpec& task, double time_scale, int horizon) : time_scale_(time_scale) {
    std::promise<void> ready;
    std::future<void> started = ready.get_future();
    thread_ = std::thread([this, task, horizon, &ready] { loop(task, horizon, ready); });
    try {
      started.get();
    } catch (...) {
      thread_.join();
      throw;
    }
  }
  ~SimThread() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_one();
    thread_.join();
  }

  // Runs f(sim) on the simulation thread and returns its result (or rethrows what it threw).
  template <class F>
  auto call(F&& f) -> std::invoke_result_t<F&, Sim&> {
    using R = std::invoke_result_t<F&, Sim&>;
    std::packaged_task<R()> task([&] { return f(*sim_); });
    std::future<R> result = task.get_future();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      queue_.emplace_back([&task] { task(); });
    }
    wake_.notify_one();
    return result.get();
  }

 private:
  void loop(const sim::TaskSpec& task, int horizon, std::promise<void>& ready) {
    try {
      sim_ = std::make_unique<Sim>(task, horizon);
    } catch (...) {
      sim_.reset();
      ready.set_exception(std::current_exception());
      return;
    }
    ready.set_value();
    const auto wall0 = SteadyClock::now();
    const double sim0 = sim_->world.time();
    const double dt = sim_->world.model()->opt.timestep;
    std::unique_lock<std::mutex> lock(mutex_);
    while (!stop_) {
      while (!queue_.empty()) {
        std::function<void()> job = std::move(queue_.front());
        queue_.pop_front();
        lock.unlock();
        job();
        lock.lock();
      }
      lock.unlock();
      const double wall = std::chrono::duration<double>(SteadyClock::now() - wall0).count();
      const double target = sim0 + time_scale_ * wall;
      // At most 50 ms of simulation per pass, so that calls are served while physics catches up.
      for (int k = 0; k < 25 && sim_->world.time() + 0.5 * dt < target; ++k) sim_->robot.step();
      lock.lock();
      if (queue_.empty() && !stop_) wake_.wait_for(lock, std::chrono::milliseconds(1));
    }
    lock.unlock();
    sim_.reset();
  }

  double time_scale_;
  std::unique_ptr<Sim> sim_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::function<void()>> queue_;
  bool stop_ = false;
  std::thread thread_;
};

// ---- The robot's state ----

struct RobotCommandRecord {
  enum class Kind { kArmCartesian, kArmNamed, kArmStop, kGripper, kMobility, kSafePowerOff, kFullBodyStop };
  Kind kind = Kind::kArmCartesian;
  robot::CommandId sim_id = robot::kNoCommand;  // the SimRobot command of an arm Cartesian move
  SteadyClock::time_point due;                  // when its trajectory ends (wall clock)
  bool stalled = false;                         // accepted while the arm was stalled: it never moves
  bool timed_out = false;                       // accepted while time_out_arm: reported COMMAND_TIMED_OUT
  bool overridden = false;                      // a newer arm command replaced it
};

struct EstopEndpointState {
  api::EstopEndpoint endpoint;
  std::uint64_t challenge = 0;  // the last one issued; 0 before the first check-in
  api::EstopStopLevel level = api::ESTOP_LEVEL_CUT;
  SteadyClock::time_point last_valid = SteadyClock::now();
};

struct RobotState {
  std::mutex mutex;
  std::string token;  // issued by GetAuthToken
  // Lease of "body": the root sequence number, who holds it, when it was last retained.
  std::uint32_t lease_root = 0;
  bool lease_held = false;
  std::string lease_owner;
  SteadyClock::time_point last_retain = SteadyClock::now();
  bool comms_stop_done = false;
  // E-Stop.
  std::string estop_config_id = "t2a-estop-config-0";
  int estop_configs = 0;
  std::vector<EstopEndpointState> estop_endpoints;
  bool external_estop = false;
  std::mt19937 challenges{12345};
  // Power and commands.
  bool motors_on = false;
  std::uint32_t next_power_id = 0;
  std::uint32_t next_command_id = 0;
  std::map<std::uint32_t, RobotCommandRecord> commands;
  std::uint32_t current_arm_command = 0;
  // Faults.
  bool arm_stalled = false, arm_times_out = false;
  ImageFault image_fault = ImageFault::kNone;
  double image_delay_s = 0.0;
  // The arm's joint angles: the inverse kinematics of the hand's pose, each solution seeded by the one before.
  spot::SpotArmJoints arm_joints;
  double depth_scale = kDepthScale;
  SpotEmulatorStats stats;
  // Set when the server stops: a held-back answer (image_delay_s) returns at once.
  bool stopping = false;
  std::condition_variable stopping_changed;

  api::Lease root_lease() const {
    api::Lease l;
    l.set_resource("body");
    l.set_epoch("t2a-emulator");
    l.add_sequence(lease_root);
    l.add_client_names(lease_owner);
    return l;
  }

  // Whether `lease` (the root lease or a sublease of it) may command the body now.
  api::LeaseUseResult check_lease(const api::Lease& lease) const {
    api::LeaseUseResult r;
    *r.mutable_attempted_lease() = lease;
    *r.mutable_latest_known_lease() = root_lease();
    r.mutable_owner()->set_client_name(lease_owner);
    if (lease.resource() != "body" || lease.sequence_size() == 0) {
      r.set_status(api::LeaseUseResult::STATUS_INVALID_LEASE);
    } else if (lease.epoch() != "t2a-emulator") {
      r.set_status(api::LeaseUseResult::STATUS_WRONG_EPOCH);
    } else if (lease.sequence(0) < lease_root) {
      r.set_status(api::LeaseUseResult::STATUS_OLDER);
    } else if (!lease_held || lease.sequence(0) > lease_root) {
      r.set_status(api::LeaseUseResult::STATUS_INVALID_LEASE);
    } else {
      r.set_status(api::LeaseUseResult::STATUS_OK);
    }
    return r;
  }

  // The system's stop level: the most severe of the external stop and every endpoint (silent past its timeout:
  // SETTLE_THEN_CUT). Enum order: CUT (1) < SETTLE_THEN_CUT (2) < NONE (4).
  api::EstopStopLevel stop_level(SteadyClock::time_point now) const {
    api::EstopStopLevel level = external_estop ? api::ESTOP_LEVEL_CUT : api::ESTOP_LEVEL_NONE;
    for (const auto& e : estop_endpoints) level = std::min(level, endpoint_level(e, now));
    return level;
  }

  static api::EstopStopLevel endpoint_level(const EstopEndpointState& e, SteadyClock::time_point now) {
    const double silent = std::chrono::duration<double>(now - e.last_valid).count();
    if (silent > seconds_of(e.endpoint.timeout())) return std::min(e.level, api::ESTOP_LEVEL_SETTLE_THEN_CUT);
    return e.level;
  }

  std::uint64_t new_challenge() {  // in [1, 2^31 - 1]: the SDK keeps the challenge in an int
    return std::uniform_int_distribution<std::uint64_t>(1, 0x7fffffff)(challenges);
  }

  bool holder_is_fresh(SteadyClock::time_point now) const {
    return lease_held && std::chrono::duration<double>(now - last_retain).count() < kLeaseStaleSeconds;
  }
};

// ---- Services ----

// What every service needs: the state, the simulation and the bearer-token check.
struct Robot {
  RobotState& state;
  SimThread& sim;
  const SpotEmulatorOptions& options;

  grpc::Status authorise(grpc::ServerContext* context) {
    std::lock_guard<std::mutex> lock(state.mutex);
    ++state.stats.rpcs;
    const auto& md = context->client_metadata();
    const auto it = md.find("authorization");
    const std::string expected = "Bearer " + state.token;
    if (state.token.empty() || it == md.end() || std::string(it->second.data(), it->second.size()) != expected) {
      return {grpc::StatusCode::UNAUTHENTICATED, "SpotEmulator: no valid token (call GetAuthToken first)"};
    }
    return grpc::Status::OK;
  }
};

class AuthService final : public api::AuthService::Service {
 public:
  explicit AuthService(Robot& r) : r_(r) {}
  grpc::Status GetAuthToken(grpc::ServerContext*, const api::GetAuthTokenRequest* req,
                            api::GetAuthTokenResponse* res) override {
    std::lock_guard<std::mutex> lock(r_.state.mutex);
    ++r_.state.stats.rpcs;
    ok_header(res, *req);
    const bool login = req->username() == r_.options.username && req->password() == r_.options.password;
    const bool refresh = !req->token().empty() && req->token() == r_.state.token;
    if (!login && !refresh) {
      res->set_status(req->token().empty() ? api::GetAuthTokenResponse::STATUS_INVALID_LOGIN
                                           : api::GetAuthTokenResponse::STATUS_INVALID_TOKEN);
      return grpc::Status::OK;
    }
    if (r_.state.token.empty()) r_.state.token = "t2a-emulator-token";
    res->set_status(api::GetAuthTokenResponse::STATUS_OK);
    res->set_token(r_.state.token);
    return grpc::Status::OK;
  }

 private:
  Robot& r_;
};

class DirectoryService final : public api::DirectoryService::Service {
 public:
  explicit DirectoryService(Robot& r) : r_(r) {}
  grpc::Status ListServiceEntries(grpc::ServerContext* context, const api::ListServiceEntriesRequest* req,
                                  api::ListServiceEntriesResponse* res) override {
    if (auto s = r_.authorise(context); !s.ok()) return s;
    ok_header(res, *req);
    for (const auto& [name, type] : services()) add(res->add_service_entries(), name, type);
    return grpc::Status::OK;
  }
  grpc::Status GetServiceEntry(grpc::ServerContext* context, const api::GetServiceEntryRequest* req,
                               api::GetServiceEntryResponse* res) override {
    if (auto s = r_.authorise(context); !s.ok()) return s;
    ok_header(res, *req);
    for (const auto& [name, type] : services()) {
      if (name == req->service_name()) {
        add(res->mutable_service_entry(), name, type);
        res->set_status(api::GetServiceEntryResponse::STATUS_OK);
        return grpc::Status::OK;
      }
    }
    res->set_status(api::GetServiceEntryResponse::STATUS_NONEXISTENT_SERVICE);
    return grpc::Status::OK;
  }

 private:
  static const std::vector<std::pair<std::string, std::string>>& services() {
    static const std::vector<std::pair<std::string, std::string>> list = {
        {"auth", "bosdyn.api.AuthService"},        {"directory", "bosdyn.api.DirectoryService"},
        {"robot-id", "bosdyn.api.RobotIdService"}, {"time-sync", "bosdyn.api.TimeSyncService"},
        {"lease", "bosdyn.api.LeaseService"},      {"estop", "bosdyn.api.EstopService"},
        {"power", "bosdyn.api.PowerService"},      {"robot-state", "bosdyn.api.RobotStateService"},
        {"image", "bosdyn.api.ImageService"},      {"robot-command", "bosdyn.api.RobotCommandService"},
    };
    return list;
  }
  static void add(api::ServiceEntry* e, const std::string& name, const std::string& type) {
    e->set_name(name);
    e->set_type(type);
    e->set_authority(kAuthority);
    set_now(e->mutable_last_update());
    e->set_user_token_required(name != "auth" && name != "directory");
  }
  Robot& r_;
};

class RobotIdService final : public api::RobotIdService::Service {
 public:
  explicit RobotIdService(Robot& r) : r_(r) {}
  grpc::Status GetRobotId(grpc::ServerContext*, const api::RobotIdRequest* req, api::RobotIdResponse* res) override {
    {
      std::lock_guard<std::mutex> lock(r_.state.mutex);
      ++r_.state.stats.rpcs;
    }
    ok_header(res, *req);
    res->mutable_robot_id()->set_serial_number("t2a-emulator");
    res->mutable_robot_id()->set_species("spot");
    res->mutable_robot_id()->set_nickname("t2a-emulated-spot");
    return grpc::Status::OK;
  }

 private:
  Robot& r_;
};

class TimeSyncService final : public api::TimeSyncService::Service {
 public:
  explicit TimeSyncService(Robot& r) : r_(r) {}
  // The robot's clock is this machine's clock: skew 0, synced from the first update.
  grpc::Status TimeSyncUpdate(grpc::ServerContext* context, const api::TimeSyncUpdateRequest* req,
                              api::TimeSyncUpdateResponse* res) override {
    if (auto s = r_.authorise(context); !s.ok()) return s;
    ok_header(res, *req);
    api::TimeSyncState* state = res->mutable_state();
    state->set_status(api::TimeSyncState::STATUS_OK);
    set_seconds(state->mutable_best_estimate()->mutable_clock_skew(), 0.0);
    set_seconds(state->mutable_best_estimate()->mutable_round_trip_time(), 0.0);
    set_now(state->mutable_measurement_time());
    *res->mutable_previous_estimate() = state->best_estimate();
    res->set_clock_identifier(kClockId);
    return grpc::Status::OK;
  }

 private:
  Robot& r_;
};

class LeaseService final : public api::LeaseService::Service {
 public:
  explicit LeaseService(Robot& r) : r_(r) {}
  grpc::Status AcquireLease(grpc::ServerContext* context, const api::AcquireLeaseRequest* req,
                            api::AcquireLeaseResponse* res) override {
    if (auto s = r_.authorise(context); !s.ok()) return s;
    std::lock_guard<std::mutex> lock(r_.state.mutex);
    ok_header(res, *req);
    if (req->resource() != "body") {
      res->set_status(api::AcquireLeaseResponse::STATUS_INVALID_RESOURCE);
      return grpc::Status::OK;
    }
    const auto now = SteadyClock::now();
    if (r_.state.holder_is_fresh(now) && r_.state.lease_owner != req->header().client_name()) {
      res->set_status(api::AcquireLeaseResponse::STATUS_RESOURCE_ALREADY_CLAIMED);
      res->mutable_lease_owner()->set_client_name(r_.state.lease_owner);
      return grpc::Status::OK;
    }
    grant(req->header().client_name(), now);
    res->set_status(api::AcquireLeaseResponse::STATUS_OK);
    *res->mutable_lease() = r_.state.root_lease();
    res->mutable_lease_owner()->set_client_name(r_.state.lease_owner);
    return grpc::Status::OK;
  }
  grpc::Status TakeLease(grpc::ServerContext* context, const api::TakeLeaseRequest* req,
                         api::TakeLeaseResponse* res) override {
    if (auto s = r_.authorise(context); !s.ok()) return s;
    std::lock_guard<std::mutex> lock(r_.state.mutex);
    ok_header(res, *req);
    if (req->resource() != "body") {
      res->set_status(api::TakeLeaseResponse::STATUS_INVALID_RESOURCE);
      return grpc::Status::OK;
    }
    grant(req->header().client_name(), SteadyClock::now());
    res->set_status(api::TakeLeaseResponse::STATUS_OK);
    *res->mutable_lease() = r_.state.root_lease();
    res->mutable_lease_owner()->set_client_name(r_.state.lease_owner);
    return grpc::Status::OK;
  }
  grpc::Status ReturnLease(grpc::ServerContext* context, const api::ReturnLeaseRequest* req,
                           api::ReturnLeaseResponse* res) override {
    if (auto s = r_.authorise(context); !s.ok()) return s;
    std::lock_guard<std::mutex> lock(r_.state.mutex);
    ok_header(res, *req);
    if (r_.state.check_lease(req->lease()).status() != api::LeaseUseResult::STATUS_OK) {
      res->set_status(api::ReturnLeaseResponse::STATUS_NOT_ACTIVE_LEASE);
      return grpc::Status::OK;
    }
    r_.state.lease_held = false;
    r_.state.lease_owner.clear();
    res->set_status(api::ReturnLeaseResponse::STATUS_OK);
    return grpc::Status::OK;
  }
  grpc::Status RetainLease(grpc::ServerContext* context, const api::RetainLeaseRequest* req,
                           api::RetainLeaseResponse* res) override {
    if (auto s = r_.authorise(context); !s.ok()) return s;
    std::lock_guard<std::mutex> lock(r_.state.mutex);
    ok_header(res, *req);
    *res->mutable_lease_use_result() = r_.state.check_lease(req->lease());
    if (res->lease_use_result().status() == api::LeaseUseResult::STATUS_OK) {
      r_.state.last_retain = SteadyClock::now();
      r_.state.comms_stop_done = false;
    } else {
      r_.state.stats.fault_shown = true;  // the client's keep-alive learns that its lease is gone
    }
    return grpc::Status::OK;
  }
  grpc::Status ListLeases(grpc::ServerContext* context, const api::ListLeasesRequest* req,
                          api::ListLeasesResponse* res) override {
    if (auto s = r_.authorise(context); !s.ok()) return s;
    std::lock_guard<std::mutex> lock(r_.state.mutex);
    ok_header(res, *req);
    api::LeaseResource* body = res->add_resources();
    body->set_resource("body");
    if (r_.state.lease_held) {
      *body->mutable_lease() = r_.state.root_lease();
      body->mutable_lease_owner()->set_client_name(r_.state.lease_owner);
      body->set_is_stale(!r_.state.holder_is_fresh(SteadyClock::now()));
    }
    res->mutable_resource_tree()->set_resource("body");
    return grpc::Status::OK;
  }

 private:
  void grant(const std::string& client, SteadyClock::time_point now) {  // with the state's mutex held
    ++r_.state.lease_root;
    r_.state.lease_held = true;
    r_.state.lease_owner = client;
    r_.state.last_retain = now;
    r_.state.comms_stop_done = false;
  }
  Robot& r_;
};

class EstopService final : public api::EstopService::Service {
 public:
  explicit EstopService(Robot& r) : r_(r) {}
  grpc::Status GetEstopConfig(grpc::ServerContext* context, const api::GetEstopConfigRequest* req,
                              api::GetEstopConfigResponse* res) override {
    if (auto s = r_.authorise(context); !s.ok()) return s;
    std::lock_guard<std::mutex> lock(r_.state.mutex);
    ok_header(res, *req);
    *res->mutable_request() = *req;
    *res->mutable_active_config() = config();
    return grpc::Status::OK;
  }
  grpc::Status SetEstopConfig(grpc::ServerContext* context, const api::SetEstopConfigRequest* req,
                              api::SetEstopConfigResponse* res) override {
    if (auto s = r_.authorise(context); !s.ok()) return s;
    std::lock_guard<std::mutex> lock(r_.state.mutex);
    ok_header(res, *req);
    *res->mutable_request() = *req;
    if (req->target_config_id() != r_.state.estop_config_id) {
      res->set_status(api::SetEstopConfigResponse::STATUS_INVALID_ID);
    } else if (r_.state.motors_on) {
      res->set_status(api::SetEstopConfigResponse::STATUS_MOTORS_ON);
    } else {
      r_.state.estop_endpoints.clear();
      int k = 0;
      for (const auto& e : req->config().endpoints()) {
        EstopEndpointState s;
        s.endpoint = e;
        s.endpoint.set_unique_id("t2a-estop-endpoint-" + std::to_string(++k));
        r_.state.estop_endpoints.push_back(s);
      }
      r_.state.estop_config_id = "t2a-estop-config-" + std::to_string(++r_.state.estop_configs);
      res->set_status(api::SetEstopConfigResponse::STATUS_SUCCESS);
    }
    *res->mutable_active_config() = config();
    return grpc::Status::OK;
  }
  grpc::Status RegisterEstopEndpoint(grpc::ServerContext* context, const api::RegisterEstopEndpointRequest* req,
                                     api::RegisterEstopEndpointResponse* res) override {
    if (auto s = r_.authorise(context); !s.ok()) return s;
    std::lock_guard<std::mutex> lock(r_.state.mutex);
    ok_header(res, *req);
    *res->mutable_request() = *req;
    if (req->target_config_id() != r_.state.estop_config_id) {
      res->set_status(api::RegisterEstopEndpointResponse::STATUS_CONFIG_MISMATCH);
      return grpc::Status::OK;
    }
    EstopEndpointState* target = find(req->target_endpoint().unique_id());
    if (target == nullptr) {
      res->set_status(api::RegisterEstopEndpointResponse::STATUS_ENDPOINT_MISMATCH);
      return grpc::Status::OK;
    }
    if (seconds_of(req->new_endpoint().timeout()) <= 0.0) {
      res->set_status(api::RegisterEstopEndpointResponse::STATUS_INVALID_ENDPOINT);
      return grpc::Status::OK;
    }
    const std::string id = target->endpoint.unique_id();
    target->endpoint = req->new_endpoint();
    target->endpoint.set_unique_id(id);
    target->challenge = 0;
    target->level = api::ESTOP_LEVEL_CUT;
    target->last_valid = SteadyClock::now();
    *res->mutable_new_endpoint() = target->endpoint;
    res->set_status(api::RegisterEstopEndpointResponse::STATUS_SUCCESS);
    return grpc::Status::OK;
  }
  grpc::Status DeregisterEstopEndpoint(grpc::ServerContext* context, const api::DeregisterEstopEndpointRequest* req,
                                       api::DeregisterEstopEndpointResponse* res) override {
    if (auto s = r_.authorise(context); !s.ok()) return s;
    std::lock_guard<std::mutex> lock(r_.state.mutex);
    ok_header(res, *req);
    *res->mutable_request() = *req;
    auto& eps = r_.state.estop_endpoints;
    const auto it = std::find_if(eps.begin(), eps.end(), [&](const EstopEndpointState& e) {
      return e.endpoint.unique_id() == req->target_endpoint().unique_id();
    });
    if (it == eps.end()) {
      res->set_status(api::DeregisterEstopEndpointResponse::STATUS_ENDPOINT_MISMATCH);
    } else if (r_.state.motors_on) {
      res->set_status(api::DeregisterEstopEndpointResponse::STATUS_MOTORS_ON);
    } else {
      eps.erase(it);
      res->set_status(api::DeregisterEstopEndpointResponse::STATUS_SUCCESS);
    }
    return grpc::Status::OK;
  }
  grpc::Status EstopCheckIn(grpc::ServerContext* context, const api::EstopCheckInRequest* req,
                            api::EstopCheckInResponse* res) override {
    if (auto s = r_.authorise(context); !s.ok()) return s;
    std::lock_guard<std::mutex> lock(r_.state.mutex);
    ok_header(res, *req);
    *res->mutable_request() = *req;
    EstopEndpointState* e = find(req->endpoint().unique_id());
    if (e == nullptr) {
      res->set_status(api::EstopCheckInResponse::STATUS_ENDPOINT_UNKNOWN);
      return grpc::Status::OK;
    }
    // The first check-in after registering has no challenge to answer; afterwards the response must be ~challenge.
    const bool answered = e->challenge == 0 || (req->challenge() == e->challenge && req->response() == ~e->challenge);
    e->challenge = r_.state.new_challenge();
    res->set_challenge(e->challenge);
    if (!answered) {
      res->set_status(api::EstopCheckInResponse::STATUS_INCORRECT_CHALLENGE_RESPONSE);
      return grpc::Status::OK;
    }
    e->level = req->stop_level();
    e->last_valid = SteadyClock::now();
    res->set_status(api::EstopCheckInResponse::STATUS_OK);
    return grpc::Status::OK;
  }
  grpc::Status GetEstopSystemStatus(grpc::ServerContext* context, const api::GetEstopSystemStatusRequest* req,
                                    api::GetEstopSystemStatusResponse* res) override {
    if (auto s = r_.authorise(context); !s.ok()) return s;
    std::lock_guard<std::mutex> lock(r_.state.mutex);
    ok_header(res, *req);
    const auto now = SteadyClock::now();
    api::EstopSystemStatus* status = res->mutable_status();
    for (const auto& e : r_.state.estop_endpoints) {
      api::EstopEndpointWithStatus* w = status->add_endpoints();
      *w->mutable_endpoint() = e.endpoint;
      w->set_stop_level(RobotState::endpoint_level(e, now));
      set_seconds(w->mutable_time_since_valid_response(), std::chrono::duration<double>(now - e.last_valid).count());
    }
    status->set_stop_level(r_.state.stop_level(now));
    if (r_.state.external_estop) status->set_stop_level_details("the emulator's own E-Stop is engaged");
    return grpc::Status::OK;
  }

 private:
  api::EstopConfig config() const {
    api::EstopConfig c;
    c.set_unique_id(r_.state.estop_config_id);
    for (const auto& e : r_.state.estop_endpoints) *c.add_endpoints() = e.endpoint;
    return c;
  }
  EstopEndpointState* find(const std::string& id) {
    for (auto& e : r_.state.estop_endpoints) {
      if (e.endpoint.unique_id() == id) return &e;
    }
    return nullptr;
  }
  Robot& r_;
};

class PowerService final : public api::PowerService::Service {
 public:
  explicit PowerService(Robot& r) : r_(r) {}
  grpc::Status PowerCommand(grpc::ServerContext* context, const api::PowerCommandRequest* req,
                            api::PowerCommandResponse* res) override {
    if (auto s = r_.authorise(context); !s.ok()) return s;
    bool stop_arm = false;
    {
      std::lock_guard<std::mutex> lock(r_.state.mutex);
      ok_header(res, *req);
      *res->mutable_lease_use_result() = r_.state.check_lease(req->lease());
      if (res->lease_use_result().status() != api::LeaseUseResult::STATUS_OK) {
        res->set_status(api::STATUS_UNKNOWN);
        return grpc::Status::OK;
      }
      switch (req->request()) {
        case api::PowerCommandRequest::REQUEST_ON_MOTORS:
          if (r_.state.stop_level(SteadyClock::now()) != api::ESTOP_LEVEL_NONE) {
            res->set_status(api::STATUS_ESTOPPED);
            return grpc::Status::OK;
          }
          r_.state.motors_on = true;
          break;
        case api::PowerCommandRequest::REQUEST_OFF_MOTORS:
          r_.state.motors_on = false;
          stop_arm = true;
          break;
        default: res->set_status(api::STATUS_INTERNAL_ERROR); return grpc::Status::OK;
      }
      res->set_status(api::STATUS_SUCCESS);
      res->set_power_command_id(++r_.state.next_power_id);
    }
    if (stop_arm) r_.sim.call([](SimThread::Sim& s) { s.robot.stop(); });
    return grpc::Status::OK;
  }
  grpc::Status PowerCommandFeedback(grpc::ServerContext* context, const api::PowerCommandFeedbackRequest* req,
                                    api::PowerCommandFeedbackResponse* res) override {
    if (auto s = r_.authorise(context); !s.ok()) return s;
    std::lock_guard<std::mutex> lock(r_.state.mutex);
    ok_header(res, *req);
    const bool known = req->power_command_id() > 0 && req->power_command_id() <= r_.state.next_power_id;
    res->set_status(known ? api::STATUS_SUCCESS : api::STATUS_INTERNAL_ERROR);
    return grpc::Status::OK;
  }

 private:
  Robot& r_;
};

class RobotStateService final : public api::RobotStateService::Service {
 public:
  explicit RobotStateService(Robot& r) : r_(r) {}
  grpc::Status GetRobotState(grpc::ServerContext* context, const api::RobotStateRequest* req,
                             api::RobotStateResponse* res) override {
    if (auto s = r_.authorise(context); !s.ok()) return s;
    struct Now {
      Pose hand, camera;
      double opening;
      bool holding;
    };
    const Now now = r_.sim.call([](SimThread::Sim& s) {
      return Now{in_flat_body(hand_of(s.robot.ee_pose())), in_flat_body(s.camera_now()), s.robot.gripper_opening(),
                 s.robot.grasped().has_value()};
    });
    ok_header(res, *req);
    api::RobotState* state = res->mutable_robot_state();
    {
      std::lock_guard<std::mutex> lock(r_.state.mutex);
      state->mutable_power_state()->set_motor_power_state(r_.state.motors_on ? api::PowerState::MOTOR_POWER_STATE_ON
                                                                             : api::PowerState::MOTOR_POWER_STATE_OFF);
    }
    set_now(state->mutable_power_state()->mutable_timestamp());
    api::KinematicState* kin = state->mutable_kinematic_state();
    set_now(kin->mutable_acquisition_timestamp());
    fill_frame_tree(kin->mutable_transforms_snapshot(), now.hand, now.camera);
    {
      std::lock_guard<std::mutex> lock(r_.state.mutex);
      const auto ik = spot::SpotArmKinematics::inverse(now.hand, r_.state.arm_joints);
      if (ik.joints) r_.state.arm_joints = *ik.joints;
      for (size_t i = 0; i < 6; ++i) {
        api::JointState* j = kin->add_joint_states();
        j->set_name(spot::SpotArmKinematics::kNames[i]);
        j->mutable_position()->set_value(r_.state.arm_joints[i]);
      }
    }
    state->mutable_manipulator_state()->set_gripper_open_percentage(100.0 * now.opening);
    state->mutable_manipulator_state()->set_is_gripper_holding_item(now.holding);
    return grpc::Status::OK;
  }

 private:
  Robot& r_;
};

class ImageService final : public api::ImageService::Service {
 public:
  explicit ImageService(Robot& r) : r_(r) {}
  grpc::Status ListImageSources(grpc::ServerContext* context, const api::ListImageSourcesRequest* req,
                                api::ListImageSourcesResponse* res) override {
    if (auto s = r_.authorise(context); !s.ok()) return s;
    const Shot shot = r_.sim.call([](SimThread::Sim& s) {
      Shot out;
      out.intrinsics = s.world.intrinsics();
      out.width = out.height = s.world.image_size();  // the scene camera's images are square
      return out;
    });
    ok_header(res, *req);
    fill_source(res->add_image_sources(), kColourSource, shot, false);
    fill_source(res->add_image_sources(), kDepthSource, shot, true);
    return grpc::Status::OK;
  }

  // One rendered frame answers every request of the call (colour and depth are of the same instant).
  grpc::Status GetImage(grpc::ServerContext* context, const api::GetImageRequest* req,
                        api::GetImageResponse* res) override {
    if (auto s = r_.authorise(context); !s.ok()) return s;
    ImageFault fault = ImageFault::kNone;
    double scale = kDepthScale;
    {
      std::unique_lock<std::mutex> lock(r_.state.mutex);
      ++r_.state.stats.images;
      fault = r_.state.image_fault;
      scale = r_.state.depth_scale;
      if (fault != ImageFault::kNone) r_.state.stats.fault_shown = true;
      if (r_.state.image_delay_s > 0.0 && !hold_back(context, lock)) {
        return {grpc::StatusCode::DEADLINE_EXCEEDED, "SpotEmulator: the image service answered too late"};
      }
    }
    Shot shot = r_.sim.call([](SimThread::Sim& s) {
      Shot out;
      s.image_camera = s.camera_now();
      out.camera = in_flat_body(s.image_camera);
      out.frame = s.world.render();
      out.intrinsics = s.world.intrinsics();
      out.hand = in_flat_body(hand_of(s.robot.ee_pose()));
      out.width = out.frame.rgb.width, out.height = out.frame.rgb.height;
      return out;
    });
    const auto taken = std::chrono::system_clock::now();
    ok_header(res, *req);
    for (const api::ImageRequest& ir : req->image_requests()) {
      api::ImageResponse* r = res->add_image_responses();
      const std::string& name = ir.image_source_name();
      if (name != kColourSource && name != kDepthSource) {
        r->mutable_source()->set_name(name);
        r->set_status(api::ImageResponse::STATUS_UNKNOWN_CAMERA);
        continue;
      }
      const bool depth = name == kDepthSource;
      if (depth && fault == ImageFault::kMissingDepth) {
        r->mutable_source()->set_name(name);
        r->set_status(api::ImageResponse::STATUS_UNKNOWN_CAMERA);
        continue;
      }
      fill_source(r->mutable_source(), name, shot, depth, scale);
      if (!depth && fault == ImageFault::kNoPinhole) r->mutable_source()->clear_pinhole();
      const bool half = depth && fault == ImageFault::kDepthSizeMismatch;
      api::ImageCapture* capture = r->mutable_shot();
      set_timestamp(capture->mutable_acquisition_time(), taken);
      capture->set_frame_name_image_sensor(kSensorFrame);
      fill_frame_tree(capture->mutable_transforms_snapshot(), shot.hand, shot.camera);
      api::Image* image = capture->mutable_image();
      image->set_cols(half ? shot.width / 2 : shot.width);
      image->set_rows(half ? shot.height / 2 : shot.height);
      const api::Image::Format format = ir.image_format();
      if (depth) {
        if (format != api::Image::FORMAT_RAW && format != api::Image::FORMAT_UNKNOWN) {
          r->set_status(api::ImageResponse::STATUS_UNSUPPORTED_IMAGE_FORMAT_REQUESTED);
          continue;
        }
        image->set_format(api::Image::FORMAT_RAW);
        image->set_pixel_format(api::Image::PIXEL_FORMAT_DEPTH_U16);
        image->set_data(depth_u16(half ? every_other_pixel(shot.frame.depth) : shot.frame.depth, scale));
      } else if (format == api::Image::FORMAT_RAW) {
        image->set_format(api::Image::FORMAT_RAW);
        image->set_pixel_format(api::Image::PIXEL_FORMAT_RGB_U8);
        image->set_data(std::string(shot.frame.rgb.pixels.begin(), shot.frame.rgb.pixels.end()));
      } else if (format == api::Image::FORMAT_JPEG || format == api::Image::FORMAT_UNKNOWN) {
        const int quality = ir.quality_percent() > 0.0 ? static_cast<int>(std::lround(ir.quality_percent())) : 75;
        image->set_format(api::Image::FORMAT_JPEG);
        image->set_pixel_format(api::Image::PIXEL_FORMAT_RGB_U8);
        std::string jpeg = encode_jpeg(shot.frame.rgb, quality);
        if (fault == ImageFault::kCorruptJpeg) jpeg.assign(64, '\x5a');  // not a JPEG: no SOI marker
        image->set_data(std::move(jpeg));
      } else {
        r->set_status(api::ImageResponse::STATUS_UNSUPPORTED_IMAGE_FORMAT_REQUESTED);
        continue;
      }
      r->set_status(api::ImageResponse::STATUS_OK);
    }
    return grpc::Status::OK;
  }

 private:
  // Holds the answer back by image_delay_s (a slow service). False when the client's deadline passed first: it has
  // seen the service hang (a fault it can see), and no answer reaches it any more.
  bool hold_back(grpc::ServerContext* context, std::unique_lock<std::mutex>& lock) {
    const auto now = std::chrono::system_clock::now();
    const auto answer = now + std::chrono::duration_cast<std::chrono::system_clock::duration>(
                                  std::chrono::duration<double>(r_.state.image_delay_s));
    const auto deadline = context->deadline();
    r_.state.stopping_changed.wait_until(lock, std::min(answer, deadline), [this] { return r_.state.stopping; });
    if (deadline <= answer && std::chrono::system_clock::now() >= deadline) {
      r_.state.stats.fault_shown = true;
      return false;
    }
    return true;
  }

  struct Shot {
    sim::RgbdFrame frame;
    geometry::PinholeCamera intrinsics;
    Pose camera = Pose::Identity(), hand = Pose::Identity();
    int width = 0, height = 0;
  };

  static void fill_source(api::ImageSource* source, const std::string& name, const Shot& shot, bool depth,
                          double depth_scale = kDepthScale) {
    source->set_name(name);
    source->set_cols(shot.width);
    source->set_rows(shot.height);
    auto* k = source->mutable_pinhole()->mutable_intrinsics();
    k->mutable_focal_length()->set_x(shot.intrinsics.fx);
    k->mutable_focal_length()->set_y(shot.intrinsics.fy);
    k->mutable_principal_point()->set_x(shot.intrinsics.cx);
    k->mutable_principal_point()->set_y(shot.intrinsics.cy);
    if (depth) {
      source->set_depth_scale(depth_scale);
      source->set_image_type(api::ImageSource::IMAGE_TYPE_DEPTH);
      source->add_pixel_formats(api::Image::PIXEL_FORMAT_DEPTH_U16);
      source->add_image_formats(api::Image::FORMAT_RAW);
    } else {
      source->set_image_type(api::ImageSource::IMAGE_TYPE_VISUAL);
      source->add_pixel_formats(api::Image::PIXEL_FORMAT_RGB_U8);
      source->add_image_formats(api::Image::FORMAT_JPEG);
      source->add_image_formats(api::Image::FORMAT_RAW);
    }
  }

  // Every other column and row (ImageFault::kDepthSizeMismatch).
  static io::BasicImage<float> every_other_pixel(const io::BasicImage<float>& depth) {
    io::BasicImage<float> out(depth.width / 2, depth.height / 2, 1);
    for (int y = 0; y < out.height; ++y)
      for (int x = 0; x < out.width; ++x) out.at(x, y) = depth.at(2 * x, 2 * y);
    return out;
  }

  // Metres -> little-endian uint16 at `scale` per metre; 0 (no reading) where nothing was hit or out of range.
  static std::string depth_u16(const io::BasicImage<float>& depth, double scale) {
    std::string out(depth.pixels.size() * 2, '\0');
    for (size_t i = 0; i < depth.pixels.size(); ++i) {
      const float d = depth.pixels[i];
      const double raw = std::isfinite(d) && d > 0.0f ? std::round(d * scale) : 0.0;
      const auto v = static_cast<std::uint16_t>(raw >= 65535.0 ? 0.0 : raw);
      out[2 * i] = static_cast<char>(v & 0xff);
      out[2 * i + 1] = static_cast<char>(v >> 8);
    }
    return out;
  }

  Robot& r_;
};

class RobotCommandService final : public api::RobotCommandService::Service {
 public:
  explicit RobotCommandService(Robot& r) : r_(r) {}
  grpc::Status RobotCommand(grpc::ServerContext* context, const api::RobotCommandRequest* req,
                            api::RobotCommandResponse* res) override {
    if (auto s = r_.authorise(context); !s.ok()) return s;
    ok_header(res, *req);
    if (is_motion(req->command())) {
      std::lock_guard<std::mutex> lock(r_.state.mutex);
      ++r_.state.stats.motion_commands;
      if (r_.state.stats.fault_shown) ++r_.state.stats.motion_commands_after_fault;
    }
    const std::string refused = accept(*req, res);
    if (!refused.empty()) {
      std::lock_guard<std::mutex> lock(r_.state.mutex);
      ++r_.state.stats.refused_commands;
      r_.state.stats.fault_shown = true;
      res->set_message(refused);
    }
    return grpc::Status::OK;
  }

  grpc::Status RobotCommandFeedback(grpc::ServerContext* context, const api::RobotCommandFeedbackRequest* req,
                                    api::RobotCommandFeedbackResponse* res) override {
    if (auto s = r_.authorise(context); !s.ok()) return s;
    RobotCommandRecord rec;
    bool powered = false;
    {
      std::lock_guard<std::mutex> lock(r_.state.mutex);
      const auto it = r_.state.commands.find(req->robot_command_id());
      if (it == r_.state.commands.end()) {
        error_header(res, *req, "unknown robot_command_id " + std::to_string(req->robot_command_id()));
        return grpc::Status::OK;
      }
      rec = it->second;
      powered = r_.state.motors_on;
    }
    ok_header(res, *req);
    using Kind = RobotCommandRecord::Kind;
    using FS = api::RobotCommandFeedbackStatus;
    const FS::Status status = rec.overridden ? FS::STATUS_COMMAND_OVERRIDDEN
                              : powered      ? FS::STATUS_PROCESSING
                                             : FS::STATUS_ROBOT_FROZEN;
    if (status == FS::STATUS_ROBOT_FROZEN) shown();
    api::RobotCommandFeedback* fb = res->mutable_feedback();
    switch (rec.kind) {
      case Kind::kArmCartesian: {
        api::ArmCommand::Feedback* arm = fb->mutable_synchronized_feedback()->mutable_arm_command_feedback();
        arm->set_status(rec.timed_out && status == FS::STATUS_PROCESSING ? FS::STATUS_COMMAND_TIMED_OUT : status);
        const bool moving =
            !rec.stalled && r_.sim.call([&](SimThread::Sim& s) { return s.robot.moving_command() == rec.sim_id; });
        using CF = api::ArmCartesianCommand::Feedback;
        CF::Status cs = moving ? CF::STATUS_IN_PROGRESS : CF::STATUS_TRAJECTORY_COMPLETE;
        if (rec.stalled) cs = SteadyClock::now() < rec.due ? CF::STATUS_IN_PROGRESS : CF::STATUS_TRAJECTORY_STALLED;
        arm->mutable_arm_cartesian_feedback()->set_status(cs);
        if (arm->status() != FS::STATUS_PROCESSING && arm->status() != FS::STATUS_COMMAND_OVERRIDDEN) shown();
        if (cs == CF::STATUS_TRAJECTORY_STALLED) shown();
        break;
      }
      case Kind::kArmNamed: {
        api::ArmCommand::Feedback* arm = fb->mutable_synchronized_feedback()->mutable_arm_command_feedback();
        arm->set_status(status);
        arm->mutable_named_arm_position_feedback()->set_status(
            SteadyClock::now() < rec.due ? api::NamedArmPositionsCommand::Feedback::STATUS_IN_PROGRESS
                                         : api::NamedArmPositionsCommand::Feedback::STATUS_COMPLETE);
        break;
      }
      case Kind::kArmStop: {
        api::ArmCommand::Feedback* arm = fb->mutable_synchronized_feedback()->mutable_arm_command_feedback();
        arm->set_status(status);
        arm->mutable_arm_stop_feedback();
        break;
      }
      case Kind::kGripper: {
        auto* g = fb->mutable_synchronized_feedback()->mutable_gripper_command_feedback();
        g->set_status(status);
        g->mutable_claw_gripper_feedback()->set_status(api::ClawGripperCommand::Feedback::STATUS_AT_GOAL);
        break;
      }
      case Kind::kMobility: {
        auto* m = fb->mutable_synchronized_feedback()->mutable_mobility_command_feedback();
        m->set_status(status);
        m->mutable_stand_feedback()->set_status(SteadyClock::now() < rec.due
                                                    ? api::StandCommand::Feedback::STATUS_IN_PROGRESS
                                                    : api::StandCommand::Feedback::STATUS_IS_STANDING);
        break;
      }
      case Kind::kSafePowerOff: {
        auto* f = fb->mutable_full_body_feedback();
        f->set_status(FS::STATUS_PROCESSING);
        f->mutable_safe_power_off_feedback()->set_status(api::SafePowerOffCommand::Feedback::STATUS_POWERED_OFF);
        break;
      }
      case Kind::kFullBodyStop: {
        auto* f = fb->mutable_full_body_feedback();
        f->set_status(FS::STATUS_PROCESSING);
        f->mutable_stop_feedback();
        break;
      }
    }
    return grpc::Status::OK;
  }

  // An arm pose or a gripper move: what the soak counts after a fault (SpotEmulatorStats).
  static bool is_motion(const api::RobotCommand& cmd) {
    if (!cmd.has_synchronized_command()) return false;
    const auto& sc = cmd.synchronized_command();
    return sc.has_gripper_command() || (sc.has_arm_command() && sc.arm_command().has_arm_cartesian_command());
  }

 private:
  void shown() {
    std::lock_guard<std::mutex> lock(r_.state.mutex);
    r_.state.stats.fault_shown = true;
  }

  // Checks and carries out one RobotCommand; returns why it was refused ("" when accepted).
  // When a stand or a named arm move started now completes (wall clock, scaled as the physics).
  SteadyClock::time_point posture_due() const {
    return SteadyClock::now() + std::chrono::duration_cast<SteadyClock::duration>(
                                    std::chrono::duration<double>(kPostureSeconds / r_.options.time_scale));
  }

  std::string accept(const api::RobotCommandRequest& req, api::RobotCommandResponse* res) {
    using Kind = RobotCommandRecord::Kind;
    const api::RobotCommand& cmd = req.command();
    std::unique_lock<std::mutex> lock(r_.state.mutex);
    auto refuse = [&](api::RobotCommandResponse::Status status, std::string why) {
      res->set_status(status);
      return why;
    };
    *res->mutable_lease_use_result() = r_.state.check_lease(req.lease());
    if (res->lease_use_result().status() != api::LeaseUseResult::STATUS_OK) {
      return refuse(api::RobotCommandResponse::STATUS_UNKNOWN,
                    "lease " + api::LeaseUseResult::Status_Name(res->lease_use_result().status()));
    }
    if (!req.clock_identifier().empty() && req.clock_identifier() != kClockId) {
      return refuse(api::RobotCommandResponse::STATUS_NO_TIMESYNC, "unknown clock_identifier");
    }
    std::vector<RobotCommandRecord> records;  // one command id covers them all; feedback reports the first
    std::function<void(SimThread::Sim&)> act;
    if (cmd.has_full_body_command()) {
      const auto& fb = cmd.full_body_command();
      RobotCommandRecord rec;
      if (fb.has_safe_power_off_request()) {
        rec.kind = Kind::kSafePowerOff;
        r_.state.motors_on = false;
      } else if (fb.has_stop_request() || fb.has_freeze_request()) {
        rec.kind = Kind::kFullBodyStop;
      } else {
        return refuse(api::RobotCommandResponse::STATUS_UNSUPPORTED, "the emulator has no such full-body command");
      }
      records.push_back(rec);
      act = [](SimThread::Sim& s) { s.robot.stop(); };
    } else if (cmd.has_synchronized_command()) {
      const auto& sc = cmd.synchronized_command();
      if (!r_.state.motors_on) return refuse(api::RobotCommandResponse::STATUS_NOT_POWERED_ON, "motors are off");
      std::vector<std::function<void(SimThread::Sim&, RobotCommandRecord&)>> steps;
      if (sc.has_arm_command()) {
        const auto& arm = sc.arm_command();
        RobotCommandRecord rec;
        if (arm.has_arm_cartesian_command()) {
          const auto& c = arm.arm_cartesian_command();
          if (c.root_frame_name() != "flat_body") {
            return refuse(api::RobotCommandResponse::STATUS_UNKNOWN_FRAME,
                          "the emulator takes arm poses in flat_body, not '" + c.root_frame_name() + "'");
          }
          if (c.pose_trajectory_in_task().points_size() == 0) {
            return refuse(api::RobotCommandResponse::STATUS_INVALID_REQUEST, "empty pose trajectory");
          }
          const auto& last = c.pose_trajectory_in_task().points(c.pose_trajectory_in_task().points_size() - 1);
          std::optional<Pose> target = from_proto(last.pose());
          std::optional<Pose> task = c.has_root_tform_task() ? from_proto(c.root_tform_task()) : Pose::Identity();
          std::optional<Pose> tool = c.has_wrist_tform_tool() ? from_proto(c.wrist_tform_tool()) : wrist_to_hand();
          if (!target || !task || !tool) {
            return refuse(api::RobotCommandResponse::STATUS_INVALID_REQUEST, "a pose is not finite or not unit");
          }
          // The trajectory is the tool's (wrist * wrist_tform_tool); the simulated gripper carries the hand.
          const Pose hand = *task * *target * tool->inverse() * wrist_to_hand();  // in flat_body
          const Pose goal = gripper_of(body_in_sim() * hand);
          const double duration = std::max(seconds_of(last.time_since_reference()), 1e-3);
          rec.kind = Kind::kArmCartesian;
          // A goal the arm cannot take (out of reach, or only beyond a joint's limit): Spot accepts the command and
          // its feedback says the trajectory stalled; the emulated arm does not move.
          const auto ik = spot::SpotArmKinematics::inverse(hand, r_.state.arm_joints);
          if (!ik.joints) {
            ++r_.state.stats.unreachable_commands;
            r_.state.stats.last_unreachable = ik.why_not;
          }
          rec.stalled = r_.state.arm_stalled || !ik.joints;
          rec.timed_out = r_.state.arm_times_out;
          rec.due = SteadyClock::now() + std::chrono::duration_cast<SteadyClock::duration>(
                                             std::chrono::duration<double>(duration / r_.options.time_scale));
          ++r_.state.stats.arm_commands;
          steps.push_back([goal, duration](SimThread::Sim& s, RobotCommandRecord& r) {
            if (r.stalled || r.timed_out) {
              s.robot.stop();
            } else {
              r.sim_id = s.robot.send_ee_pose(goal, duration);
            }
          });
        } else if (arm.has_named_arm_position_command()) {
          rec.kind = Kind::kArmNamed;  // ready / stow / carry: the emulated arm stays where it is, after a while
          rec.due = posture_due();
          steps.push_back([](SimThread::Sim& s, RobotCommandRecord&) { s.robot.stop(); });
        } else if (arm.has_arm_stop_command()) {
          rec.kind = Kind::kArmStop;
          steps.push_back([](SimThread::Sim& s, RobotCommandRecord&) { s.robot.stop(); });
        } else {
          return refuse(api::RobotCommandResponse::STATUS_UNSUPPORTED, "the emulator has no such arm command");
        }
        records.push_back(rec);
      }
      if (sc.has_gripper_command()) {
        const auto& g = sc.gripper_command();
        if (!g.has_claw_gripper_command() || g.claw_gripper_command().trajectory().points_size() == 0) {
          return refuse(api::RobotCommandResponse::STATUS_UNSUPPORTED, "only claw gripper trajectories");
        }
        const auto& traj = g.claw_gripper_command().trajectory();
        const double angle = traj.points(traj.points_size() - 1).point();
        if (!std::isfinite(angle)) return refuse(api::RobotCommandResponse::STATUS_INVALID_REQUEST, "angle not finite");
        const double opening = std::clamp(angle / kClawOpenAngle, 0.0, 1.0);
        RobotCommandRecord rec;
        rec.kind = Kind::kGripper;
        records.push_back(rec);
        steps.push_back([opening](SimThread::Sim& s, RobotCommandRecord&) { s.robot.set_gripper(opening); });
      }
      if (sc.has_mobility_command()) {  // stand and the like: the emulated robot has no legs, it stands already
        RobotCommandRecord rec;
        rec.kind = Kind::kMobility;
        rec.due = posture_due();
        records.push_back(rec);
      }
      if (records.empty()) return refuse(api::RobotCommandResponse::STATUS_INVALID_REQUEST, "an empty command");
      // Carried out on the simulation thread; the arm step (if any) is the first and fills records[0].sim_id.
      lock.unlock();
      r_.sim.call([&](SimThread::Sim& s) {
        size_t k = 0;
        for (auto& step : steps) {
          RobotCommandRecord& rec = k < records.size() ? records[k] : records.front();
          step(s, rec);
          ++k;
        }
      });
      lock.lock();
    } else {
      return refuse(api::RobotCommandResponse::STATUS_INVALID_REQUEST, "no command");
    }
    if (act) {
      lock.unlock();
      r_.sim.call(act);
      lock.lock();
    }
    const std::uint32_t id = ++r_.state.next_command_id;
    const RobotCommandRecord& first = records.front();
    const bool arm = first.kind == Kind::kArmCartesian || first.kind == Kind::kArmNamed ||
                     first.kind == Kind::kArmStop || first.kind == Kind::kSafePowerOff ||
                     first.kind == Kind::kFullBodyStop;
    if (arm) {
      if (const auto it = r_.state.commands.find(r_.state.current_arm_command); it != r_.state.commands.end()) {
        it->second.overridden = true;
      }
      r_.state.current_arm_command = id;
    }
    r_.state.commands[id] = first;
    res->set_robot_command_id(id);
    res->set_status(api::RobotCommandResponse::STATUS_OK);
    return {};
  }

  Robot& r_;
};

// ---- SpotEmulator ----

struct SpotEmulator::Impl {
  Impl(const sim::TaskSpec& task, SpotEmulatorOptions o)
      : options(std::move(o)),
        sim(sim::jittered(task, options.seed, options.position_jitter, 0.0), options.time_scale, options.track_horizon),
        robot{state, sim, options},
        auth(robot),
        directory(robot),
        robot_id(robot),
        time_sync(robot),
        lease(robot),
        estop(robot),
        power(robot),
        robot_state(robot),
        image(robot),
        command(robot) {
    spot::skip_openssl_cleanup_at_exit();  // before the server's first TLS handshake (openssl_at_exit.hpp)
    if (!(options.time_scale > 0.0) || !std::isfinite(options.time_scale)) {
      throw InvalidArgument("SpotEmulator: time_scale must be positive");
    }
    if (options.certificate_pem.empty() || options.private_key_pem.empty()) {
      throw InvalidArgument("SpotEmulator: a server certificate and key are needed (make_test_certificate())");
    }
    task_spec = sim::jittered(task, options.seed, options.position_jitter, 0.0);
    sim.call([this](SimThread::Sim& s) {
      goal = s.start.goal_rgb;  // the scene camera's, which is the hand camera's at the capture pose
      tool_reach = (gripper_to_hand().inverse() * sim::pinch_in_gripper(s.world)).x();
      s.image_camera = s.world.camera_to_base();
      capture_pose = in_flat_body(s.image_camera) * hand_to_camera().inverse();
      s.hand_camera = options.hand_camera;
    });
    grpc::SslServerCredentialsOptions tls;
    tls.pem_key_cert_pairs.push_back({options.private_key_pem, options.certificate_pem});
    grpc::ServerBuilder builder;
    builder.AddListeningPort(options.host + ":" + std::to_string(options.port), grpc::SslServerCredentials(tls),
                             &bound_port);
    // The SDK's channels ping every 5 s; never answer that with GOAWAY "too_many_pings".
    builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 1000);
    builder.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PING_STRIKES, 0);
    builder.SetMaxReceiveMessageSize(100 << 20);
    builder.SetMaxSendMessageSize(100 << 20);
    for (grpc::Service* s : std::initializer_list<grpc::Service*>{&auth, &directory, &robot_id, &time_sync, &lease,
                                                                  &estop, &power, &robot_state, &image, &command}) {
      builder.RegisterService(s);
    }
    server = builder.BuildAndStart();
    if (!server || bound_port == 0) {
      throw Error("SpotEmulator: cannot listen on " + options.host + ":" + std::to_string(options.port));
    }
    watchdog = std::thread([this] { watch(); });
  }

  ~Impl() {
    {
      std::lock_guard<std::mutex> lock(watch_mutex);
      watch_stop = true;
    }
    watch_wake.notify_one();
    watchdog.join();
    release_held_answers();
    if (server) {
      server->Shutdown(std::chrono::system_clock::now());
      server->Wait();
    }
  }

  // Every 50 ms: an E-Stop that is not NONE cuts motor power and stops the arm; a lease holder silent for
  // comms_timeout_s (a lost connection) stops the arm.
  void watch() {
    std::unique_lock<std::mutex> wl(watch_mutex);
    while (!watch_wake.wait_for(wl, std::chrono::milliseconds(50), [this] { return watch_stop; })) {
      bool stop_arm = false;
      {
        std::lock_guard<std::mutex> lock(state.mutex);
        const auto now = SteadyClock::now();
        if (state.motors_on && state.stop_level(now) != api::ESTOP_LEVEL_NONE) {
          state.motors_on = false;
          state.stats.motors_cut_by_estop = true;
          stop_arm = true;
        }
        const double silent = std::chrono::duration<double>(now - state.last_retain).count();
        if (state.lease_held && state.lease_owner != "tablet" && !state.comms_stop_done &&
            silent > options.comms_timeout_s) {
          state.comms_stop_done = true;
          state.stats.arm_stopped_by_comms_loss = true;
          stop_arm = true;
        }
      }
      if (stop_arm) sim.call([](SimThread::Sim& s) { s.robot.stop(); });
    }
  }

  void release_held_answers() {
    {
      std::lock_guard<std::mutex> lock(state.mutex);
      state.stopping = true;
    }
    state.stopping_changed.notify_all();
  }

  SpotEmulatorOptions options;
  sim::TaskSpec task_spec;
  RobotState state;
  SimThread sim;
  Robot robot;
  AuthService auth;
  DirectoryService directory;
  RobotIdService robot_id;
  TimeSyncService time_sync;
  LeaseService lease;
  EstopService estop;
  PowerService power;
  RobotStateService robot_state;
  ImageService image;
  RobotCommandService command;
  std::unique_ptr<grpc::Server> server;
  int bound_port = 0;
  io::Image goal;
  double tool_reach = 0.0;
  Pose capture_pose = Pose::Identity();
  std::mutex watch_mutex;
  std::condition_variable watch_wake;
  bool watch_stop = false;
  std::thread watchdog;
};

SpotEmulator::SpotEmulator(const sim::TaskSpec& task, SpotEmulatorOptions options)
    : impl_(std::make_unique<Impl>(task, std::move(options))) {}
SpotEmulator::~SpotEmulator() = default;

const std::string& SpotEmulator::host() const { return impl_->options.host; }
int SpotEmulator::port() const { return impl_->bound_port; }
const SpotEmulatorOptions& SpotEmulator::options() const { return impl_->options; }
const io::Image& SpotEmulator::goal_image() const { return impl_->goal; }
double SpotEmulator::tool_reach() const { return impl_->tool_reach; }
Pose SpotEmulator::capture_pose() const { return impl_->capture_pose; }

Tracks SpotEmulator::ground_truth_tracks(const Points2f& queries, const std::optional<Pose>& camera) {
  return impl_->sim.call([&](SimThread::Sim& s) {
    s.world.set_camera_pose(camera ? body_in_sim() * *camera : s.image_camera);
    return s.world.ground_truth_tracks(queries, s.start.states);
  });
}

sim::SuccessReport SpotEmulator::evaluate() {
  return impl_->sim.call([](SimThread::Sim& s) {
    s.robot.run_for(0.5);
    return sim::evaluate(s.world, s.task, s.start.object_start);
  });
}

Pose SpotEmulator::hand_pose() {
  return impl_->sim.call([](SimThread::Sim& s) { return in_flat_body(hand_of(s.robot.ee_pose())); });
}

bool SpotEmulator::arm_moving() {
  return impl_->sim.call([](SimThread::Sim& s) { return s.robot.moving_command().has_value(); });
}

SpotEmulatorStats SpotEmulator::stats() const {
  std::lock_guard<std::mutex> lock(impl_->state.mutex);
  return impl_->state.stats;
}

void SpotEmulator::take_lease_elsewhere() {
  std::lock_guard<std::mutex> lock(impl_->state.mutex);
  ++impl_->state.lease_root;
  impl_->state.lease_held = true;
  impl_->state.lease_owner = "tablet";
  impl_->state.last_retain = SteadyClock::now() + std::chrono::hours(24);  // it keeps retaining
}

void SpotEmulator::set_estop(bool engaged) {
  std::lock_guard<std::mutex> lock(impl_->state.mutex);
  impl_->state.external_estop = engaged;
}

void SpotEmulator::stall_arm(bool stalled) {
  std::lock_guard<std::mutex> lock(impl_->state.mutex);
  impl_->state.arm_stalled = stalled;
}

void SpotEmulator::set_image_fault(ImageFault fault) {
  std::lock_guard<std::mutex> lock(impl_->state.mutex);
  impl_->state.image_fault = fault;
}

void SpotEmulator::set_depth_scale(double raw_per_metre) {
  if (!(raw_per_metre >= 100.0 && raw_per_metre <= 10000.0)) {
    throw InvalidArgument("SpotEmulator::set_depth_scale: " + std::to_string(raw_per_metre) +
                          " raw units per metre is outside 100..10000");
  }
  std::lock_guard<std::mutex> lock(impl_->state.mutex);
  impl_->state.depth_scale = raw_per_metre;
}

void SpotEmulator::time_out_arm(bool timed_out) {
  std::lock_guard<std::mutex> lock(impl_->state.mutex);
  impl_->state.arm_times_out = timed_out;
}

bool SpotEmulator::lease_held() const {
  std::lock_guard<std::mutex> lock(impl_->state.mutex);
  return impl_->state.lease_held;
}

std::string SpotEmulator::lease_holder() const {
  std::lock_guard<std::mutex> lock(impl_->state.mutex);
  return impl_->state.lease_held ? impl_->state.lease_owner : std::string();
}

void SpotEmulator::delay_images(double seconds) {
  if (!(seconds >= 0.0 && seconds <= 3600.0)) {
    throw InvalidArgument("SpotEmulator::delay_images: " + std::to_string(seconds) + " s is outside 0..3600");
  }
  std::lock_guard<std::mutex> lock(impl_->state.mutex);
  impl_->state.image_delay_s = seconds;
}

void SpotEmulator::drop_connections() {
  {
    std::lock_guard<std::mutex> lock(impl_->state.mutex);
    impl_->state.stats.fault_shown = true;  // nothing the client sends from now on arrives
  }
  impl_->release_held_answers();
  if (impl_->server) impl_->server->Shutdown(std::chrono::system_clock::now());
}

// ---- Test certificate ----

namespace {

std::string read_text(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  if (!f) throw IoError(p.string() + ": cannot read");
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

}  // namespace

TestCertificate make_test_certificate() {
  namespace fs = std::filesystem;
  char pattern[] = "/tmp/t2a-spot-cert-XXXXXX";
  const char* made = mkdtemp(pattern);
  if (made == nullptr) throw IoError("make_test_certificate: cannot make a temporary folder");
  const fs::path dir(made);
  const std::string d = dir.string();
  {
    std::ofstream ext(dir / "server.ext");
    ext << "subjectAltName=DNS:api.spot.robot,DNS:auth.spot.robot,DNS:id.spot.robot,DNS:*.spot.robot\n"
           "basicConstraints=CA:FALSE\nkeyUsage=critical,digitalSignature,keyEncipherment\n"
           "extendedKeyUsage=serverAuth\n";
  }
  const std::string ec = " -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes";
  const std::string commands =
      "cd '" + d + "' && openssl req -x509" + ec +
      " -keyout ca.key -out ca.pem -days 2 -subj '/CN=track2act Spot emulator test CA'"
      " -addext basicConstraints=critical,CA:TRUE -addext keyUsage=critical,keyCertSign,cRLSign"
      " && openssl req" +
      ec +
      " -keyout server.key -out server.csr -subj '/CN=api.spot.robot'"
      " && openssl x509 -req -in server.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out server.pem -days 2"
      " -extfile server.ext";
  // Every command's output into the log (a redirection after the last && would catch the last one's only).
  const int rc = std::system(("{ " + commands + "; } >'" + d + "/openssl.log' 2>&1").c_str());
  if (rc != 0) {
    std::string log;
    try {
      log = read_text(dir / "openssl.log");
    } catch (const std::exception&) {
    }
    fs::remove_all(dir);
    throw Error("make_test_certificate: openssl failed (is the openssl command installed?): " + log);
  }
  TestCertificate cert{read_text(dir / "ca.pem"), read_text(dir / "server.pem"), read_text(dir / "server.key")};
  fs::remove_all(dir);
  return cert;
}

}  // namespace t2a::spot_emulator
