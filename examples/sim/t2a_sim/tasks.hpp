// Tasks for the simulated robot in a world (task_spec.hpp reads and validates them): the goal state
// (the goal image is rendered from it), interpolated ground-truth states and the success test.
#pragma once

#include "sim_world.hpp"
#include "task_spec.hpp"

#include <cmath>
#include <cstdio>
#include <string>

namespace t2a::sim {

inline std::string joint_name(const ObjectSpec& o) {
  return o.name + (o.kind == ObjectKind::kDrawer ? "_slide" : "_hinge");
}

// The pose of a free object a fraction `s` (0..1) of the way from its start pose to its goal: the translation
// (to the stand's top for a place on a stand) and a rise of `clearance` at the middle, the turn about the vertical
// and the tilt, each scaled by s, about the object's origin. At s = 1 the goal pose itself.
inline Pose pose_along_goal(const Pose& start, const TaskSpec& task, double s) {
  const GoalSpec& goal = task.goal;
  Eigen::Vector3d translation = goal.translation;
  if (!goal.onto.empty()) {
    translation = place_on_stand(task.scene.object(goal.object), task.scene.object(goal.onto), goal.place_offset) -
                  start.translation();
  }
  Pose p = start;
  p.translation() += s * translation + Eigen::Vector3d(0, 0, goal.clearance * 4.0 * s * (1.0 - s));
  p.linear() =
      (Eigen::AngleAxisd(s * goal.tilt, goal.tilt_axis) * Eigen::AngleAxisd(s * goal.yaw, Eigen::Vector3d::UnitZ()))
          .toRotationMatrix() *
      start.linear();
  return p;
}

inline Pose goal_pose(const Pose& start, const TaskSpec& task) { return pose_along_goal(start, task, 1.0); }

// Puts the world in the task's goal state (from the start state it is in now).
inline void apply_goal(SimWorld& world, const TaskSpec& task, const Pose& start_pose) {
  const ObjectSpec& o = task.scene.object(task.goal.object);
  if (is_articulated(o.kind)) {
    world.set_joint_value(joint_name(o), task.goal.joint);
  } else {
    world.set_free_pose(o.name, goal_pose(start_pose, task));
  }
}

// H states from the start state (the world's current one) to the goal, the object's joint value interpolated
// linearly or its pose along pose_along_goal; for ground-truth tracks. Restores the start state.
inline std::vector<SimState> interpolated_states(SimWorld& world, const TaskSpec& task, int H) {
  if (H < 2) throw InvalidArgument("interpolated_states: need H >= 2");
  const SimState start = world.save();
  const ObjectSpec& o = task.scene.object(task.goal.object);
  const Pose start_pose = world.body_pose(o.name);
  const double start_joint = is_articulated(o.kind) ? world.joint_value(joint_name(o)) : 0.0;
  std::vector<SimState> states;
  for (int t = 0; t < H; ++t) {
    const double s = static_cast<double>(t) / (H - 1);
    world.restore(start);
    if (is_articulated(o.kind)) {
      world.set_joint_value(joint_name(o), (1 - s) * start_joint + s * task.goal.joint);
    } else {
      world.set_free_pose(o.name, pose_along_goal(start_pose, task, s));
    }
    states.push_back(world.save());
  }
  world.restore(start);
  return states;
}

struct SuccessReport {
  bool success = false;
  double joint_error = 0.0;     // articulated objects: |joint - goal| (m or rad)
  double position_error = 0.0;  // free objects: distance of the body's origin from its goal place, in 3D (m)
  double rotation_error = 0.0;  // free objects: the angle between its rotation and the goal's on SO(3) (rad)
};

// The angle (0..pi) of the rotation between a free object's orientation now and its goal orientation, its
// symmetry respected: a cylinder turned about its own axis is the same cylinder, so only the angle between
// the two axes counts. A block's step and a jug's handle tell every turn apart; a box is held to the same
// rule (a half turn counts, as it would for a labelled box).
inline double rotation_error(ObjectKind kind, const Eigen::Matrix3d& now, const Eigen::Matrix3d& goal) {
  if (kind == ObjectKind::kCylinder)
    return std::atan2(now.col(2).cross(goal.col(2)).norm(), now.col(2).dot(goal.col(2)));
  const Eigen::Quaterniond q(now * goal.transpose());
  return 2.0 * std::atan2(q.vec().norm(), std::abs(q.w()));
}

// Compares the world's current state with the goal; `start_pose` is the object's pose at the start. A free
// object is judged on its whole pose: a goal above the table is not reached by an object left on it, nor
// an upright goal by an object knocked onto its side.
inline SuccessReport evaluate(const SimWorld& world, const TaskSpec& task, const Pose& start_pose) {
  const ObjectSpec& o = task.scene.object(task.goal.object);
  SuccessReport r;
  if (is_articulated(o.kind)) {
    r.joint_error = std::abs(world.joint_value(joint_name(o)) - task.goal.joint);
    r.success = r.joint_error <= task.success.joint_tolerance;
    return r;
  }
  const Pose goal = goal_pose(start_pose, task);
  const Pose now = world.body_pose(o.name);
  r.position_error = (now.translation() - goal.translation()).norm();
  r.rotation_error = rotation_error(o.kind, now.linear(), goal.linear());
  r.success =
      r.position_error <= task.success.position_tolerance && r.rotation_error <= task.success.rotation_tolerance;
  return r;
}

// "joint error 0.012 (tolerance 0.030)" or "position error 0.012 m (tolerance 0.030), rotation error 3.1 deg
// (tolerance 15.0)": what the success test measured, as the programs print it.
inline std::string describe(const SuccessReport& report, const TaskSpec& task) {
  char text[160];
  if (is_articulated(task.scene.object(task.goal.object).kind)) {
    std::snprintf(text, sizeof text, "joint error %.3f (tolerance %.3f)", report.joint_error,
                  task.success.joint_tolerance);
  } else {
    std::snprintf(text, sizeof text, "position error %.3f m (tolerance %.3f), rotation error %.1f deg (tolerance %.1f)",
                  report.position_error, task.success.position_tolerance, report.rotation_error * 180 / M_PI,
                  task.success.rotation_tolerance * 180 / M_PI);
  }
  return text;
}

}  // namespace t2a::sim
