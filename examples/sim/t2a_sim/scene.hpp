// Scenes for the simulated robot: a table in front of the robot base, walls, rigid objects on free
// joints (box, cylinder, jug), articulated ones (drawer on a slide joint, door on a hinge) with
// limits and damping, a mocap-driven two-finger gripper and a fixed RGB-D camera. A SceneSpec
// (readable from JSON) becomes MJCF text, which MuJoCo compiles.
// World frame = robot base frame: x forward (towards the table), y left, z up; the table top is z = 0.
#pragma once

#include <track2act/core/error.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <cmath>
#include <sstream>
#include <string>
#include <vector>

namespace t2a::sim {

enum class ObjectKind { kBox, kCylinder, kJug, kDrawer, kDoor };

inline const char* to_string(ObjectKind k) {
  switch (k) {
    case ObjectKind::kBox: return "box";
    case ObjectKind::kCylinder: return "cylinder";
    case ObjectKind::kJug: return "jug";
    case ObjectKind::kDrawer: return "drawer";
    case ObjectKind::kDoor: return "door";
  }
  return "?";
}

inline bool is_articulated(ObjectKind k) { return k == ObjectKind::kDrawer || k == ObjectKind::kDoor; }

struct ObjectSpec {
  std::string name;
  ObjectKind kind = ObjectKind::kBox;
  Eigen::Vector2d position{0.55, 0.0};  // on the table, base frame (m)
  double yaw = 0.0;                     // rad about z; articulated objects face -x (the robot) at yaw 0
  // Box: half extents. Cylinder and jug: (radius, unused, half height). Drawer: cabinet half extents.
  // Door: (half width, half thickness, half height).
  Eigen::Vector3d size{0.03, 0.03, 0.03};
  Eigen::Vector3d color{0.8, 0.2, 0.2};   // checker colours: texture makes point tracks well defined
  Eigen::Vector3d color2{0.95, 0.9, 0.3};
};

// The default view: close enough that a 6 cm box covers a dozen points of the 20x20 query grid (Algorithm 1
// needs at least 6 on a rigid group), wide enough for every shipped task's objects and their goals.
struct CameraSpec {
  Eigen::Vector3d position{0.22, -0.36, 0.45};
  Eigen::Vector3d target{0.62, 0.02, 0.06};
  double fovy_deg = 40.0;
  int image_size = 256;  // square RGB-D images
};

struct SceneSpec {
  std::vector<ObjectSpec> objects;
  CameraSpec camera;
  Eigen::Vector3d gripper_start{0.35, 0.0, 0.3};
  Eigen::Vector3d light{0.3, -0.2, 1.5};
  Eigen::Vector3d table_color{0.55, 0.45, 0.35};

  const ObjectSpec& object(const std::string& name) const {
    for (const auto& o : objects)
      if (o.name == name) return o;
    throw NotFoundError("scene: no object named '" + name + "'");
  }
};

// Limits of the articulated joints (metres for the drawer slide, radians for the door hinge).
constexpr double kDrawerTravel = 0.25;
constexpr double kDoorMaxAngle = 1.75;
// Finger travel of the gripper: 0 = open, kFingerTravel = closed.
constexpr double kFingerTravel = 0.035;

// ---- JSON -----------------------------------------------------------------------------------------

namespace detail {

inline Eigen::VectorXd json_vector(const nlohmann::json& j, const std::string& key, int n, const std::string& where) {
  if (!j.contains(key)) throw FormatError(where + ": missing '" + key + "'");
  const auto& v = j[key];
  if (!v.is_array() || static_cast<int>(v.size()) != n) {
    throw FormatError(where + ": '" + key + "' must be an array of " + std::to_string(n) + " numbers");
  }
  Eigen::VectorXd out(n);
  for (int i = 0; i < n; ++i) {
    if (!v[static_cast<size_t>(i)].is_number()) throw FormatError(where + ": '" + key + "' holds a non-number");
    out[i] = v[static_cast<size_t>(i)].get<double>();
    if (!std::isfinite(out[i])) throw FormatError(where + ": '" + key + "' is not finite");
  }
  return out;
}

inline double json_number(const nlohmann::json& j, const std::string& key, double fallback, const std::string& where) {
  if (!j.contains(key)) return fallback;
  if (!j[key].is_number() || !std::isfinite(j[key].get<double>())) {
    throw FormatError(where + ": '" + key + "' must be a finite number");
  }
  return j[key].get<double>();
}

}  // namespace detail

inline ObjectSpec object_from_json(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object()) throw FormatError(where + ": an object entry must be a JSON object");
  ObjectSpec o;
  if (!j.contains("name") || !j["name"].is_string() || j["name"].get<std::string>().empty()) {
    throw FormatError(where + ": missing 'name'");
  }
  o.name = j["name"];
  for (char c : o.name) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_')) {
      throw FormatError(where + ": object name '" + o.name + "' may hold only letters, digits and '_'");
    }
  }
  const std::string kind = j.value("kind", std::string{});
  if (kind == "box") o.kind = ObjectKind::kBox;
  else if (kind == "cylinder") o.kind = ObjectKind::kCylinder;
  else if (kind == "jug") o.kind = ObjectKind::kJug;
  else if (kind == "drawer") o.kind = ObjectKind::kDrawer;
  else if (kind == "door") o.kind = ObjectKind::kDoor;
  else throw FormatError(where + ": unknown object kind '" + kind + "' (box, cylinder, jug, drawer, door)");
  o.position = detail::json_vector(j, "position", 2, where);
  o.yaw = detail::json_number(j, "yaw_deg", 0.0, where) * M_PI / 180.0;
  o.size = detail::json_vector(j, "size", 3, where);
  if ((o.size.array() <= 0.0).any() || (o.size.array() > 1.0).any()) {
    throw FormatError(where + ": 'size' entries must lie in (0, 1] m");
  }
  if (j.contains("color")) o.color = detail::json_vector(j, "color", 3, where);
  if (j.contains("color2")) o.color2 = detail::json_vector(j, "color2", 3, where);
  return o;
}

inline SceneSpec scene_from_json(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object()) throw FormatError(where + ": 'scene' must be an object");
  SceneSpec s;
  if (!j.contains("objects") || !j["objects"].is_array() || j["objects"].empty()) {
    throw FormatError(where + ": 'objects' must be a non-empty array");
  }
  for (size_t i = 0; i < j["objects"].size(); ++i) {
    s.objects.push_back(object_from_json(j["objects"][i], where + ": objects[" + std::to_string(i) + "]"));
    for (size_t k = 0; k + 1 < s.objects.size(); ++k) {
      if (s.objects[k].name == s.objects.back().name) {
        throw FormatError(where + ": two objects are named '" + s.objects.back().name + "'");
      }
    }
  }
  if (j.contains("camera")) {
    const auto& c = j["camera"];
    if (c.contains("position")) s.camera.position = detail::json_vector(c, "position", 3, where + ": camera");
    if (c.contains("target")) s.camera.target = detail::json_vector(c, "target", 3, where + ": camera");
    s.camera.fovy_deg = detail::json_number(c, "fovy_deg", s.camera.fovy_deg, where + ": camera");
  }
  if (j.contains("gripper_start")) s.gripper_start = detail::json_vector(j, "gripper_start", 3, where);
  return s;
}

// ---- MJCF -----------------------------------------------------------------------------------------

namespace detail {

inline std::string vec(const Eigen::Ref<const Eigen::VectorXd>& v) {
  std::ostringstream s;
  s.precision(9);
  for (int i = 0; i < v.size(); ++i) s << (i ? " " : "") << v[i];
  return s.str();
}

inline std::string material(const ObjectSpec& o) {
  std::ostringstream s;
  s << "    <texture name=\"" << o.name << "_tex\" type=\"2d\" builtin=\"checker\" width=\"64\" height=\"64\" rgb1=\""
    << vec(o.color) << "\" rgb2=\"" << vec(o.color2) << "\" mark=\"random\" random=\"0.05\" markrgb=\"1 1 1\"/>\n"
    << "    <material name=\"" << o.name << "_mat\" texture=\"" << o.name << "_tex\" texrepeat=\"30 30\" texuniform=\"true\"/>\n";
  return s.str();
}

// Contact classes: bit 0 general (table, free objects, gripper), bit 1 cabinets and frames, bit 2 the
// moving parts of articulated objects (so a drawer slides inside its cabinet without touching it).
constexpr const char* kStatic = "contype=\"1\" conaffinity=\"1\"";
constexpr const char* kFree = "contype=\"3\" conaffinity=\"3\"";
constexpr const char* kFrame = "contype=\"2\" conaffinity=\"2\"";
constexpr const char* kMoving = "contype=\"4\" conaffinity=\"4\"";
constexpr const char* kGripper = "contype=\"7\" conaffinity=\"7\"";

inline std::string free_object(const ObjectSpec& o) {
  std::ostringstream s;
  s.precision(9);
  const double half_height = o.kind == ObjectKind::kBox ? o.size.z() : o.size.z();
  s << "    <body name=\"" << o.name << "\" pos=\"" << o.position.x() << " " << o.position.y() << " " << half_height + 0.001
    << "\" euler=\"0 0 " << o.yaw << "\">\n"
    << "      <freejoint name=\"" << o.name << "_free\"/>\n";
  const std::string common = std::string(kFree) + " material=\"" + o.name + "_mat\" friction=\"1.2 0.01 0.001\"";
  if (o.kind == ObjectKind::kBox) {
    s << "      <geom type=\"box\" size=\"" << vec(o.size) << "\" mass=\"0.15\" " << common << "/>\n";
  } else {
    s << "      <geom type=\"cylinder\" size=\"" << o.size.x() << " " << o.size.z() << "\" mass=\"0.15\" " << common
      << "/>\n";
    if (o.kind == ObjectKind::kJug) {  // a handle on the +y side and a spout on the -y side
      const double r = o.size.x(), h = o.size.z();
      s << "      <geom type=\"box\" pos=\"0 " << r + 0.012 << " " << 0.2 * h << "\" size=\"0.006 0.012 " << 0.45 * h
        << "\" mass=\"0.02\" " << common << "/>\n"
        << "      <geom type=\"capsule\" fromto=\"0 " << -0.6 * r << " " << 0.7 * h << " 0 " << -(r + 0.02) << " "
        << h + 0.01 << "\" size=\"0.007\" mass=\"0.01\" " << common << "/>\n";
    }
  }
  s << "      <site name=\"" << o.name << "_handle\" pos=\"0 0 0\" size=\"0.005\"/>\n"
    << "    </body>\n";
  return s.str();
}

// A cabinet (top, bottom, sides, back) whose drawer slides out towards -x of the cabinet frame.
inline std::string drawer(const ObjectSpec& o) {
  const double hx = o.size.x(), hy = o.size.y(), hz = o.size.z(), w = 0.008;
  std::ostringstream s;
  s.precision(9);
  s << "    <body name=\"" << o.name << "_cabinet\" pos=\"" << o.position.x() << " " << o.position.y() << " " << hz
    << "\" euler=\"0 0 " << o.yaw << "\">\n";
  const std::string frame = std::string(kFrame) + " material=\"" + o.name + "_mat\"";
  s << "      <geom type=\"box\" pos=\"0 0 " << hz - w << "\" size=\"" << hx << " " << hy << " " << w << "\" " << frame << "/>\n"
    << "      <geom type=\"box\" pos=\"0 0 " << -hz + w << "\" size=\"" << hx << " " << hy << " " << w << "\" " << frame << "/>\n"
    << "      <geom type=\"box\" pos=\"0 " << hy - w << " 0\" size=\"" << hx << " " << w << " " << hz << "\" " << frame << "/>\n"
    << "      <geom type=\"box\" pos=\"0 " << -hy + w << " 0\" size=\"" << hx << " " << w << " " << hz << "\" " << frame << "/>\n"
    << "      <geom type=\"box\" pos=\"" << hx - w << " 0 0\" size=\"" << w << " " << hy << " " << hz << "\" " << frame << "/>\n";
  const double dx = hx - 2 * w, dy = hy - 2.5 * w, dz = hz - 2.5 * w;
  const std::string moving = std::string(kMoving) + " material=\"" + o.name + "_mat\"";
  s << "      <body name=\"" << o.name << "\" pos=\"0 0 0\">\n"
    << "        <joint name=\"" << o.name << "_slide\" type=\"slide\" axis=\"-1 0 0\" range=\"0 " << kDrawerTravel
    << "\" limited=\"true\" damping=\"8\" frictionloss=\"0.2\"/>\n"
    << "        <geom type=\"box\" pos=\"" << -hx + w << " 0 0\" size=\"" << w << " " << dy << " " << dz << "\" mass=\"0.3\" " << moving << "/>\n"
    << "        <geom type=\"box\" pos=\"0 0 " << -dz + w << "\" size=\"" << dx << " " << dy << " " << w << "\" mass=\"0.2\" " << moving << "/>\n"
    << "        <geom type=\"box\" pos=\"0 " << dy - w << " 0\" size=\"" << dx << " " << w << " " << 0.6 * dz << "\" mass=\"0.1\" " << moving << "/>\n"
    << "        <geom type=\"box\" pos=\"0 " << -dy + w << " 0\" size=\"" << dx << " " << w << " " << 0.6 * dz << "\" mass=\"0.1\" " << moving << "/>\n"
    << "        <geom type=\"capsule\" fromto=\"" << -hx - 0.03 << " " << -0.4 * dy << " 0 " << -hx - 0.03 << " "
    << 0.4 * dy << " 0\" size=\"0.008\" mass=\"0.05\" rgba=\"0.2 0.2 0.2 1\" " << kMoving << "/>\n"
    << "        <geom type=\"box\" pos=\"" << -hx - 0.015 << " " << -0.4 * dy << " 0\" size=\"0.015 0.006 0.006\" rgba=\"0.2 0.2 0.2 1\" " << kMoving << "/>\n"
    << "        <geom type=\"box\" pos=\"" << -hx - 0.015 << " " << 0.4 * dy << " 0\" size=\"0.015 0.006 0.006\" rgba=\"0.2 0.2 0.2 1\" " << kMoving << "/>\n"
    << "        <site name=\"" << o.name << "_handle\" pos=\"" << -hx - 0.03 << " 0 0\" size=\"0.005\"/>\n"
    << "      </body>\n"
    << "    </body>\n";
  return s.str();
}

// A door panel hinged at its +y edge (cabinet frame), opening towards the robot (-x).
inline std::string door(const ObjectSpec& o) {
  const double hw = o.size.x(), ht = o.size.y(), hh = o.size.z();
  std::ostringstream s;
  s.precision(9);
  s << "    <body name=\"" << o.name << "_frame\" pos=\"" << o.position.x() << " " << o.position.y() << " " << hh
    << "\" euler=\"0 0 " << o.yaw << "\">\n"
    << "      <geom type=\"box\" pos=\"0.02 " << hw + 0.012 << " 0\" size=\"0.03 0.01 " << hh << "\" material=\""
    << o.name << "_mat\" " << kFrame << "/>\n"
    << "      <geom type=\"box\" pos=\"0.05 0 0\" size=\"" << ht << " " << hw << " " << hh
    << "\" rgba=\"0.25 0.25 0.3 1\" " << kFrame << "/>\n"  // the wall behind the door
    << "      <body name=\"" << o.name << "\" pos=\"0 " << hw << " 0\">\n"
    << "        <joint name=\"" << o.name << "_hinge\" type=\"hinge\" axis=\"0 0 -1\" range=\"0 " << kDoorMaxAngle
    << "\" limited=\"true\" damping=\"0.8\" frictionloss=\"0.05\"/>\n"
    << "        <geom type=\"box\" pos=\"" << -ht - 0.002 << " " << -hw << " 0\" size=\"" << ht << " " << hw - 0.004 << " "
    << hh - 0.004 << "\" mass=\"0.5\" material=\"" << o.name << "_mat\" " << kMoving << "/>\n"
    << "        <geom type=\"capsule\" fromto=\"" << -2 * ht - 0.03 << " " << -1.75 * hw << " " << -0.12 * hh << " "
    << -2 * ht - 0.03 << " " << -1.75 * hw << " " << 0.12 * hh << "\" size=\"0.008\" rgba=\"0.2 0.2 0.2 1\" "
    << kMoving << "/>\n"
    << "        <geom type=\"box\" pos=\"" << -2 * ht - 0.015 << " " << -1.75 * hw << " 0\" size=\"0.015 0.006 0.006\" rgba=\"0.2 0.2 0.2 1\" " << kMoving << "/>\n"
    << "        <site name=\"" << o.name << "_handle\" pos=\"" << -2 * ht - 0.03 << " " << -1.75 * hw
    << " 0\" size=\"0.005\"/>\n"
    << "      </body>\n"
    << "    </body>\n";
  return s.str();
}

// MuJoCo camera axes (x right, y up; it looks along -z) for a camera at `position` looking at `target`.
inline std::string camera_xyaxes(const CameraSpec& c) {
  const Eigen::Vector3d forward = (c.target - c.position).normalized();
  Eigen::Vector3d right = forward.cross(Eigen::Vector3d::UnitZ());
  if (right.norm() < 1e-6) right = Eigen::Vector3d::UnitX();
  right.normalize();
  const Eigen::Vector3d up = right.cross(forward);
  Eigen::Matrix<double, 6, 1> axes;
  axes << right, up;
  return vec(axes);
}

}  // namespace detail

inline std::string to_mjcf(const SceneSpec& scene) {
  std::ostringstream s;
  s.precision(9);
  const int n = scene.camera.image_size;
  s << "<mujoco model=\"track2act_scene\">\n"
    << "  <compiler angle=\"radian\" autolimits=\"true\"/>\n"
    << "  <option timestep=\"0.002\" cone=\"elliptic\" impratio=\"5\"/>\n"
    << "  <visual><global offwidth=\"" << n << "\" offheight=\"" << n << "\"/><quality shadowsize=\"1024\"/>"
    << "<map znear=\"0.01\" zfar=\"50\"/></visual>\n"
    << "  <statistic extent=\"1\" center=\"0.5 0 0\"/>\n"
    << "  <asset>\n"
    << "    <texture name=\"table_tex\" type=\"2d\" builtin=\"checker\" width=\"128\" height=\"128\" rgb1=\""
    << detail::vec(scene.table_color) << "\" rgb2=\"" << detail::vec(scene.table_color * 0.8)
    << "\" mark=\"random\" random=\"0.03\" markrgb=\"0.9 0.9 0.9\"/>\n"
    << "    <material name=\"table_mat\" texture=\"table_tex\" texrepeat=\"6 6\" texuniform=\"true\"/>\n"
    << "    <texture name=\"wall_tex\" type=\"2d\" builtin=\"gradient\" width=\"64\" height=\"64\" rgb1=\"0.75 0.78 0.8\" rgb2=\"0.55 0.6 0.65\"/>\n"
    << "    <material name=\"wall_mat\" texture=\"wall_tex\"/>\n";
  for (const auto& o : scene.objects) s << detail::material(o);
  s << "  </asset>\n"
    << "  <worldbody>\n"
    << "    <light pos=\"" << detail::vec(scene.light) << "\" dir=\"0.2 0.1 -1\" diffuse=\"0.8 0.8 0.8\" castshadow=\"true\"/>\n"
    << "    <light pos=\"0.6 0.4 1.2\" dir=\"0 -0.3 -1\" diffuse=\"0.3 0.3 0.3\" castshadow=\"false\"/>\n"
    << "    <geom name=\"floor\" type=\"plane\" pos=\"0 0 -0.75\" size=\"3 3 0.1\" rgba=\"0.4 0.4 0.42 1\" " << detail::kStatic << "/>\n"
    << "    <geom name=\"table\" type=\"box\" pos=\"0.6 0 -0.025\" size=\"0.4 0.6 0.025\" material=\"table_mat\" " << detail::kStatic << "/>\n"
    << "    <geom name=\"wall_back\" type=\"box\" pos=\"1.3 0 0.5\" size=\"0.02 1.5 1.25\" material=\"wall_mat\" " << detail::kStatic << "/>\n"
    << "    <geom name=\"wall_left\" type=\"box\" pos=\"0.5 1.0 0.5\" size=\"1.0 0.02 1.25\" material=\"wall_mat\" " << detail::kStatic << "/>\n"
    << "    <camera name=\"rgbd\" pos=\"" << detail::vec(scene.camera.position) << "\" xyaxes=\""
    << detail::camera_xyaxes(scene.camera) << "\" fovy=\"" << scene.camera.fovy_deg << "\"/>\n";
  for (const auto& o : scene.objects) {
    if (o.kind == ObjectKind::kDrawer) s << detail::drawer(o);
    else if (o.kind == ObjectKind::kDoor) s << detail::door(o);
    else s << detail::free_object(o);
  }
  // The gripper: a mocap body (z = approach axis, pointing down at the start) with two slide fingers.
  const double ft = kFingerTravel;
  s << "    <body name=\"gripper\" mocap=\"true\" pos=\"" << detail::vec(scene.gripper_start) << "\" quat=\"0 1 0 0\">\n"
    << "      <geom name=\"palm\" type=\"box\" size=\"0.012 0.055 0.02\" rgba=\"0.25 0.25 0.28 1\" " << detail::kGripper << "/>\n"
    << "      <geom name=\"wrist\" type=\"cylinder\" pos=\"0 0 -0.06\" size=\"0.02 0.04\" rgba=\"0.35 0.35 0.38 1\" contype=\"0\" conaffinity=\"0\"/>\n"
    << "      <site name=\"pinch\" pos=\"0 0 0.06\" size=\"0.005\"/>\n"
    << "      <body name=\"finger_left\" pos=\"0 0.045 0.05\">\n"
    << "        <joint name=\"finger_left\" type=\"slide\" axis=\"0 -1 0\" range=\"0 " << ft << "\" damping=\"5\"/>\n"
    << "        <geom type=\"box\" size=\"0.01 0.005 0.03\" mass=\"0.05\" rgba=\"0.15 0.15 0.15 1\" friction=\"1.5 0.02 0.001\" " << detail::kGripper << "/>\n"
    << "      </body>\n"
    << "      <body name=\"finger_right\" pos=\"0 -0.045 0.05\">\n"
    << "        <joint name=\"finger_right\" type=\"slide\" axis=\"0 1 0\" range=\"0 " << ft << "\" damping=\"5\"/>\n"
    << "        <geom type=\"box\" size=\"0.01 0.005 0.03\" mass=\"0.05\" rgba=\"0.15 0.15 0.15 1\" friction=\"1.5 0.02 0.001\" " << detail::kGripper << "/>\n"
    << "      </body>\n"
    << "    </body>\n"
    << "  </worldbody>\n"
    << "  <equality>\n";
  for (const auto& o : scene.objects) {
    s << "    <weld name=\"grasp_" << o.name << "\" body1=\"gripper\" body2=\"" << o.name << "\" active=\"false\" solref=\"0.01 1\"/>\n";
  }
  s << "  </equality>\n"
    << "  <actuator>\n"
    << "    <position name=\"finger_left\" joint=\"finger_left\" kp=\"300\" ctrlrange=\"0 " << ft << "\"/>\n"
    << "    <position name=\"finger_right\" joint=\"finger_right\" kp=\"300\" ctrlrange=\"0 " << ft << "\"/>\n"
    << "  </actuator>\n"
    << "</mujoco>\n";
  return s.str();
}

}  // namespace t2a::sim
