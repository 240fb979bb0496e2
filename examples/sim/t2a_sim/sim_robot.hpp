// SimRobot: track2act's RobotInterface over a SimWorld. The end effector is the scene's mocap
// gripper: each command moves it on a straight line (and a slerp) from where it is to the target,
// arriving after the command's duration or later when the speed limits demand it, while physics
// steps at the model's 2 ms. Grasping (GraspModel::kWeld, the default) switches on a weld constraint between gripper
// and object when the gripper closes with the pinch point within reach of the object's surface or its handle site (so
// a drawer still slides and a door still swings only along their joints: the weld pulls, the joints constrain), and
// off when it opens. GraspModel::kContact makes no weld: the fingers close on their position actuators and only
// MuJoCo's contacts (the fingers' friction, the squeeze of the actuators) hold what they close on.
#pragma once

#include "sim_world.hpp"

#include <track2act/robot/robot_interface.hpp>
#include <track2act/robot/safety.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <optional>
#include <string>

namespace t2a::sim {

enum class GraspModel { kWeld, kContact };

inline const char* to_string(GraspModel g) { return g == GraspModel::kWeld ? "weld" : "contact"; }

struct SimRobotOptions {
  GraspModel grasp = GraspModel::kWeld;
  double max_speed = 0.5;          // m/s of the gripper
  double max_angular_speed = 2.0;  // rad/s
  double grasp_reach = 0.05;       // m between the pinch site and an object's handle site
  double surface_reach = 0.02;     // m between the pinch site and an object's surface
};

class SimRobot final : public robot::RobotInterface {
 public:
  // A contact grasp needs the scene's gripper on a weld (SceneSpec::gripper_on_weld): refused otherwise.
  explicit SimRobot(SimWorld& world, SimRobotOptions options = {})
      : world_(world),
        options_(options),
        mocap_(world.model()
                   ->body_mocapid[world.id(mjOBJ_BODY, world.scene().gripper_on_weld ? "gripper_target" : "gripper")]) {
    gripper_body_ = world.id(mjOBJ_BODY, "gripper");
    if (world.model()->site_bodyid[world.id(mjOBJ_SITE, "pinch")] != gripper_body_) {
      throw InvalidArgument("SimRobot: the scene's \"pinch\" site is not on the gripper body");
    }
    if (options_.grasp == GraspModel::kContact && !world.scene().gripper_on_weld) {
      throw InvalidArgument(
          "SimRobot: a contact grasp needs the scene's gripper on a weld (SceneSpec::gripper_on_weld)");
    }
  }

  SimWorld& world() { return world_; }

  void activate() override { active_ = true; }
  void deactivate() override {
    stop();
    active_ = false;
  }
  bool is_active() const override { return active_; }
  // The gripper's frame: it approaches along z and closes along y; the tool point is the "pinch" site.
  ToolFrame tool_frame() const override {
    const mjModel* m = world_.model();
    const int site = world_.id(mjOBJ_SITE, "pinch");
    ToolFrame tool;  // the site's position in its body, as the scene file gives it
    tool.tool_in_ee.translation() =
        Eigen::Vector3d(m->site_pos[3 * site], m->site_pos[3 * site + 1], m->site_pos[3 * site + 2]);
    return tool;
  }

  // What the camera's sensor does to every capture (variation.hpp CameraSensor: noise, JPEG, a depth sensor); none:
  // the renderer's exact images.
  void set_sensor(std::function<void(RgbdFrame&)> sensor) { sensor_ = std::move(sensor); }

  robot::Observation capture() override {
    robot::Observation obs;
    RgbdFrame frame = world_.render();
    if (sensor_) sensor_(frame);
    obs.rgb = std::move(frame.rgb);
    obs.depth = std::move(frame.depth);
    obs.intrinsics = world_.intrinsics();
    obs.camera_to_base = world_.camera_to_base();
    obs.ee_in_base = ee_pose();
    obs.gripper_opening = gripper_opening();
    obs.timestamp = world_.time();
    return obs;
  }

  robot::CommandId send_ee_pose(const robot::Pose& target, double duration_s) override {
    if (!active_) return robot::kNoCommand;
    Motion m;
    m.start = ee_pose();
    m.target = target;
    m.t0 = world_.time();
    const double distance = (target.translation() - m.start.translation()).norm();
    const double angle = Eigen::Quaterniond(m.start.linear()).angularDistance(Eigen::Quaterniond(target.linear()));
    m.duration = std::max({duration_s, distance / options_.max_speed, angle / options_.max_angular_speed, 1e-3});
    m.id = ++last_id_;
    motion_ = m;
    return m.id;
  }

  robot::WaitResult wait(robot::CommandId id, double timeout_s) override {
    const double end = world_.time() + timeout_s;
    while (world_.time() < end - 1e-9) {
      if (!motion_ || motion_->id != id)
        return id <= last_id_ && !stopped_id(id) ? robot::WaitResult::kDone : robot::WaitResult::kStopped;
      step();
    }
    return motion_ && motion_->id == id ? robot::WaitResult::kTimeout : robot::WaitResult::kDone;
  }

  void set_gripper(double opening) override {
    if (!active_) return;
    opening = std::clamp(opening, 0.0, 1.0);
    const double q = (1.0 - opening) * kFingerTravel;
    world_.data()->ctrl[0] = q;
    world_.data()->ctrl[1] = q;
    if (options_.grasp == GraspModel::kContact) return;  // the fingers alone
    if (opening < 0.5) {
      if (!grasped_) try_grasp();
    } else {
      release();
    }
  }

  void stop() override {
    if (motion_) stopped_ = motion_->id;
    motion_.reset();
  }

  // Advances physics by one model time step, moving the mocap gripper along the current command.
  void step() {
    if (motion_) {
      const double s = std::clamp((world_.time() - motion_->t0) / motion_->duration, 0.0, 1.0);
      const Eigen::Vector3d p = (1 - s) * motion_->start.translation() + s * motion_->target.translation();
      const Eigen::Quaterniond q =
          Eigen::Quaterniond(motion_->start.linear()).slerp(s, Eigen::Quaterniond(motion_->target.linear()));
      set_mocap(p, q);
      if (s >= 1.0) motion_.reset();
    }
    world_.step();
  }
  // Advances physics by `seconds`.
  void run_for(double seconds) {
    const double end = world_.time() + seconds;
    while (world_.time() < end - 1e-9) step();
  }

  robot::Pose ee_pose() const { return world_.body_pose(gripper_body_); }
  double gripper_opening() const {
    const double q = 0.5 * (world_.joint_value("finger_left") + world_.joint_value("finger_right"));
    return std::clamp(1.0 - q / kFingerTravel, 0.0, 1.0);
  }
  // The object held by the weld, if any (never under GraspModel::kContact).
  std::optional<std::string> grasped() const { return grasped_; }
  // The pose command still moving the gripper, if any (robots that report progress, e.g. the Spot emulator).
  std::optional<robot::CommandId> moving_command() const {
    return motion_ ? std::optional<robot::CommandId>(motion_->id) : std::nullopt;
  }

 private:
  struct Motion {
    robot::CommandId id = 0;
    robot::Pose start, target;
    double t0 = 0.0, duration = 0.0;
  };

  bool stopped_id(robot::CommandId id) const { return stopped_ && *stopped_ == id; }

  void set_mocap(const Eigen::Vector3d& p, const Eigen::Quaterniond& q) {
    double* pos = world_.data()->mocap_pos + 3 * mocap_;
    double* quat = world_.data()->mocap_quat + 4 * mocap_;
    pos[0] = p.x(), pos[1] = p.y(), pos[2] = p.z();
    quat[0] = q.w(), quat[1] = q.x(), quat[2] = q.y(), quat[3] = q.z();
  }

  // Distance from `p` to the nearest geom of `body` (boxes exact; spheres, cylinders and capsules by their
  // bounding boxes), or infinity when the body has no geoms.
  double distance_to_body(int body, const Eigen::Vector3d& p) const {
    const mjModel* m = world_.model();
    const mjData* d = world_.data();
    double best = std::numeric_limits<double>::infinity();
    for (int g = 0; g < m->ngeom; ++g) {
      if (m->geom_bodyid[g] != body) continue;
      const double* sz = m->geom_size + 3 * g;
      Eigen::Vector3d half;
      switch (m->geom_type[g]) {
        case mjGEOM_BOX: half = Eigen::Vector3d(sz[0], sz[1], sz[2]); break;
        case mjGEOM_SPHERE: half = Eigen::Vector3d::Constant(sz[0]); break;
        case mjGEOM_CAPSULE: half = Eigen::Vector3d(sz[0], sz[0], sz[1] + sz[0]); break;
        case mjGEOM_CYLINDER: half = Eigen::Vector3d(sz[0], sz[0], sz[1]); break;
        default: continue;
      }
      const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> R(d->geom_xmat + 9 * g);
      const Eigen::Map<const Eigen::Vector3d> c(d->geom_xpos + 3 * g);
      const Eigen::Vector3d local = R.transpose() * (p - c);
      best = std::min(best, (local - local.cwiseMax(-half).cwiseMin(half)).norm());
    }
    return best;
  }

  // Welds the object whose surface (or handle site) is nearest the pinch point, if within reach.
  void try_grasp() {
    const Eigen::Vector3d pinch = world_.site_position("pinch");
    double best = std::numeric_limits<double>::infinity();
    const ObjectSpec* chosen = nullptr;
    for (const auto& o : world_.scene().objects) {
      if (o.kind == ObjectKind::kStand) continue;  // fixed to the table
      const double to_handle = (world_.site_position(o.name + "_handle") - pinch).norm();
      const double to_surface = distance_to_body(world_.id(mjOBJ_BODY, o.name), pinch);
      // Rank by how far inside its reach each object is.
      const double margin = std::min(to_handle - options_.grasp_reach, to_surface - options_.surface_reach);
      if (margin < 0.0 && margin < best) best = margin, chosen = &o;
    }
    if (chosen == nullptr) return;
    // Weld at the current relative pose: relpose = pose of the object in the gripper frame.
    mjModel* m = world_.model();
    const int eq = world_.id(mjOBJ_EQUALITY, "grasp_" + chosen->name);
    const robot::Pose rel = world_.body_pose(gripper_body_).inverse() * world_.body_pose(chosen->name);
    const Eigen::Quaterniond q(rel.linear());
    double* data = m->eq_data + mjNEQDATA * eq;
    data[0] = data[1] = data[2] = 0.0;  // anchor
    data[3] = rel.translation().x(), data[4] = rel.translation().y(), data[5] = rel.translation().z();
    data[6] = q.w(), data[7] = q.x(), data[8] = q.y(), data[9] = q.z();
    data[10] = 1.0;  // torque scale
    m->eq_active[eq] = 1;
    grasped_ = chosen->name;
  }

  void release() {
    for (int i = 0; i < world_.model()->neq; ++i) world_.model()->eq_active[i] = 0;
    grasped_.reset();
  }

  SimWorld& world_;
  SimRobotOptions options_;
  int mocap_ = -1;
  int gripper_body_ = -1;
  bool active_ = false;
  std::optional<Motion> motion_;
  std::optional<robot::CommandId> stopped_;
  robot::CommandId last_id_ = 0;
  std::optional<std::string> grasped_;
  std::function<void(RgbdFrame&)> sensor_;
};

// The safety limits every simulated episode and demonstration runs under.
inline robot::SafetyLimits default_sim_limits() {
  robot::SafetyLimits l;
  l.workspace = robot_workspace();
  l.max_translation_per_command = 0.05;  // 0.25 m/s at 5 Hz
  l.max_rotation_per_command = 0.3;
  l.watchdog_timeout = 1.0;  // s of simulation time
  return l;
}

}  // namespace t2a::sim
