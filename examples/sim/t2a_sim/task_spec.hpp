// Task files of the simulated robot: a scene, a goal state of one object (a joint value for a drawer or
// door, a move and turn for a free object) and success thresholds. Levels follow the paper's
// generalisation levels: MG (seen objects, new placement), G (new instances of seen kinds), CG (seen
// kinds in new combinations), TG (unseen object kinds). Reading and validating a task needs no simulator
// (this header is what the task-file fuzzer exercises); tasks.hpp runs them.
#pragma once

#include "scene.hpp"
#include "variation_spec.hpp"

#include <track2act/io/json_fields.hpp>
#include <track2act/io/json_file.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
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
  double position_tolerance = 0.03;  // m, in 3D
  double rotation_tolerance = 0.26;  // rad (15 deg), the angle on SO(3) (tasks.hpp: rotation_error)
};

struct TaskSpec {
  std::string name;
  std::string level;  // MG, G, CG or TG
  std::string description;
  SceneSpec scene;
  GoalSpec goal;
  SuccessSpec success;
  Variation variation;  // the task file's "variation" (none by default); t2a-eval's --vary overrides it by factor
};

// The joint limit of an articulated object (m for a drawer's slide, rad for a door's hinge).
inline double joint_limit(ObjectKind kind) { return kind == ObjectKind::kDrawer ? kDrawerTravel : kDoorMaxAngle; }

// A task the robot can attempt: its scene is valid (validate_scene), the goal object is in it, an articulated
// goal lies within the joint's travel, a free object's goal position lies on the table, inside the camera's
// view and the robot's workspace, its turn within half a turn, and every tolerance is positive and below
// the size of the motion it judges. Errors name the task file's field and the limit.
inline void validate_task(const TaskSpec& t, const std::string& source) {
  const auto fail = [&](const std::string& field, const std::string& what) {
    throw FormatError(source + ": " + field + ": " + what);
  };
  validate_scene(t.scene, source + ": scene");
  const ObjectSpec* o = t.scene.find(t.goal.object);
  if (o == nullptr) fail("goal.object", "'" + t.goal.object + "' is not in the scene");
  if (is_articulated(o->kind)) {
    const double limit = joint_limit(o->kind);
    if (!(t.goal.joint >= 0.0 && t.goal.joint <= limit)) {
      fail("goal.joint", "joint goal " + std::to_string(t.goal.joint) + " outside 0.." + std::to_string(limit) +
                             (o->kind == ObjectKind::kDrawer ? " m" : " rad"));
    }
    if (!(t.success.joint_tolerance > 0.0 && t.success.joint_tolerance <= limit)) {
      fail("success.joint_tolerance",
           std::to_string(t.success.joint_tolerance) + " outside (0, " + std::to_string(limit) + "]");
    }
    return;
  }
  const Eigen::Vector3d& d = t.goal.translation;
  if (!(std::abs(d.z()) <= 0.3))
    fail("goal.translation", "lifts the object " + std::to_string(d.z()) + " m (at most 0.3 m)");
  const Eigen::Vector2d to = o->position + d.head<2>();
  const Eigen::Vector3d to_centre(to.x(), to.y(), o->size.z() + d.z());
  if (!detail::on_table(to)) {
    fail("goal.translation", "moves the " + std::string(to_string(o->kind)) + " to " + detail::xy_text(to) +
                                 " m, off the table (" + detail::table_text() + ")");
  }
  if (!robot_workspace().contains(to_centre)) {
    fail("goal.translation", "moves the " + std::string(to_string(o->kind)) + " to " + detail::xy_text(to) +
                                 " m, outside the robot's workspace (x 0.05..1.2, y -0.6..0.6, z 0..0.8 m)");
  }
  if (!camera_sees(t.scene.camera, to_centre)) {
    fail("goal.translation", "moves the " + std::string(to_string(o->kind)) + " to " + detail::xy_text(to) +
                                 " m, outside the camera's view");
  }
  if (!(std::abs(t.goal.yaw) <= M_PI)) fail("goal.yaw_deg", "outside -180..180");
  if (!(t.success.position_tolerance > 0.0 && t.success.position_tolerance <= 0.5)) {
    fail("success.position_tolerance", std::to_string(t.success.position_tolerance) + " m outside (0, 0.5]");
  }
  if (!(t.success.rotation_tolerance > 0.0 && t.success.rotation_tolerance <= M_PI)) {
    fail("success.rotation_tolerance_deg",
         std::to_string(t.success.rotation_tolerance * 180.0 / M_PI) + " outside (0, 180]");
  }
}

// Reads a task (validate_task); every wrong type, missing field or limit is a FormatError naming the field.
inline TaskSpec task_from_json(const nlohmann::json& json, const std::string& source) {
  const io::JsonField j(json, source);
  if (!j.is_object()) j.fail("a task must be a JSON object");
  TaskSpec t;
  t.name = j["name"].string();
  t.level = j["level"].string();
  if (t.level != "MG" && t.level != "G" && t.level != "CG" && t.level != "TG") {
    j["level"].fail("must be MG, G, CG or TG, got '" + t.level + "'");
  }
  t.description = j.string_or("description", "");
  t.scene = scene_from_json(j["scene"]);
  const io::JsonField g = j["goal"].expect_object();
  t.goal.object = g["object"].string();
  const ObjectSpec* o = t.scene.find(t.goal.object);
  if (o == nullptr) g["object"].fail("goal object '" + t.goal.object + "' is not in the scene");
  if (is_articulated(o->kind)) {
    // "joint" in SI units (m for a drawer, rad for a door) or "joint_deg" for a door.
    if (g.has("joint_deg") && o->kind == ObjectKind::kDoor) {
      t.goal.joint = g["joint_deg"].number() * M_PI / 180.0;
    } else if (g.has("joint")) {
      t.goal.joint = g["joint"].number();
    } else {
      g.fail("a " + std::string(to_string(o->kind)) + " goal needs 'joint'");
    }
  } else {
    if (g.has("translation")) t.goal.translation = detail::json_vector(g["translation"], 3);
    t.goal.yaw = g.number_or("yaw_deg", 0.0) * M_PI / 180.0;
  }
  if (j.has("success")) {
    const io::JsonField s = j["success"].expect_object();
    t.success.joint_tolerance = s.number_or("joint_tolerance", t.success.joint_tolerance);
    t.success.position_tolerance = s.number_or("position_tolerance", t.success.position_tolerance);
    // Success was once judged on the yaw alone; a file that still says so is told what the key means now.
    if (s.has("yaw_tolerance_deg")) {
      s["yaw_tolerance_deg"].fail("renamed rotation_tolerance_deg: the whole rotation is judged (its angle on SO(3))");
    }
    t.success.rotation_tolerance =
        s.number_or("rotation_tolerance_deg", t.success.rotation_tolerance * 180 / M_PI) * M_PI / 180;
  }
  if (j.has("variation")) t.variation = variation_from_json(j["variation"]);
  validate_task(t, source);
  return t;
}

inline TaskSpec load_task(const std::string& path) { return task_from_json(io::read_json_file(path), path); }

}  // namespace t2a::sim
