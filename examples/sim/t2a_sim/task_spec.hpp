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
  // Articulated objects: the joint value to reach (m for a drawer, rad for a door or lid).
  double joint = 0.0;
  // Free objects: translation in the base frame and turn about the vertical, from the start pose, then a tilt about
  // a horizontal axis of the base frame (a pour), all about the object's origin.
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  double yaw = 0.0;                                      // rad
  double tilt = 0.0;                                     // rad
  Eigen::Vector3d tilt_axis = Eigen::Vector3d::UnitX();  // unit, horizontal
  // Or a place on a stand: the object rests on the top of the stand named `onto`, its origin `place_offset` (in the
  // stand's frame) from the top's centre. The translation then follows from where the stand and the object are.
  std::string onto;
  Eigen::Vector2d place_offset = Eigen::Vector2d::Zero();
  // m the way to the goal rises above the straight line at its middle (a parabola): how a hand lifts an object over
  // a stand's edge. The oracle tracks and the expert follow it; the goal state does not depend on it.
  double clearance = 0.0;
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

// The joint limit of an articulated object (m for a drawer's slide, rad for a door's or a lid's hinge).
inline double joint_limit(ObjectKind kind) {
  return kind == ObjectKind::kDrawer ? kDrawerTravel : kind == ObjectKind::kLid ? kLidMaxAngle : kDoorMaxAngle;
}

// Where a free object's origin rests on the table (its height above the table top).
inline double rest_height(const ObjectSpec& o) { return o.size.z(); }

// The top of a stand above the table (m).
inline double stand_top(const ObjectSpec& stand) { return 2.0 * stand.size.z(); }

// Where a place on a stand puts the object's origin, in the base frame (the object upright on the stand's top).
inline Eigen::Vector3d place_on_stand(const ObjectSpec& object, const ObjectSpec& stand,
                                      const Eigen::Vector2d& offset) {
  const Eigen::Vector2d xy = stand.position + Eigen::Rotation2Dd(stand.yaw) * offset;
  return {xy.x(), xy.y(), stand_top(stand) + rest_height(object)};
}

// The goal's translation of a free object from its place in the scene as written (for a place on a stand, from the
// stand's; tasks.hpp's goal_pose takes it from the settled start pose instead).
inline Eigen::Vector3d goal_translation(const TaskSpec& t) {
  if (t.goal.onto.empty()) return t.goal.translation;
  const ObjectSpec& o = t.scene.object(t.goal.object);
  return place_on_stand(o, t.scene.object(t.goal.onto), t.goal.place_offset) -
         Eigen::Vector3d(o.position.x(), o.position.y(), rest_height(o));
}

namespace detail {

// Whether a base-frame point lies above a stand's footprint and below its top (inside it).
inline bool inside_stand(const ObjectSpec& stand, const Eigen::Vector3d& p) {
  const Eigen::Vector2d local = Eigen::Rotation2Dd(-stand.yaw) * (p.head<2>() - stand.position);
  return std::abs(local.x()) < stand.size.x() && std::abs(local.y()) < stand.size.y() && p.z() < stand_top(stand);
}

}  // namespace detail

// A task the robot can attempt: its scene is valid (validate_scene), the goal object is in it and in the camera's
// view (other objects may stand outside it), an articulated goal lies within the joint's travel, a free object's
// goal position lies on the table, or on a stand's top, inside the camera's view and the robot's workspace, not
// inside a stand, its turn within half a turn and its tilt about a horizontal axis, and every tolerance is positive
// and below the size of the motion it judges. Errors name the task file's field and the limit.
inline void validate_task(const TaskSpec& t, const std::string& source) {
  const auto fail = [&](const std::string& field, const std::string& what) {
    throw FormatError(source + ": " + field + ": " + what);
  };
  validate_scene(t.scene, source + ": scene");
  const ObjectSpec* o = t.scene.find(t.goal.object);
  if (o == nullptr) fail("goal.object", "'" + t.goal.object + "' is not in the scene");
  const std::string kind = to_string(o->kind);
  for (size_t i = 0; i < t.scene.objects.size(); ++i) {
    if (&t.scene.objects[i] != o) continue;
    if (!camera_sees(t.scene.camera, object_centre(*o))) {
      fail("scene.objects[" + std::to_string(i) + "].position",
           "the " + kind + " '" + o->name + "' at " + detail::xy_text(o->position) + " m is outside the camera's view");
    }
  }
  if (o->kind == ObjectKind::kStand) fail("goal.object", "'" + o->name + "' is a stand, fixed to the table");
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
  if (!t.goal.onto.empty()) {
    const ObjectSpec* stand = t.scene.find(t.goal.onto);
    if (stand == nullptr) fail("goal.onto", "'" + t.goal.onto + "' is not in the scene");
    if (stand->kind != ObjectKind::kStand)
      fail("goal.onto", "'" + t.goal.onto + "' is a " + to_string(stand->kind) + ", not a stand");
    const Eigen::Vector2d& off = t.goal.place_offset;
    if (!(std::abs(off.x()) <= stand->size.x() && std::abs(off.y()) <= stand->size.y()))
      fail("goal.place_offset", detail::xy_text(off) + " m is off the stand's top (half extents " +
                                    detail::xy_text(stand->size.head<2>()) + " m)");
  }
  const Eigen::Vector3d d = goal_translation(t);
  if (!(std::abs(d.z()) <= 0.3))
    fail("goal.translation", "lifts the object " + std::to_string(d.z()) + " m (at most 0.3 m)");
  const Eigen::Vector2d to = o->position + d.head<2>();
  const Eigen::Vector3d to_centre(to.x(), to.y(), rest_height(*o) + d.z());
  const std::string moves = "moves the " + kind + " to " + detail::xy_text(to) + " m, ";
  if (!detail::on_table(to)) fail("goal.translation", moves + "off the table (" + detail::table_text() + ")");
  if (!robot_workspace().contains(to_centre)) {
    fail("goal.translation", moves + "outside the robot's workspace (x 0.05..1.2, y -0.6..0.6, z 0..0.8 m)");
  }
  if (!camera_sees(t.scene.camera, to_centre)) fail("goal.translation", moves + "outside the camera's view");
  for (const auto& s : t.scene.objects) {
    if (s.kind == ObjectKind::kStand && detail::inside_stand(s, to_centre - Eigen::Vector3d(0, 0, 0.5 * o->size.z())))
      fail("goal.translation", moves + "inside the stand '" + s.name + "' (place it on the top with goal.onto)");
  }
  if (!(std::abs(t.goal.yaw) <= M_PI)) fail("goal.yaw_deg", "outside -180..180");
  if (!(std::abs(t.goal.tilt) <= M_PI)) fail("goal.tilt_deg", "outside -180..180");
  if (!(t.goal.tilt_axis.allFinite() && std::abs(t.goal.tilt_axis.norm() - 1.0) < 1e-9 &&
        std::abs(t.goal.tilt_axis.z()) < 1e-9)) {
    fail("goal.tilt_axis", "must be a horizontal direction (x, y, 0)");
  }
  if (!(t.goal.clearance >= 0.0 && t.goal.clearance <= 0.3))
    fail("goal.clearance", std::to_string(t.goal.clearance) + " m outside 0..0.3");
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
    // "joint" in SI units (m for a drawer, rad for a door or lid) or "joint_deg" for a door or lid.
    if (g.has("joint_deg") && o->kind != ObjectKind::kDrawer) {
      t.goal.joint = g["joint_deg"].number() * M_PI / 180.0;
    } else if (g.has("joint")) {
      t.goal.joint = g["joint"].number();
    } else {
      g.fail("a " + std::string(to_string(o->kind)) + " goal needs 'joint'");
    }
  } else {
    if (g.has("onto")) {
      if (g.has("translation")) g["translation"].fail("a place on a stand ('onto') takes no translation");
      t.goal.onto = g["onto"].string();
      if (g.has("place_offset")) t.goal.place_offset = detail::json_vector(g["place_offset"], 2);
      t.goal.clearance = 0.05;  // over the stand's edge
    }
    if (g.has("translation")) t.goal.translation = detail::json_vector(g["translation"], 3);
    t.goal.yaw = g.number_or("yaw_deg", 0.0) * M_PI / 180.0;
    t.goal.tilt = g.number_or("tilt_deg", 0.0) * M_PI / 180.0;
    if (g.has("tilt_axis")) {
      const Eigen::Vector3d axis = detail::json_vector(g["tilt_axis"], 3);
      if (!(axis.norm() > 1e-9)) g["tilt_axis"].fail("must not be zero");
      t.goal.tilt_axis = axis.normalized();
    }
    t.goal.clearance = g.number_or("clearance", t.goal.clearance);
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
