// Tasks for the simulated robot: a scene, a goal state of one object (a joint value for a drawer or
// door, a move and turn for a free object) and success thresholds. The goal image is rendered from
// the goal state. Levels follow the paper's generalisation levels: MG (seen objects, new placement),
// G (new instances of seen kinds), CG (seen kinds in new combinations), TG (unseen object kinds).
#pragma once

#include "sim_world.hpp"

#include <track2act/io/json_file.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <string>

namespace t2a::sim {

struct GoalSpec {
  std::string object;
  // Articulated objects: the joint value to reach (m for a drawer, rad for a door).
  double joint = 0.0;
  // Free objects: translation in the base frame and turn about the vertical, from the start pose.
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  double yaw = 0.0;  // rad
};

struct SuccessSpec {
  double joint_tolerance = 0.03;     // m or rad
  double position_tolerance = 0.03;  // m
  double yaw_tolerance = 0.26;       // rad (15 deg)
};

struct TaskSpec {
  std::string name;
  std::string level;  // MG, G, CG or TG
  std::string description;
  SceneSpec scene;
  GoalSpec goal;
  SuccessSpec success;
};

inline std::string joint_name(const ObjectSpec& o) {
  return o.name + (o.kind == ObjectKind::kDrawer ? "_slide" : "_hinge");
}

inline TaskSpec task_from_json(const nlohmann::json& j, const std::string& source) {
  if (!j.is_object()) throw FormatError(source + ": a task must be a JSON object");
  TaskSpec t;
  auto text = [&](const char* key) {
    if (!j.contains(key) || !j[key].is_string()) throw FormatError(source + ": missing string '" + key + "'");
    return j[key].get<std::string>();
  };
  t.name = text("name");
  t.level = text("level");
  if (t.level != "MG" && t.level != "G" && t.level != "CG" && t.level != "TG") {
    throw FormatError(source + ": level must be MG, G, CG or TG, got '" + t.level + "'");
  }
  t.description = j.value("description", std::string{});
  if (!j.contains("scene")) throw FormatError(source + ": missing 'scene'");
  t.scene = scene_from_json(j["scene"], source + ": scene");
  if (!j.contains("goal") || !j["goal"].is_object()) throw FormatError(source + ": missing object 'goal'");
  const auto& g = j["goal"];
  if (!g.contains("object") || !g["object"].is_string()) throw FormatError(source + ": goal needs 'object'");
  t.goal.object = g["object"];
  const ObjectSpec& o = [&]() -> const ObjectSpec& {
    try {
      return t.scene.object(t.goal.object);
    } catch (const NotFoundError&) {
      throw FormatError(source + ": goal object '" + t.goal.object + "' is not in the scene");
    }
  }();
  const std::string where = source + ": goal";
  if (is_articulated(o.kind)) {
    // "joint" in SI units (m for a drawer, rad for a door) or "joint_deg" for a door.
    if (g.contains("joint_deg") && o.kind == ObjectKind::kDoor) {
      t.goal.joint = detail::json_number(g, "joint_deg", 0.0, where) * M_PI / 180.0;
    } else if (g.contains("joint")) {
      t.goal.joint = detail::json_number(g, "joint", 0.0, where);
    } else {
      throw FormatError(where + ": a " + std::string(to_string(o.kind)) + " goal needs 'joint'");
    }
    const double limit = o.kind == ObjectKind::kDrawer ? kDrawerTravel : kDoorMaxAngle;
    if (t.goal.joint < 0.0 || t.goal.joint > limit) {
      throw FormatError(where + ": joint goal " + std::to_string(t.goal.joint) + " outside 0.." + std::to_string(limit));
    }
  } else {
    if (g.contains("translation")) t.goal.translation = detail::json_vector(g, "translation", 3, where);
    t.goal.yaw = detail::json_number(g, "yaw_deg", 0.0, where) * M_PI / 180.0;
  }
  if (j.contains("success")) {
    const auto& s = j["success"];
    t.success.joint_tolerance = detail::json_number(s, "joint_tolerance", t.success.joint_tolerance, source);
    t.success.position_tolerance = detail::json_number(s, "position_tolerance", t.success.position_tolerance, source);
    t.success.yaw_tolerance = detail::json_number(s, "yaw_tolerance_deg", t.success.yaw_tolerance * 180 / M_PI, source) * M_PI / 180;
  }
  return t;
}

inline TaskSpec load_task(const std::string& path) {
  return task_from_json(io::read_json_file(path), path);
}

// The goal pose of a free object from its start pose: translated, then turned about the vertical.
inline Pose goal_pose(const Pose& start, const GoalSpec& goal) {
  Pose p = start;
  p.translation() += goal.translation;
  p.linear() = Eigen::AngleAxisd(goal.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() * start.linear();
  return p;
}

// Puts the world in the task's goal state (from the start state it is in now).
inline void apply_goal(SimWorld& world, const TaskSpec& task, const Pose& start_pose) {
  const ObjectSpec& o = task.scene.object(task.goal.object);
  if (is_articulated(o.kind)) {
    world.set_joint_value(joint_name(o), task.goal.joint);
  } else {
    world.set_free_pose(o.name, goal_pose(start_pose, task.goal));
  }
}

// H states from the start state (the world's current one) to the goal, the object's joint value or
// pose interpolated linearly (slerp for the turn); for ground-truth tracks. Restores the start state.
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
      GoalSpec partial = task.goal;
      partial.translation *= s;
      partial.yaw *= s;
      world.set_free_pose(o.name, goal_pose(start_pose, partial));
    }
    states.push_back(world.save());
  }
  world.restore(start);
  return states;
}

struct SuccessReport {
  bool success = false;
  double joint_error = 0.0, position_error = 0.0, yaw_error = 0.0;
};

// Compares the world's current state with the goal; `start_pose` is the object's pose at the start.
inline SuccessReport evaluate(const SimWorld& world, const TaskSpec& task, const Pose& start_pose) {
  const ObjectSpec& o = task.scene.object(task.goal.object);
  SuccessReport r;
  if (is_articulated(o.kind)) {
    r.joint_error = std::abs(world.joint_value(joint_name(o)) - task.goal.joint);
    r.success = r.joint_error <= task.success.joint_tolerance;
    return r;
  }
  const Pose goal = goal_pose(start_pose, task.goal);
  const Pose now = world.body_pose(o.name);
  r.position_error = (now.translation() - goal.translation()).head<2>().norm();
  // Yaw error about the vertical; a cylinder's yaw is irrelevant (it is symmetric).
  const Eigen::Matrix3d delta = now.linear() * goal.linear().transpose();
  r.yaw_error = o.kind == ObjectKind::kCylinder ? 0.0 : std::abs(std::atan2(delta(1, 0), delta(0, 0)));
  r.success = r.position_error <= task.success.position_tolerance && r.yaw_error <= task.success.yaw_tolerance;
  return r;
}

}  // namespace t2a::sim
