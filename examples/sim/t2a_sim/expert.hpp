// A scripted expert that knows the true object state: it checks the simulator and the executor (not the learned
// parts), and later provides demonstrations for the residual policy. Waypoints: above the object's handle site
// (pre-grasp), the pinch point on the handle, close, then the grasp carried along the task's interpolated
// object motion to the goal, O_k O_0^-1 e_grasp for the moving body's poses O_k.
#pragma once

#include "sim_robot.hpp"
#include "tasks.hpp"

#include <track2act/policy/open_loop_plan.hpp>

#include <cmath>
#include <vector>

namespace t2a::sim {

struct ExpertOptions {
  int path_steps = 10;      // waypoints along the object's motion
  double pre_grasp = 0.08;  // m above the grasp along the approach axis
  double overshoot = 0.0;   // fraction of the motion added past the goal (e.g. against a door's spring-back)
  double lift = 0.015;      // m a free object is raised while carried (no table friction to twist it)
};

// The pinch point (between the fingertips) in the gripper frame.
inline Eigen::Vector3d pinch_in_gripper(const SimWorld& world) {
  const Pose g = world.body_pose("gripper");
  return g.inverse() * world.site_position("pinch");
}

// The turn about the vertical that puts the gripper's closing axis (its y axis) across the object's narrower
// horizontal side (for a jug: across the body, clear of its handle and spout), the smaller turn of the two that do.
inline double expert_grasp_yaw(const SimWorld& world, const ObjectSpec& o, const Pose& e0) {
  if (is_articulated(o.kind)) return 0.0;  // handles are grasped as the gripper comes
  const Eigen::Matrix3d R = world.body_pose(o.name).linear();
  const bool across_x = o.kind != ObjectKind::kBox || o.size.x() <= o.size.y();
  const Eigen::Vector3d axis = across_x ? R.col(0) : R.col(1);
  const Eigen::Vector3d closing = e0.linear().col(1);
  double yaw = std::atan2(axis.y(), axis.x()) - std::atan2(closing.y(), closing.x());
  while (yaw > M_PI / 2) yaw -= M_PI;  // the fingers are symmetric: +-90 deg at most
  while (yaw < -M_PI / 2) yaw += M_PI;
  return yaw;
}

// Waypoints from the world's current state (the start of an episode), the gripper at `e0`.
inline std::vector<policy::PlanStep> expert_waypoints(SimWorld& world, const TaskSpec& task, const Pose& e0,
                                                      const ExpertOptions& options = {}) {
  const ObjectSpec& o = task.scene.object(task.goal.object);
  Pose grasp = e0;
  grasp.linear() = Eigen::AngleAxisd(expert_grasp_yaw(world, o, e0), Eigen::Vector3d::UnitZ()) * e0.linear();
  grasp.translation() = world.site_position(o.name + "_handle") - grasp.linear() * pinch_in_gripper(world);
  std::vector<policy::PlanStep> w;
  policy::PlanStep pre{grasp, 1.0, policy::PlanPhase::kPreGrasp};
  pre.ee_in_base.translation() -= options.pre_grasp * grasp.linear().col(2);
  w.push_back(pre);
  w.push_back({grasp, 1.0, policy::PlanPhase::kGrasp});
  w.push_back({grasp, 0.0, policy::PlanPhase::kGrasp});
  TaskSpec extended = task;
  extended.goal.joint = task.goal.joint * (1.0 + options.overshoot);
  extended.goal.translation = task.goal.translation * (1.0 + options.overshoot);
  extended.goal.yaw = task.goal.yaw * (1.0 + options.overshoot);
  extended.goal.tilt = task.goal.tilt * (1.0 + options.overshoot);
  const auto states = interpolated_states(world, extended, options.path_steps + 1);
  const SimState now = world.save();
  const Pose o0 = world.body_pose(o.name);
  const Eigen::Vector3d up = is_articulated(o.kind) ? Eigen::Vector3d::Zero() : Eigen::Vector3d(0, 0, options.lift);
  for (size_t k = 1; k < states.size(); ++k) {
    world.restore(states[k]);
    Pose target = world.body_pose(o.name) * o0.inverse() * grasp;
    target.translation() += up;
    w.push_back({target, 0.0, policy::PlanPhase::kMove});
  }
  if (!up.isZero()) {  // set it down again
    policy::PlanStep down = w.back();
    down.ee_in_base.translation() -= up;
    w.push_back(down);
  }
  world.restore(now);
  return w;
}

}  // namespace t2a::sim
