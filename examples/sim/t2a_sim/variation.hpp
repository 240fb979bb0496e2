// Scene and sensor variation for the simulated robot: what a real room and a real camera change from one episode
// to the next, and between the start and the goal image. Each factor has a level (0: off) and draws from a random
// stream of its own, seeded by the episode's seed, so that an episode is repeatable, and switching one factor on
// or off leaves every other factor's draws as they were (one factor per run, then all together, compare alike).
//
//   scene (drawn once per episode, the same in the start and the goal image)
//     light         main and fill light: direction, intensity and colour
//     background    table and wall colours and patterns
//     textures      object textures beyond checkers (plain, speckle, gradient, grid)
//     distractors   extra boxes and cylinders on the table, away from the task's objects and their paths
//     lookalikes    extra copies of the goal object's kind, size and colours (the same rules)
//     camera        the scene camera's position and target moved
//   between the start and the goal image, and the sensor
//     exposure      the goal image's gain and white balance
//     noise         read noise on every colour image (start, goal, each closed-loop frame)
//     jpeg          every colour image through JPEG at that quality
//     camera-motion the goal image taken from a camera moved by up to that many cm and degrees
//     depth         a D400-class stereo sensor for every depth image the robot reads (noise growing with the
//                   square of range, quantised disparity, a minimum range, holes at depth edges and dark surfaces)
//
// A variation is written "light,noise=3,jpeg=80" (a factor alone: its realistic level, kRealistic) or "realistic"
// (every factor at that level); task files hold the same as a JSON object ("variation": {"noise": 3}).
#pragma once

#include "scene.hpp"
#include "task_spec.hpp"
#include "variation_spec.hpp"

#include <track2act/core/error.hpp>
#include <track2act/core/image.hpp>
#include <track2act/io/image.hpp>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace t2a::sim {

// ---- Random streams -------------------------------------------------------------------------------------------

// One generator per (episode seed, factor); the draws below are written out (no std:: distributions) so that every
// standard library gives the same scenes.
class VariationRng {
 public:
  VariationRng(std::uint64_t seed, Factor factor, std::uint64_t stream = 0) {
    std::uint64_t z = seed * 0x9E3779B97F4A7C15ULL + (static_cast<std::uint64_t>(factor) + 1) * 0xBF58476D1CE4E5B9ULL +
                      stream * 0x94D049BB133111EBULL;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    rng_.seed(static_cast<std::uint32_t>(z ^ (z >> 31)));
  }
  double uniform() {
    return (static_cast<double>(rng_() >> 5) * 67108864.0 + static_cast<double>(rng_() >> 6)) / 9007199254740992.0;
  }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  int index(int n) { return std::min(n - 1, static_cast<int>(uniform() * n)); }
  double gaussian() {  // Box-Muller
    const double u1 = 1.0 - uniform(), u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  }
  Eigen::Vector3d unit_vector() {
    const double z = uniform(-1.0, 1.0), a = uniform(0.0, 2.0 * M_PI), r = std::sqrt(1.0 - z * z);
    return {r * std::cos(a), r * std::sin(a), z};
  }
  // Uniform in the ball of radius r.
  Eigen::Vector3d in_ball(double r) { return r * std::cbrt(uniform()) * unit_vector(); }

 private:
  std::mt19937 rng_;
};

// ---- Scene factors ---------------------------------------------------------------------------------------------

namespace detail {

inline double footprint_radius(const ObjectSpec& o) {
  switch (o.kind) {
    case ObjectKind::kCylinder: return o.size.x();
    case ObjectKind::kJug: return o.size.x() + 0.03;  // handle and spout
    default: return std::hypot(o.size.x(), o.size.y());
  }
}

struct KeepOut {
  Eigen::Vector2d centre;
  double radius;
};

// Where nothing may be placed: every object's footprint, the goal object's path (free objects), the space a drawer
// slides into or a door swings through, and the gripper's way down to the goal object.
inline std::vector<KeepOut> keep_out_zones(const TaskSpec& task) {
  std::vector<KeepOut> zones;
  for (const auto& o : task.scene.objects) {
    zones.push_back({o.position, footprint_radius(o)});
    const Eigen::Rotation2Dd yaw(o.yaw);
    if (o.kind == ObjectKind::kDrawer) {  // slides out towards -x of the cabinet, handle 3 cm in front
      for (double s = 0.0; s <= kDrawerTravel + 0.04; s += 0.03)
        zones.push_back({o.position + yaw * Eigen::Vector2d(-o.size.x() - s, 0.0), o.size.y()});
    } else if (o.kind == ObjectKind::kDoor) {  // hinged at its +y edge, swings towards -x
      zones.push_back({o.position + yaw * Eigen::Vector2d(0.0, o.size.x()), 2.0 * o.size.x() + 0.04});
    } else if (o.kind == ObjectKind::kLid) {  // hinged at its back (+x) edge, flips over towards +x
      zones.push_back({o.position + yaw * Eigen::Vector2d(o.size.x(), 0.0), 2.0 * o.size.x() + 0.04});
    }
  }
  if (const ObjectSpec* g = task.scene.find(task.goal.object); g && is_free(g->kind)) {
    const Eigen::Vector2d path = goal_translation(task).head<2>();
    for (int i = 1; i <= 10; ++i) zones.push_back({g->position + 0.1 * i * path, footprint_radius(*g) + 0.03});
  }
  return zones;
}

inline bool clear_of(const std::vector<KeepOut>& zones, const Eigen::Vector2d& p, double radius, double margin) {
  for (const auto& z : zones)
    if ((z.centre - p).norm() < z.radius + radius + margin) return false;
  return true;
}

inline Eigen::Vector3d random_colour(VariationRng& r) {
  return {r.uniform(0.08, 0.95), r.uniform(0.08, 0.95), r.uniform(0.08, 0.95)};
}

// Rooms are rarely black or white: tables and walls in 0.2..0.9 per channel.
inline Eigen::Vector3d background_colour(VariationRng& r) {
  return {r.uniform(0.2, 0.9), r.uniform(0.2, 0.9), r.uniform(0.2, 0.9)};
}

}  // namespace detail

// Adds `count` small boxes and cylinders (lookalike = false) or copies of the goal object (true) where they are clear
// of every object, path and joint's sweep by 4 cm, on the table and in the camera's view. Fewer when no place is
// free in 200 draws.
inline void add_distractors(TaskSpec& task, int count, bool lookalike, VariationRng& r) {
  const ObjectSpec goal = task.scene.object(task.goal.object);  // a copy: adding objects moves the scene's
  for (int k = 0; k < count; ++k) {
    ObjectSpec d;
    d.name = std::string(lookalike ? "lookalike_" : "distractor_") + std::to_string(k);
    if (lookalike && !is_articulated(goal.kind)) {
      d.kind = goal.kind, d.size = goal.size, d.color = goal.color, d.color2 = goal.color2, d.texture = goal.texture;
    } else if (lookalike) {  // a box in a drawer's or door's colours and pattern
      d.kind = ObjectKind::kBox;
      d.size = {r.uniform(0.02, 0.035), r.uniform(0.02, 0.035), r.uniform(0.02, 0.03)};
      d.color = goal.color, d.color2 = goal.color2, d.texture = goal.texture;
    } else {
      d.kind = r.uniform() < 0.5 ? ObjectKind::kBox : ObjectKind::kCylinder;
      d.size = {r.uniform(0.015, 0.035), r.uniform(0.015, 0.035), r.uniform(0.015, 0.03)};
      d.color = detail::random_colour(r);
      do {
        d.color2 = detail::random_colour(r);
      } while ((d.color2 - d.color).norm() < 0.3);
    }
    const auto zones = detail::keep_out_zones(task);
    bool placed = false;
    for (int attempt = 0; attempt < 200 && !placed; ++attempt) {
      d.position = {r.uniform(kTableMinX + 0.05, kTableMaxX - 0.1), r.uniform(-0.35, 0.35)};
      d.yaw = r.uniform(-M_PI, M_PI);
      placed = detail::clear_of(zones, d.position, detail::footprint_radius(d), 0.04) &&
               camera_sees(task.scene.camera, object_centre(d));
    }
    if (placed) task.scene.objects.push_back(d);
  }
}

// Moves the scene's camera (position and target each by up to `cm` centimetres, uniform in a ball), keeping every
// object and the goal in view: a draw that loses one is drawn again (after 50, the camera stays).
inline void move_scene_camera(TaskSpec& task, double cm, VariationRng& r) {
  const CameraSpec nominal = task.scene.camera;
  for (int attempt = 0; attempt < 50; ++attempt) {
    task.scene.camera = nominal;
    task.scene.camera.position += r.in_ball(0.01 * cm);
    task.scene.camera.target += r.in_ball(0.01 * cm);
    try {
      validate_task(task, "camera variation");
      if (all_objects_in_view(task.scene)) return;
    } catch (const FormatError&) {
    }
  }
  task.scene.camera = nominal;
}

// The task with the variation's scene factors applied (seeded by `seed`, one stream per factor). The goal and the
// success rule are unchanged; a variation without scene factors returns the task as it is.
inline TaskSpec varied_task(const TaskSpec& task, const Variation& v, unsigned seed) {
  TaskSpec t = task;
  if (const double s = v[Factor::kLight]; s > 0) {
    VariationRng r(seed, Factor::kLight);
    SceneLights& l = t.scene.lights;
    const Eigen::Vector3d axis = Eigen::Vector3d::UnitZ().cross(r.unit_vector()).normalized();
    l.main_dir = Eigen::AngleAxisd(s * r.uniform(0.0, 30.0) * M_PI / 180.0, axis) * l.main_dir;
    l.main_pos += s * Eigen::Vector3d(r.uniform(-0.4, 0.4), r.uniform(-0.4, 0.4), r.uniform(-0.3, 0.3));
    const Eigen::Vector3d tint(1 + s * r.uniform(-0.15, 0.15), 1 + s * r.uniform(-0.15, 0.15),
                               1 + s * r.uniform(-0.15, 0.15));
    l.main_diffuse = (l.main_diffuse.array() * tint.array() * (1.0 + s * r.uniform(-0.35, 0.25))).min(1.0).matrix();
    l.fill_diffuse = (l.fill_diffuse * (1.0 + s * r.uniform(-0.5, 0.5))).cwiseMin(1.0);
  }
  if (const double s = v[Factor::kBackground]; s > 0) {
    VariationRng r(seed, Factor::kBackground);
    SceneSpec& sc = t.scene;
    sc.table_color = (1 - s) * sc.table_color + s * detail::background_colour(r);
    sc.table_pattern = r.uniform() < s ? static_cast<Pattern>(r.index(kPatternCount)) : Pattern::kChecker;
    sc.wall_color = (1 - s) * sc.wall_color + s * detail::background_colour(r);
    sc.wall_color2 = (1 - s) * sc.wall_color2 + s * detail::background_colour(r);
  }
  if (const double s = v[Factor::kTextures]; s > 0) {
    VariationRng r(seed, Factor::kTextures);
    for (auto& o : t.scene.objects) {
      const bool change = r.uniform() < s;
      const int pattern = 1 + r.index(kPatternCount - 1);  // any but the checker
      if (change) o.texture = static_cast<Pattern>(pattern);
    }
  }
  if (const double n = v[Factor::kLookalikes]; n > 0) {
    VariationRng r(seed, Factor::kLookalikes);
    add_distractors(t, static_cast<int>(n), true, r);
  }
  if (const double n = v[Factor::kDistractors]; n > 0) {
    VariationRng r(seed, Factor::kDistractors);
    add_distractors(t, static_cast<int>(n), false, r);
  }
  if (const double cm = v[Factor::kCamera]; cm > 0) {
    VariationRng r(seed, Factor::kCamera);
    move_scene_camera(t, cm, r);
  }
  return t;
}

// ---- Between the start and the goal image, and the sensor ----------------------------------------------------

// How the goal image's camera differs from the start's: a turn about its own centre, then a shift (base frame).
struct CameraMotion {
  Eigen::Vector3d shift = Eigen::Vector3d::Zero();  // m
  Eigen::Matrix3d turn = Eigen::Matrix3d::Identity();
  bool moved() const { return !shift.isZero() || !turn.isIdentity(); }
};

// Shift and turn of random directions, each between half and all of `level` (cm and degrees).
inline CameraMotion goal_camera_motion(const Variation& v, unsigned seed) {
  CameraMotion m;
  const double level = v[Factor::kCameraMotion];
  if (level <= 0) return m;
  VariationRng r(seed, Factor::kCameraMotion);
  m.shift = 0.01 * level * r.uniform(0.5, 1.0) * r.unit_vector();
  m.turn = Eigen::AngleAxisd(level * r.uniform(0.5, 1.0) * M_PI / 180.0, r.unit_vector()).toRotationMatrix();
  return m;
}

// Gain and white balance of the goal image against the start's: the gain 1 +- level (half and all of it, either
// sign), each channel's balance 1 +- level / 2.
inline void apply_exposure(Image& rgb, const Variation& v, unsigned seed) {
  const double e = v[Factor::kExposure];
  if (e <= 0 || rgb.empty()) return;
  VariationRng r(seed, Factor::kExposure);
  const double gain = 1.0 + (r.uniform() < 0.5 ? -1 : 1) * e * r.uniform(0.5, 1.0);
  double channel[3];
  for (double& c : channel) c = gain * (1.0 + 0.5 * e * r.uniform(-1.0, 1.0));
  for (int y = 0; y < rgb.height; ++y)
    for (int x = 0; x < rgb.width; ++x)
      for (int c = 0; c < std::min(rgb.channels, 3); ++c)
        rgb.at(x, y, c) = static_cast<std::uint8_t>(std::clamp(std::lround(rgb.at(x, y, c) * channel[c]), 0L, 255L));
}

// A D400-class stereo depth sensor (an active IR stereo pair, as Intel's RealSense D435 at 1280x720): depth from a
// disparity of f * B / z pixels with f = 640 px and a baseline B of 50 mm; the disparity's error is 0.08 px RMS
// (times the level), half of it per pixel and half shared over 8-pixel blocks (the matcher's window), so that the
// depth error's RMS grows as z^2 * 0.08 / (f * B): 0.9 mm at 0.6 m, 2.5 mm at 1 m. Disparity is quantised to 1/32
// px; below 0.28 m there is no reading; depth edges (a 3 cm step to a neighbour) lose 60 % of their pixels, dark
// surfaces (grey below 40 of 255) up to 80 %, and 0.2 % of all pixels drop out. 0 means no reading.
struct DepthSensorModel {
  double focal_px = 640.0, baseline_m = 0.05, disparity_rms_px = 0.08, subpixel = 1.0 / 32.0, min_range_m = 0.28;
  double edge_step_m = 0.03, edge_hole = 0.6, dark_grey = 40.0, dark_hole = 0.8, dropout = 0.002;
};

inline void apply_depth_sensor(BasicImage<float>& depth, const Image& rgb, double level, VariationRng& r,
                               const DepthSensorModel& m = {}) {
  if (level <= 0 || depth.empty()) return;
  const int w = depth.width, h = depth.height, block = 8;
  const int bw = w / block + 2, bh = h / block + 2;
  std::vector<double> coarse(static_cast<size_t>(bw) * bh);
  for (double& c : coarse) c = r.gaussian();
  const BasicImage<float> clean = depth;
  const double fb = m.focal_px * m.baseline_m, sigma = level * m.disparity_rms_px * std::sqrt(0.5);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const double z = clean.at(x, y);
      float& out = depth.at(x, y);
      if (!(z > 0)) continue;
      // Holes: out of range, at a depth edge, on a dark surface, and at random.
      double step = 0.0;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = std::clamp(x + dx, 0, w - 1), yy = std::clamp(y + dy, 0, h - 1);
          const double zz = clean.at(xx, yy);
          step = std::max(step, zz > 0 ? std::abs(zz - z) : 1.0);
        }
      double grey = 255.0;
      if (rgb.width == w && rgb.height == h && rgb.channels >= 3)
        grey = 0.299 * rgb.at(x, y, 0) + 0.587 * rgb.at(x, y, 1) + 0.114 * rgb.at(x, y, 2);
      const double dark = std::clamp((m.dark_grey - grey) / (0.5 * m.dark_grey), 0.0, 1.0) * m.dark_hole;
      const double u = r.uniform();
      if (z < m.min_range_m || (step > m.edge_step_m && u < m.edge_hole) || r.uniform() < dark ||
          r.uniform() < m.dropout) {
        out = 0.0f;
        continue;
      }
      // Disparity error: per pixel, plus the 8-pixel blocks' shared part (bilinear between block centres).
      const double fx = (x + 0.5) / block, fy = (y + 0.5) / block;
      const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
      const double ax = fx - x0, ay = fy - y0;
      const auto c = [&](int i, int j) { return coarse[static_cast<size_t>(j) * bw + i]; };
      const double shared = (1 - ay) * ((1 - ax) * c(x0, y0) + ax * c(x0 + 1, y0)) +
                            ay * ((1 - ax) * c(x0, y0 + 1) + ax * c(x0 + 1, y0 + 1));
      // Bilinear weights keep 4/9 of a unit variance on average: 1.5 x restores the shared part's half.
      double disparity = fb / z + sigma * (r.gaussian() + 1.5 * shared);
      disparity = std::max(m.subpixel, std::round(disparity / m.subpixel) * m.subpixel);
      out = static_cast<float>(fb / disparity);
    }
  }
}

// Read noise (Gaussian, sigma in grey levels) on every channel.
inline void apply_read_noise(Image& rgb, double sigma, VariationRng& r) {
  if (sigma <= 0) return;
  for (auto& p : rgb.pixels) p = static_cast<std::uint8_t>(std::clamp(std::lround(p + sigma * r.gaussian()), 0L, 255L));
}

// The image through a JPEG encoder (stb_image_write, 4:2:0 as cameras send) and back (libjpeg-turbo).
inline void apply_jpeg(Image& rgb, int quality) {
  if (quality <= 0 || rgb.empty()) return;
  std::vector<std::uint8_t> bytes;
  const auto sink = [](void* context, void* data, int size) {
    auto* out = static_cast<std::vector<std::uint8_t>*>(context);
    out->insert(out->end(), static_cast<std::uint8_t*>(data), static_cast<std::uint8_t*>(data) + size);
  };
  if (!stbi_write_jpg_to_func(sink, &bytes, rgb.width, rgb.height, rgb.channels, rgb.pixels.data(), quality)) {
    throw Error("variation: the JPEG encoder failed");
  }
  rgb = io::decode_image(bytes.data(), bytes.size(), rgb.channels);
}

// The camera's sensor: read noise and JPEG on each colour image, the depth sensor model on each depth image; every
// capture draws fresh noise (one stream per factor, advancing with the captures).
class CameraSensor {
 public:
  CameraSensor(const Variation& v, unsigned seed)
      : variation_(v), noise_(seed, Factor::kNoise), depth_(seed, Factor::kDepth) {}

  void colour(Image& rgb) {
    apply_read_noise(rgb, variation_[Factor::kNoise], noise_);
    apply_jpeg(rgb, static_cast<int>(variation_[Factor::kJpeg]));
  }
  // `clean_rgb`: the scene's colours before the sensor's noise (dark surfaces lose depth).
  void depth(BasicImage<float>& depth, const Image& clean_rgb) {
    apply_depth_sensor(depth, clean_rgb, variation_[Factor::kDepth], depth_);
  }

 private:
  Variation variation_;
  VariationRng noise_, depth_;
};

}  // namespace t2a::sim
