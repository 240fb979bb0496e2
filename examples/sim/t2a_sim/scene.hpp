// Scenes for the simulated robot: a table in front of the robot base, walls, rigid objects on free
// joints (box, cylinder, jug), articulated ones (drawer on a slide joint, door and lid on hinges) with
// limits and damping, static stands (a raised surface to place things on), a mocap-driven two-finger gripper and a
// fixed RGB-D camera. A SceneSpec (readable from JSON) becomes MJCF text, which MuJoCo compiles. World frame = robot
// base frame: x forward (towards the table), y left, z up; the table top is z = 0.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/io/json_fields.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <cctype>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

namespace t2a::sim {

enum class ObjectKind { kBox, kCylinder, kJug, kDrawer, kDoor, kBlock, kStand, kLid };

inline const char* to_string(ObjectKind k) {
  switch (k) {
    case ObjectKind::kBox: return "box";
    case ObjectKind::kCylinder: return "cylinder";
    case ObjectKind::kJug: return "jug";
    case ObjectKind::kDrawer: return "drawer";
    case ObjectKind::kDoor: return "door";
    case ObjectKind::kBlock: return "block";
    case ObjectKind::kStand: return "stand";
    case ObjectKind::kLid: return "lid";
  }
  return "?";
}

// Surface patterns (MuJoCo's builtin textures). kChecker is the default of every object and the table: texture
// makes point tracks well defined. The others are what scene variation draws (variation.hpp): plain (a flat
// colour with faint marks, as a painted surface), speckle (dots of the second colour, as a print), gradient, grid
// (lines of the second colour).
enum class Pattern { kChecker, kPlain, kSpeckle, kGradient, kGrid };
constexpr int kPatternCount = 5;

inline const char* to_string(Pattern p) {
  switch (p) {
    case Pattern::kChecker: return "checker";
    case Pattern::kPlain: return "plain";
    case Pattern::kSpeckle: return "speckle";
    case Pattern::kGradient: return "gradient";
    case Pattern::kGrid: return "grid";
  }
  return "?";
}

inline bool is_articulated(ObjectKind k) {
  return k == ObjectKind::kDrawer || k == ObjectKind::kDoor || k == ObjectKind::kLid;
}
// A stand is part of the furniture: fixed to the table, never grasped, a surface a task may place an object on.
inline bool is_free(ObjectKind k) { return !is_articulated(k) && k != ObjectKind::kStand; }

struct ObjectSpec {
  std::string name;
  ObjectKind kind = ObjectKind::kBox;
  Eigen::Vector2d position{0.55, 0.0};  // on the table, base frame (m)
  double yaw = 0.0;                     // rad about z; articulated objects face -x (the robot) at yaw 0
  // Box: half extents. Cylinder and jug: (radius, unused, half height). Drawer: cabinet half extents.
  // Door: (half width, half thickness, half height). Block (a stepped block, training data's extra kind): the base
  // box's half extents; a box of 0.55 of its width and depth and of its height stands on its +x end. Stand: half
  // extents of a box fixed to the table (its top 2 size.z above it). Lid: a chest's half extents, its lid hinged
  // along the top's back (+x) edge.
  Eigen::Vector3d size{0.03, 0.03, 0.03};
  Eigen::Vector3d color{0.8, 0.2, 0.2};  // checker colours: texture makes point tracks well defined
  Eigen::Vector3d color2{0.95, 0.9, 0.3};
  Pattern texture = Pattern::kChecker;
};

// The default view: close enough that a 6 cm box covers a dozen points of the 20x20 query grid (Algorithm 1
// needs at least 6 on a rigid group), wide enough for every shipped task's objects and their goals.
struct CameraSpec {
  Eigen::Vector3d position{0.22, -0.36, 0.45};
  Eigen::Vector3d target{0.62, 0.02, 0.06};
  double fovy_deg = 40.0;
  int image_size = 256;  // square RGB-D images
};

// A main light that casts shadows and a fill light that does not.
struct SceneLights {
  Eigen::Vector3d main_pos{0.3, -0.2, 1.5};
  Eigen::Vector3d main_dir{0.2, 0.1, -1.0};
  Eigen::Vector3d main_diffuse{0.8, 0.8, 0.8};
  Eigen::Vector3d fill_diffuse{0.3, 0.3, 0.3};
};

struct SceneSpec {
  std::vector<ObjectSpec> objects;
  CameraSpec camera;
  Eigen::Vector3d gripper_start{0.35, 0.0, 0.3};
  SceneLights lights;
  Eigen::Vector3d table_color{0.55, 0.45, 0.35};
  Pattern table_pattern = Pattern::kChecker;
  Eigen::Vector3d wall_color{0.75, 0.78, 0.8}, wall_color2{0.55, 0.6, 0.65};  // a vertical gradient
  // The gripper as a dynamic body that a stiff weld pulls to a mocap target ("gripper_target"), instead of the mocap
  // body itself: a mocap body moves without a velocity, so the friction of its fingers cannot hold what they close on.
  // Contact grasps need it (SimRobotOptions::grasp); off, the MJCF is the weld grasp's of old, byte for byte.
  bool gripper_on_weld = false;

  // The object named `name`, or null.
  const ObjectSpec* find(const std::string& name) const {
    for (const auto& o : objects)
      if (o.name == name) return &o;
    return nullptr;
  }
  const ObjectSpec& object(const std::string& name) const {
    if (const ObjectSpec* o = find(name)) return *o;
    throw NotFoundError("scene: no object named '" + name + "'");
  }
};

// Limits of the articulated joints (metres for the drawer slide, radians for the door's and the lid's hinges).
constexpr double kDrawerTravel = 0.25;
constexpr double kDoorMaxAngle = 1.75;
constexpr double kLidMaxAngle = 1.9;
// Finger travel of the gripper: 0 = open, kFingerTravel = closed.
constexpr double kFingerTravel = 0.035;

// The table top (z = 0): x in 0.2..1.0 m, y in -0.6..0.6 m of the base frame.
constexpr double kTableMinX = 0.2, kTableMaxX = 1.0, kTableHalfWidth = 0.6;
// Where the simulated gripper may go (the safety limits' workspace box, base frame, m).
inline Eigen::AlignedBox3d robot_workspace() {
  return Eigen::AlignedBox3d(Eigen::Vector3d(0.05, -0.6, 0.0), Eigen::Vector3d(1.2, 0.6, 0.8));
}

// ---- Checks ---------------------------------------------------------------------------------------

// The camera frame of a CameraSpec: x right, y up, z forward (towards the target).
inline Eigen::Matrix3d camera_axes(const CameraSpec& c) {
  const Eigen::Vector3d forward = (c.target - c.position).normalized();
  Eigen::Vector3d right = forward.cross(Eigen::Vector3d::UnitZ());
  if (right.norm() < 1e-6) right = Eigen::Vector3d::UnitX();
  right.normalize();
  Eigen::Matrix3d axes;
  axes << right, right.cross(forward), forward;  // columns
  return axes;
}

// Whether a base-frame point projects inside the (square) image of the camera.
inline bool camera_sees(const CameraSpec& c, const Eigen::Vector3d& point) {
  const Eigen::Vector3d v = camera_axes(c).transpose() * (point - c.position);
  const double half = std::tan(0.5 * c.fovy_deg * M_PI / 180.0);
  return v.z() > 0.05 && std::abs(v.x()) <= half * v.z() && std::abs(v.y()) <= half * v.z();
}

// The centre of an object at the start (free objects rest on the table; cabinets and doors stand on it).
inline Eigen::Vector3d object_centre(const ObjectSpec& o) {
  return {o.position.x(), o.position.y(), o.kind == ObjectKind::kBlock ? 2.0 * o.size.z() : o.size.z()};
}

// Whether every object's centre is in the camera's view.
inline bool all_objects_in_view(const SceneSpec& s) {
  for (const auto& o : s.objects)
    if (!camera_sees(s.camera, object_centre(o))) return false;
  return true;
}

namespace detail {

inline std::string xy_text(const Eigen::Vector2d& p) {
  std::ostringstream s;
  s << "(" << p.x() << ", " << p.y() << ")";
  return s.str();
}

inline bool on_table(const Eigen::Vector2d& p) {
  return p.x() >= kTableMinX && p.x() <= kTableMaxX && std::abs(p.y()) <= kTableHalfWidth;
}

inline std::string table_text() {
  std::ostringstream s;
  s << "the table is x " << kTableMinX << ".." << kTableMaxX << " m, y " << -kTableHalfWidth << ".." << kTableHalfWidth
    << " m";
  return s.str();
}

}  // namespace detail

// A scene the simulator can build: the camera looks somewhere sensible, every object stands on the table, the
// gripper starts inside the workspace. Objects may stand partly or wholly outside the view (a task asks only that
// its goal object and its goal be seen: validate_task).
// `where` names the scene in errors ("task.json: scene").
inline void validate_scene(const SceneSpec& s, const std::string& where) {
  const auto fail = [&](const std::string& field, const std::string& what) {
    throw FormatError(where + "." + field + ": " + what);
  };
  const CameraSpec& c = s.camera;
  if (!(c.fovy_deg >= 10.0 && c.fovy_deg <= 120.0))
    fail("camera.fovy_deg", std::to_string(c.fovy_deg) + " outside 10..120");
  if ((c.position.array().abs() > 3.0).any()) fail("camera.position", "outside the room (|x|, |y|, |z| <= 3 m)");
  if ((c.target - c.position).norm() < 0.05) fail("camera.target", "less than 5 cm from the camera's position");
  if (s.objects.empty()) fail("objects", "the scene holds no object");
  if (s.objects.size() > 16) fail("objects", std::to_string(s.objects.size()) + " objects, at most 16");
  for (size_t i = 0; i < s.objects.size(); ++i) {
    const ObjectSpec& o = s.objects[i];
    const std::string field = "objects[" + std::to_string(i) + "]";
    if (!detail::on_table(o.position)) {
      fail(field + ".position", "the " + std::string(to_string(o.kind)) + " '" + o.name + "' at " +
                                    detail::xy_text(o.position) + " m is not on the table (" + detail::table_text() +
                                    ")");
    }
    if (!(std::abs(o.yaw) <= 2 * M_PI)) fail(field + ".yaw_deg", "outside -360..360");
  }
  if (!robot_workspace().contains(s.gripper_start))
    fail("gripper_start", "outside the robot's workspace (x 0.05..1.2, y -0.6..0.6, z 0..0.8 m)");
}

// ---- JSON -----------------------------------------------------------------------------------------

namespace detail {

inline Eigen::VectorXd json_vector(const io::JsonField& j, size_t n) {
  const std::vector<double> v = j.numbers(n);
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(n));
}

}  // namespace detail

inline ObjectSpec object_from_json(const io::JsonField& j) {
  j.expect_object();
  ObjectSpec o;
  o.name = j["name"].string();
  if (o.name.empty()) j["name"].fail("must not be empty");
  if (o.name.size() > 64) j["name"].fail("longer than 64 characters");
  for (char c : o.name) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_')) {
      j["name"].fail("'" + o.name + "' may hold only letters, digits and '_'");
    }
  }
  const std::string kind = j["kind"].string();
  if (kind == "box")
    o.kind = ObjectKind::kBox;
  else if (kind == "cylinder")
    o.kind = ObjectKind::kCylinder;
  else if (kind == "jug")
    o.kind = ObjectKind::kJug;
  else if (kind == "drawer")
    o.kind = ObjectKind::kDrawer;
  else if (kind == "door")
    o.kind = ObjectKind::kDoor;
  else if (kind == "block")
    o.kind = ObjectKind::kBlock;
  else if (kind == "stand")
    o.kind = ObjectKind::kStand;
  else if (kind == "lid")
    o.kind = ObjectKind::kLid;
  else
    j["kind"].fail("unknown object kind '" + kind + "' (box, cylinder, jug, drawer, door, block, stand, lid)");
  o.position = detail::json_vector(j["position"], 2);
  o.yaw = j.number_or("yaw_deg", 0.0) * M_PI / 180.0;
  o.size = detail::json_vector(j["size"], 3);
  if ((o.size.array() <= 0.0).any() || (o.size.array() > 1.0).any()) j["size"].fail("entries must lie in (0, 1] m");
  for (const char* key : {"color", "color2"}) {
    if (!j.has(key)) continue;
    const Eigen::Vector3d colour = detail::json_vector(j[key], 3);
    if ((colour.array() < 0.0).any() || (colour.array() > 1.0).any()) j[key].fail("entries must lie in 0..1");
    (std::string(key) == "color" ? o.color : o.color2) = colour;
  }
  if (j.has("texture")) {
    const std::string name = j["texture"].string();
    bool known = false;
    for (int p = 0; p < kPatternCount; ++p) {
      if (name == to_string(static_cast<Pattern>(p))) o.texture = static_cast<Pattern>(p), known = true;
    }
    if (!known) j["texture"].fail("unknown texture '" + name + "' (checker, plain, speckle, gradient, grid)");
  }
  return o;
}

// Reads and validates a scene (validate_scene); errors name the field, e.g. "task.json: scene.objects[0].kind".
inline SceneSpec scene_from_json(const io::JsonField& j) {
  j.expect_object();
  SceneSpec s;
  const io::JsonField objects = j["objects"];
  if (!objects.is_array() || objects.size() == 0) objects.fail("must be a non-empty array");
  for (size_t i = 0; i < objects.size(); ++i) {
    s.objects.push_back(object_from_json(objects[i]));
    for (size_t k = 0; k + 1 < s.objects.size(); ++k) {
      if (s.objects[k].name == s.objects.back().name) {
        objects[i]["name"].fail("two objects are named '" + s.objects.back().name + "'");
      }
    }
  }
  if (j.has("camera")) {
    const io::JsonField c = j["camera"].expect_object();
    if (c.has("position")) s.camera.position = detail::json_vector(c["position"], 3);
    if (c.has("target")) s.camera.target = detail::json_vector(c["target"], 3);
    s.camera.fovy_deg = c.number_or("fovy_deg", s.camera.fovy_deg);
  }
  if (j.has("gripper_start")) s.gripper_start = detail::json_vector(j["gripper_start"], 3);
  validate_scene(s, j.where());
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

// The <texture> attributes of a pattern in two colours (after name and type); the checker's are the scenes' of old.
inline std::string pattern_texture(Pattern p, const Eigen::Vector3d& c1, const Eigen::Vector3d& c2, int size,
                                   double random, const char* mark_rgb) {
  std::ostringstream s;
  s.precision(9);
  const std::string wh = "width=\"" + std::to_string(size) + "\" height=\"" + std::to_string(size) + "\"";
  switch (p) {
    case Pattern::kChecker:
      s << "builtin=\"checker\" " << wh << " rgb1=\"" << vec(c1) << "\" rgb2=\"" << vec(c2)
        << "\" mark=\"random\" random=\"" << random << "\" markrgb=\"" << mark_rgb << "\"";
      break;
    case Pattern::kPlain:
      s << "builtin=\"flat\" " << wh << " rgb1=\"" << vec(c1) << "\" rgb2=\"" << vec(c1)
        << "\" mark=\"random\" random=\"0.01\" markrgb=\"" << vec(0.85 * c1) << "\"";
      break;
    case Pattern::kSpeckle:
      s << "builtin=\"flat\" " << wh << " rgb1=\"" << vec(c1) << "\" rgb2=\"" << vec(c1)
        << "\" mark=\"random\" random=\"0.3\" markrgb=\"" << vec(c2) << "\"";
      break;
    case Pattern::kGradient:
      s << "builtin=\"gradient\" " << wh << " rgb1=\"" << vec(c1) << "\" rgb2=\"" << vec(c2) << "\"";
      break;
    case Pattern::kGrid:
      s << "builtin=\"flat\" " << wh << " rgb1=\"" << vec(c1) << "\" rgb2=\"" << vec(c1)
        << "\" mark=\"edge\" markrgb=\"" << vec(c2) << "\"";
      break;
  }
  return s.str();
}

inline std::string material(const ObjectSpec& o) {
  std::ostringstream s;
  s << "    <texture name=\"" << o.name << "_tex\" type=\"2d\" "
    << pattern_texture(o.texture, o.color, o.color2, 64, 0.05, "1 1 1") << "/>\n"
    << "    <material name=\"" << o.name << "_mat\" texture=\"" << o.name << "_tex\" texrepeat=\""
    << (o.texture == Pattern::kGradient ? "3 3" : "30 30") << "\" texuniform=\"true\"/>\n";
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
  s << "    <body name=\"" << o.name << "\" pos=\"" << o.position.x() << " " << o.position.y() << " "
    << o.size.z() + 0.001 << "\" euler=\"0 0 " << o.yaw << "\">\n"
    << "      <freejoint name=\"" << o.name << "_free\"/>\n";
  const std::string common = std::string(kFree) + " material=\"" + o.name + "_mat\" friction=\"1.2 0.01 0.001\"";
  if (o.kind == ObjectKind::kBox || o.kind == ObjectKind::kBlock) {
    s << "      <geom type=\"box\" size=\"" << vec(o.size) << "\" mass=\"0.15\" " << common << "/>\n";
    if (o.kind == ObjectKind::kBlock) {  // the step: flush with the base's +x face, on top of it
      const Eigen::Vector3d top(0.55 * o.size.x(), 0.55 * o.size.y(), o.size.z());
      s << "      <geom type=\"box\" pos=\"" << o.size.x() - top.x() << " 0 " << 2.0 * o.size.z() << "\" size=\""
        << vec(top) << "\" mass=\"0.05\" " << common << "/>\n";
    }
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

// A stand: a box fixed to the table (no joint, never welded), with the general contact class so that free
// objects rest on it and the gripper meets it.
inline std::string stand(const ObjectSpec& o) {
  std::ostringstream s;
  s.precision(9);
  s << "    <body name=\"" << o.name << "\" pos=\"" << o.position.x() << " " << o.position.y() << " " << o.size.z()
    << "\" euler=\"0 0 " << o.yaw << "\">\n"
    << "      <geom type=\"box\" size=\"" << vec(o.size) << "\" " << kStatic << " material=\"" << o.name
    << "_mat\" friction=\"1.2 0.01 0.001\"/>\n"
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
  s << "      <geom type=\"box\" pos=\"0 0 " << hz - w << "\" size=\"" << hx << " " << hy << " " << w << "\" " << frame
    << "/>\n"
    << "      <geom type=\"box\" pos=\"0 0 " << -hz + w << "\" size=\"" << hx << " " << hy << " " << w << "\" " << frame
    << "/>\n"
    << "      <geom type=\"box\" pos=\"0 " << hy - w << " 0\" size=\"" << hx << " " << w << " " << hz << "\" " << frame
    << "/>\n"
    << "      <geom type=\"box\" pos=\"0 " << -hy + w << " 0\" size=\"" << hx << " " << w << " " << hz << "\" " << frame
    << "/>\n"
    << "      <geom type=\"box\" pos=\"" << hx - w << " 0 0\" size=\"" << w << " " << hy << " " << hz << "\" " << frame
    << "/>\n";
  const double dx = hx - 2 * w, dy = hy - 2.5 * w, dz = hz - 2.5 * w;
  const std::string moving = std::string(kMoving) + " material=\"" + o.name + "_mat\"";
  s << "      <body name=\"" << o.name << "\" pos=\"0 0 0\">\n"
    << "        <joint name=\"" << o.name << "_slide\" type=\"slide\" axis=\"-1 0 0\" range=\"0 " << kDrawerTravel
    << "\" limited=\"true\" damping=\"8\" frictionloss=\"0.2\"/>\n"
    << "        <geom type=\"box\" pos=\"" << -hx + w << " 0 0\" size=\"" << w << " " << dy << " " << dz
    << "\" mass=\"0.3\" " << moving << "/>\n"
    << "        <geom type=\"box\" pos=\"0 0 " << -dz + w << "\" size=\"" << dx << " " << dy << " " << w
    << "\" mass=\"0.2\" " << moving << "/>\n"
    << "        <geom type=\"box\" pos=\"0 " << dy - w << " 0\" size=\"" << dx << " " << w << " " << 0.6 * dz
    << "\" mass=\"0.1\" " << moving << "/>\n"
    << "        <geom type=\"box\" pos=\"0 " << -dy + w << " 0\" size=\"" << dx << " " << w << " " << 0.6 * dz
    << "\" mass=\"0.1\" " << moving << "/>\n"
    << "        <geom type=\"capsule\" fromto=\"" << -hx - 0.03 << " " << -0.4 * dy << " 0 " << -hx - 0.03 << " "
    << 0.4 * dy << " 0\" size=\"0.008\" mass=\"0.05\" rgba=\"0.2 0.2 0.2 1\" " << kMoving << "/>\n"
    << "        <geom type=\"box\" pos=\"" << -hx - 0.015 << " " << -0.4 * dy
    << " 0\" size=\"0.015 0.006 0.006\" rgba=\"0.2 0.2 0.2 1\" " << kMoving << "/>\n"
    << "        <geom type=\"box\" pos=\"" << -hx - 0.015 << " " << 0.4 * dy
    << " 0\" size=\"0.015 0.006 0.006\" rgba=\"0.2 0.2 0.2 1\" " << kMoving << "/>\n"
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
    << "        <geom type=\"box\" pos=\"" << -ht - 0.002 << " " << -hw << " 0\" size=\"" << ht << " " << hw - 0.004
    << " " << hh - 0.004 << "\" mass=\"0.5\" material=\"" << o.name << "_mat\" " << kMoving << "/>\n"
    << "        <geom type=\"capsule\" fromto=\"" << -2 * ht - 0.03 << " " << -1.75 * hw << " " << -0.12 * hh << " "
    << -2 * ht - 0.03 << " " << -1.75 * hw << " " << 0.12 * hh << "\" size=\"0.008\" rgba=\"0.2 0.2 0.2 1\" " << kMoving
    << "/>\n"
    << "        <geom type=\"box\" pos=\"" << -2 * ht - 0.015 << " " << -1.75 * hw
    << " 0\" size=\"0.015 0.006 0.006\" rgba=\"0.2 0.2 0.2 1\" " << kMoving << "/>\n"
    << "        <site name=\"" << o.name << "_handle\" pos=\"" << -2 * ht - 0.03 << " " << -1.75 * hw
    << " 0\" size=\"0.005\"/>\n"
    << "      </body>\n"
    << "    </body>\n";
  return s.str();
}

// A chest whose lid is hinged along the top's back (+x) edge, about the chest's y axis, so that opening it lifts the
// front edge (its handle, a bar along the front) up and over towards +x: a flip about a horizontal axis.
inline std::string lid(const ObjectSpec& o) {
  const double hx = o.size.x(), hy = o.size.y(), hz = o.size.z(), t = 0.006;
  std::ostringstream s;
  s.precision(9);
  s << "    <body name=\"" << o.name << "_chest\" pos=\"" << o.position.x() << " " << o.position.y() << " " << hz
    << "\" euler=\"0 0 " << o.yaw << "\">\n"
    << "      <geom type=\"box\" size=\"" << hx << " " << hy << " " << hz - t << "\" pos=\"0 0 " << -t
    << "\" material=\"" << o.name << "_mat\" " << kFrame << "/>\n"
    << "      <body name=\"" << o.name << "\" pos=\"" << hx << " 0 " << hz - 2 * t << "\">\n"
    << "        <joint name=\"" << o.name << "_hinge\" type=\"hinge\" axis=\"0 1 0\" range=\"0 " << kLidMaxAngle
    << "\" limited=\"true\" damping=\"0.5\" frictionloss=\"0.03\"/>\n"
    << "        <geom type=\"box\" pos=\"" << -hx << " 0 " << t << "\" size=\"" << hx << " " << hy << " " << t
    << "\" mass=\"0.2\" material=\"" << o.name << "_mat\" " << kMoving << "/>\n"
    << "        <geom type=\"capsule\" fromto=\"" << -2 * hx - 0.02 << " " << -0.5 * hy << " " << t << " "
    << -2 * hx - 0.02 << " " << 0.5 * hy << " " << t << "\" size=\"0.008\" mass=\"0.03\" rgba=\"0.2 0.2 0.2 1\" "
    << kMoving << "/>\n"
    << "        <geom type=\"box\" pos=\"" << -2 * hx - 0.01 << " " << -0.5 * hy << " " << t
    << "\" size=\"0.01 0.005 0.005\" rgba=\"0.2 0.2 0.2 1\" " << kMoving << "/>\n"
    << "        <geom type=\"box\" pos=\"" << -2 * hx - 0.01 << " " << 0.5 * hy << " " << t
    << "\" size=\"0.01 0.005 0.005\" rgba=\"0.2 0.2 0.2 1\" " << kMoving << "/>\n"
    << "        <site name=\"" << o.name << "_handle\" pos=\"" << -2 * hx - 0.02 << " 0 " << t
    << "\" size=\"0.005\"/>\n"
    << "      </body>\n"
    << "    </body>\n";
  return s.str();
}

// MuJoCo camera axes (x right, y up; it looks along -z) for a camera at `position` looking at `target`.
inline std::string camera_xyaxes(const CameraSpec& c) {
  const Eigen::Matrix3d axes = camera_axes(c);
  Eigen::Matrix<double, 6, 1> xy;
  xy << axes.col(0), axes.col(1);
  return vec(xy);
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
    << "    <texture name=\"table_tex\" type=\"2d\" "
    << detail::pattern_texture(scene.table_pattern, scene.table_color, scene.table_color * 0.8, 128, 0.03,
                               "0.9 0.9 0.9")
    << "/>\n"
    << "    <material name=\"table_mat\" texture=\"table_tex\" texrepeat=\"6 6\" texuniform=\"true\"/>\n"
    << "    <texture name=\"wall_tex\" type=\"2d\" builtin=\"gradient\" width=\"64\" height=\"64\" rgb1=\""
    << detail::vec(scene.wall_color) << "\" rgb2=\"" << detail::vec(scene.wall_color2) << "\"/>\n"
    << "    <material name=\"wall_mat\" texture=\"wall_tex\"/>\n";
  for (const auto& o : scene.objects) s << detail::material(o);
  s << "  </asset>\n"
    << "  <worldbody>\n"
    << "    <light pos=\"" << detail::vec(scene.lights.main_pos) << "\" dir=\"" << detail::vec(scene.lights.main_dir)
    << "\" diffuse=\"" << detail::vec(scene.lights.main_diffuse) << "\" castshadow=\"true\"/>\n"
    << "    <light pos=\"0.6 0.4 1.2\" dir=\"0 -0.3 -1\" diffuse=\"" << detail::vec(scene.lights.fill_diffuse)
    << "\" castshadow=\"false\"/>\n"
    << "    <geom name=\"floor\" type=\"plane\" pos=\"0 0 -0.75\" size=\"3 3 0.1\" rgba=\"0.4 0.4 0.42 1\" "
    << detail::kStatic << "/>\n"
    << "    <geom name=\"table\" type=\"box\" pos=\"0.6 0 -0.025\" size=\"0.4 0.6 0.025\" material=\"table_mat\" "
    << detail::kStatic << "/>\n"
    << "    <geom name=\"wall_back\" type=\"box\" pos=\"1.3 0 0.5\" size=\"0.02 1.5 1.25\" material=\"wall_mat\" "
    << detail::kStatic << "/>\n"
    << "    <geom name=\"wall_left\" type=\"box\" pos=\"0.5 1.0 0.5\" size=\"1.0 0.02 1.25\" material=\"wall_mat\" "
    << detail::kStatic << "/>\n"
    << "    <camera name=\"rgbd\" pos=\"" << detail::vec(scene.camera.position) << "\" xyaxes=\""
    << detail::camera_xyaxes(scene.camera) << "\" fovy=\"" << scene.camera.fovy_deg << "\"/>\n";
  for (const auto& o : scene.objects) {
    if (o.kind == ObjectKind::kDrawer)
      s << detail::drawer(o);
    else if (o.kind == ObjectKind::kDoor)
      s << detail::door(o);
    else if (o.kind == ObjectKind::kStand)
      s << detail::stand(o);
    else if (o.kind == ObjectKind::kLid)
      s << detail::lid(o);
    else
      s << detail::free_object(o);
  }
  // The gripper: a mocap body (z = approach axis, pointing down at the start) with two slide fingers; or a free body
  // of the same shape that a weld to a mocap target drives (gripper_on_weld).
  const double ft = kFingerTravel;
  if (scene.gripper_on_weld) {
    s << "    <body name=\"gripper_target\" mocap=\"true\" pos=\"" << detail::vec(scene.gripper_start)
      << "\" quat=\"0 1 0 0\"/>\n";
  }
  s << "    <body name=\"gripper\"" << (scene.gripper_on_weld ? "" : " mocap=\"true\"") << " pos=\""
    << detail::vec(scene.gripper_start) << "\" quat=\"0 1 0 0\">\n"
    << (scene.gripper_on_weld ? "      <freejoint name=\"gripper_free\"/>\n" : "")
    << "      <geom name=\"palm\" type=\"box\" size=\"0.012 0.055 0.02\" rgba=\"0.25 0.25 0.28 1\" " << detail::kGripper
    << "/>\n"
    << "      <geom name=\"wrist\" type=\"cylinder\" pos=\"0 0 -0.06\" size=\"0.02 0.04\" rgba=\"0.35 0.35 0.38 1\" "
       "contype=\"0\" conaffinity=\"0\"/>\n"
    << "      <site name=\"pinch\" pos=\"0 0 0.06\" size=\"0.005\"/>\n"
    << "      <body name=\"finger_left\" pos=\"0 0.045 0.05\">\n"
    << "        <joint name=\"finger_left\" type=\"slide\" axis=\"0 -1 0\" range=\"0 " << ft << "\" damping=\"5\"/>\n"
    << "        <geom type=\"box\" size=\"0.01 0.005 0.03\" mass=\"0.05\" rgba=\"0.15 0.15 0.15 1\" friction=\"1.5 "
       "0.02 0.001\" "
    << detail::kGripper << "/>\n"
    << "      </body>\n"
    << "      <body name=\"finger_right\" pos=\"0 -0.045 0.05\">\n"
    << "        <joint name=\"finger_right\" type=\"slide\" axis=\"0 1 0\" range=\"0 " << ft << "\" damping=\"5\"/>\n"
    << "        <geom type=\"box\" size=\"0.01 0.005 0.03\" mass=\"0.05\" rgba=\"0.15 0.15 0.15 1\" friction=\"1.5 "
       "0.02 0.001\" "
    << detail::kGripper << "/>\n"
    << "      </body>\n"
    << "    </body>\n"
    << "  </worldbody>\n"
    << "  <equality>\n";
  if (scene.gripper_on_weld)
    s << "    <weld name=\"gripper_drive\" body1=\"gripper_target\" body2=\"gripper\" solref=\"0.004 1\"/>\n";
  for (const auto& o : scene.objects) {
    if (o.kind == ObjectKind::kStand) continue;  // furniture
    s << "    <weld name=\"grasp_" << o.name << "\" body1=\"gripper\" body2=\"" << o.name
      << "\" active=\"false\" solref=\"0.01 1\"/>\n";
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
