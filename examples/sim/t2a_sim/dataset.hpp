// Training data from the simulated robot (issue #7): track samples for the track model and demonstrations
// for the residual policy, written as safetensors shards plus a manifest (t2a-make-dataset).
//   tracks_NNNN.safetensors: initial, goal U8 (N, 128, 128, 3) (256-px renders through resize_like_pil),
//     tracks F32 (N, P, H, 2) in pixels of the 128x128 image, visible U8 (N, P, H).
//   demos_NNNN.safetensors: images U8 (E, T, 128, 128, 3), goal U8 (E, 128, 128, 3), tracks F32 (E, P, H, 2),
//     plan F32 (E, T, 10) (policy::plan_token of ā_t), action / residual F32 (E, T, 7) (translation, rotation
//     vector, gripper; base frame), action_token F32 (E, T, 10) (plan_token of the action), length I32 (E,),
//     success U8 (E,).
// Scenes hold one object of a trained kind (box, drawer, door, and where asked the stepped block); the G-level
// instances and the TG kinds are held out (held_out_json). Everything follows from the seed: sample i of a stream has
// its own derived seed.
#pragma once

#include "expert.hpp"
#include "sim_robot.hpp"
#include "sim_world.hpp"
#include "tasks.hpp"
#include "variation.hpp"

#include <track2act/geometry/se3.hpp>
#include <track2act/io/safetensors.hpp>
#include <track2act/policy/open_loop_plan.hpp>
#include <track2act/policy/residual.hpp>
#include <track2act/predict/endpoint_refinement.hpp>
#include <track2act/predict/resize.hpp>
#include <track2act/robot/safety.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <optional>
#include <random>
#include <string>
#include <vector>

namespace t2a::sim::dataset {

constexpr int kModelImage = 128;            // the track model's input size
constexpr int kPoints = 400;                // P
constexpr int kHorizon = 8;                 // H
constexpr int kDemoSteps = 50;              // T
constexpr double kHeldOutTolerance = 0.10;  // sizes within +-10% of a held-out instance are not sampled

// ---- Seeds -----------------------------------------------------------------------------------------

// The seed of item `index` of stream `stream` (0 tracks, 1 demos, 2 scene specs for tests) under `seed`.
inline std::uint32_t derived_seed(std::uint64_t seed, std::uint64_t stream, std::uint64_t index) {
  std::uint64_t z = seed * 0x9E3779B97F4A7C15ull + stream * 0xBF58476D1CE4E5B9ull + index * 0x94D049BB133111EBull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return static_cast<std::uint32_t>((z ^ (z >> 31)) & 0xffffffffu);
}

// ---- The generalisation split ----------------------------------------------------------------------

struct HeldOutInstance {
  std::string task;
  ObjectKind kind;
  Eigen::Vector3d size;
};

// The exact G-level instances of examples/sim/tasks (a test checks this list against the task files).
inline const std::vector<HeldOutInstance>& held_out_instances() {
  static const std::vector<HeldOutInstance> list = {
      {"box_move_turn", ObjectKind::kBox, {0.04, 0.03, 0.035}},
      {"drawer_open_wide", ObjectKind::kDrawer, {0.14, 0.18, 0.07}},
  };
  return list;
}

// The kinds training data may hold. The block is not in any evaluation task: it only widens the shapes (and
// heights) the track model sees moving, away from the held-out TG kinds.
inline bool trained_kind(ObjectKind k) {
  return k == ObjectKind::kBox || k == ObjectKind::kDrawer || k == ObjectKind::kDoor || k == ObjectKind::kBlock;
}

// True when `o` is within +-10% (every size entry) of a held-out instance of its kind; a box also with its
// horizontal extents swapped (the same box turned by 90 degrees).
inline bool near_held_out_instance(const ObjectSpec& o) {
  auto near = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    return ((a - b).array().abs() <= kHeldOutTolerance * b.array()).all();
  };
  for (const auto& h : held_out_instances()) {
    if (h.kind != o.kind) continue;
    if (near(o.size, h.size)) return true;
    if (o.kind == ObjectKind::kBox && near(Eigen::Vector3d(o.size.y(), o.size.x(), o.size.z()), h.size)) return true;
  }
  return false;
}

// Whether a scene may appear in training data: one object, of a trained kind, not near a held-out instance.
inline bool allowed_in_training(const SceneSpec& s) {
  return s.objects.size() == 1 && trained_kind(s.objects[0].kind) && !near_held_out_instance(s.objects[0]);
}

// `with_blocks`: the data holds stepped blocks (random_task's block_fraction > 0).
inline nlohmann::json held_out_json(bool with_blocks = false) {
  nlohmann::json inst = nlohmann::json::array();
  for (const auto& h : held_out_instances()) {
    inst.push_back({{"task", h.task},
                    {"level", "G"},
                    {"kind", to_string(h.kind)},
                    {"size", {h.size.x(), h.size.y(), h.size.z()}}});
  }
  nlohmann::json trained = {"box", "drawer", "door"};
  if (with_blocks) trained.push_back("block");
  return {{"trained_kinds", trained},
          {"held_out_kinds", {"cylinder", "jug"}},
          {"held_out_kinds_level", "TG"},
          {"objects_per_scene", 1},
          {"multi_object_scenes", "held out (CG level)"},
          {"held_out_instances", inst},
          {"instance_size_tolerance", kHeldOutTolerance},
          {"instance_rule",
           "no sampled object of the same kind has every size entry within +-10% of a held-out instance "
           "(boxes also with x and y swapped)"}};
}

// ---- Random scenes ---------------------------------------------------------------------------------

namespace detail {

inline double uniform(std::mt19937& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

inline Eigen::Vector3d random_colour(std::mt19937& rng) {
  return {uniform(rng, 0.1, 0.95), uniform(rng, 0.1, 0.95), uniform(rng, 0.1, 0.95)};
}

inline constexpr double deg(double d) { return d * M_PI / 180.0; }

}  // namespace detail

// A random single-object task of a trained kind (box, drawer or door), with random size, colours, pose, goal,
// light and camera jitter. Rejection-samples until the held-out rules hold. A fraction `block_fraction` of the
// seeds (drawn from a stream of their own, so 0 gives the tasks of old) holds a stepped block instead, moved as
// a box is: 2 to 4.5 cm half extents, 2.4 to 6 cm half height in all. A fraction `lift_fraction` of the box and
// block tasks (streams of their own again) leaves the table: the goal is also lifted 4 to 12 cm, and in half of
// them tilted 20 to 75 degrees about a random horizontal axis (lifted at least 6 cm, the way there raised 3 cm
// more, so that no corner passes through the table). Places on stands and lids are not drawn: they stay unseen.
inline TaskSpec random_task(std::uint32_t seed, double block_fraction = 0.0, double lift_fraction = 0.0) {
  using detail::uniform;
  std::mt19937 rng(seed);
  TaskSpec t;
  t.level = "MG";  // seen kinds, new instances and placements (never a G/CG/TG instance)
  ObjectSpec o;
  o.name = "object";
  const int kind = std::uniform_int_distribution<int>(0, 2)(rng);
  o.kind = kind == 0 ? ObjectKind::kBox : kind == 1 ? ObjectKind::kDrawer : ObjectKind::kDoor;
  if (static_cast<double>(derived_seed(seed, 300, 0)) < block_fraction * 4294967296.0) o.kind = ObjectKind::kBlock;
  for (int attempt = 0;; ++attempt) {
    if (o.kind == ObjectKind::kBlock) {
      o.size = {uniform(rng, 0.02, 0.045), uniform(rng, 0.02, 0.045), uniform(rng, 0.012, 0.03)};
    } else if (o.kind == ObjectKind::kBox) {
      const double narrow = uniform(rng, 0.02, 0.035), wide = uniform(rng, narrow, 0.045);  // half extents
      const bool swap = uniform(rng, 0, 1) < 0.5;
      o.size = {swap ? wide : narrow, swap ? narrow : wide, uniform(rng, 0.02, 0.04)};
    } else if (o.kind == ObjectKind::kDrawer) {
      o.size = {uniform(rng, 0.10, 0.15), uniform(rng, 0.12, 0.19), uniform(rng, 0.06, 0.09)};
    } else {
      o.size = {uniform(rng, 0.08, 0.12), uniform(rng, 0.008, 0.012), uniform(rng, 0.12, 0.17)};
    }
    if (!near_held_out_instance(o)) break;
    if (attempt > 1000) throw Error("random_task: cannot sample a size away from the held-out instances");
  }
  o.color = detail::random_colour(rng);
  do {
    o.color2 = detail::random_colour(rng);
  } while ((o.color2 - o.color).norm() < 0.35);
  t.goal.object = o.name;
  if (o.kind == ObjectKind::kBox || o.kind == ObjectKind::kBlock) {
    o.position = {uniform(rng, 0.42, 0.60), uniform(rng, -0.18, 0.18)};
    o.yaw = uniform(rng, -detail::deg(45), detail::deg(45));
    if (o.kind == ObjectKind::kBlock) o.yaw *= 4.0;  // the step may face any way
    for (int attempt = 0;; ++attempt) {
      const double d = uniform(rng, 0.05, 0.20), a = uniform(rng, -M_PI, M_PI);
      const Eigen::Vector2d to = o.position + d * Eigen::Vector2d(std::cos(a), std::sin(a));
      if ((to.x() >= 0.38 && to.x() <= 0.66 && to.y() >= -0.22 && to.y() <= 0.24) || attempt > 1000) {
        t.goal.translation = Eigen::Vector3d(to.x() - o.position.x(), to.y() - o.position.y(), 0.0);
        break;
      }
    }
    t.goal.yaw = uniform(rng, -detail::deg(45), detail::deg(45));
    t.success.position_tolerance = 0.03;
    t.success.rotation_tolerance = detail::deg(20);
    if (static_cast<double>(derived_seed(seed, 301, 0)) < lift_fraction * 4294967296.0) {
      std::mt19937 lift_rng(derived_seed(seed, 302, 0));
      const bool tilted = uniform(lift_rng, 0, 1) < 0.5;
      t.goal.translation.z() = uniform(lift_rng, tilted ? 0.06 : 0.04, 0.12);
      if (tilted) {
        t.goal.tilt = uniform(lift_rng, detail::deg(20), detail::deg(75));
        const double axis = uniform(lift_rng, -M_PI, M_PI);
        t.goal.tilt_axis = Eigen::Vector3d(std::cos(axis), std::sin(axis), 0.0);
        t.goal.clearance = 0.03;
      }
    }
  } else if (o.kind == ObjectKind::kDrawer) {
    o.position = {uniform(rng, 0.68, 0.78), uniform(rng, -0.10, 0.10)};
    o.yaw = uniform(rng, -detail::deg(12), detail::deg(12));
    t.goal.joint = uniform(rng, 0.05, 0.22);
    t.success.joint_tolerance = 0.03;
  } else {
    o.position = {uniform(rng, 0.72, 0.82), uniform(rng, -0.02, 0.18)};
    o.yaw = uniform(rng, -detail::deg(10), detail::deg(10));
    t.goal.joint = uniform(rng, detail::deg(20), detail::deg(75));
    t.success.joint_tolerance = 0.17;
  }
  t.scene.objects = {o};
  t.scene.lights.main_pos +=
      Eigen::Vector3d(uniform(rng, -0.25, 0.25), uniform(rng, -0.25, 0.25), uniform(rng, -0.3, 0.3));
  t.scene.table_color +=
      Eigen::Vector3d(uniform(rng, -0.08, 0.08), uniform(rng, -0.08, 0.08), uniform(rng, -0.08, 0.08));
  for (int i = 0; i < 3; ++i) t.scene.camera.position[i] += uniform(rng, -0.02, 0.02);
  for (int i = 0; i < 3; ++i) t.scene.camera.target[i] += uniform(rng, -0.02, 0.02);
  t.name = std::string(to_string(o.kind)) + (t.goal.translation.z() > 0.0 ? "_lift_" : "_") + std::to_string(seed);
  return t;
}

inline nlohmann::json vec_json(const Eigen::Ref<const Eigen::VectorXd>& v) {
  nlohmann::json j = nlohmann::json::array();
  for (int i = 0; i < v.size(); ++i) j.push_back(v[i]);
  return j;
}

// {"kind","level","seed","object":{...},"goal":{...},"camera":{...},"light":[...]}
inline nlohmann::json task_json(const TaskSpec& t, std::uint32_t seed) {
  const ObjectSpec& o = t.scene.objects.at(0);
  nlohmann::json goal;
  if (is_articulated(o.kind)) {
    goal = {{"joint", t.goal.joint}, {"unit", o.kind == ObjectKind::kDrawer ? "m" : "rad"}};
  } else {
    goal = {{"translation", vec_json(t.goal.translation)}, {"yaw_deg", t.goal.yaw * 180.0 / M_PI}};
    if (t.goal.tilt != 0.0) {
      goal["tilt_deg"] = t.goal.tilt * 180.0 / M_PI;
      goal["tilt_axis"] = vec_json(t.goal.tilt_axis);
    }
  }
  return {{"kind", to_string(o.kind)},
          {"level", t.level},
          {"seed", seed},
          {"object",
           {{"size", vec_json(o.size)},
            {"color", vec_json(o.color)},
            {"color2", vec_json(o.color2)},
            {"position", vec_json(o.position)},
            {"yaw_deg", o.yaw * 180.0 / M_PI}}},
          {"goal", goal},
          {"camera", {{"position", vec_json(t.scene.camera.position)}, {"target", vec_json(t.scene.camera.target)}}},
          {"light", vec_json(t.scene.lights.main_pos)}};
}

// ---- Track samples ---------------------------------------------------------------------------------

struct TrackSample {
  TaskSpec task;
  std::uint32_t seed = 0;
  io::Image initial, goal;  // 128x128 RGB
  Tracks tracks;            // P x H in pixels of the 128x128 image; step 0 = the query points
  int object_points = 0;    // query points drawn on the moving object
  nlohmann::json meta;
};

namespace detail {

// Pixels (cells of `cell` px) of the world's camera image whose ray hits `body`: the body's visible silhouette.
inline std::vector<Eigen::Vector2i> silhouette_cells(const SimWorld& world, int body, int cell) {
  std::vector<Eigen::Vector2i> cells;
  const int n = world.image_size();
  for (int y = 0; y < n; y += cell) {
    for (int x = 0; x < n; x += cell) {
      if (world.cast(Eigen::Vector2d(x + 0.5 * cell, y + 0.5 * cell)).body == body) cells.emplace_back(x, y);
    }
  }
  return cells;
}

inline io::Image to_model_image(const io::Image& rgb) {
  return predict::resize_like_pil(rgb, kModelImage, kModelImage);
}

// Tracks in pixels of a W-wide image to the 128x128 model image.
inline Tracks to_model_pixels(const Tracks& in) {
  const float sx = static_cast<float>(kModelImage) / static_cast<float>(in.image_size().width);
  const float sy = static_cast<float>(kModelImage) / static_cast<float>(in.image_size().height);
  Tracks out(in.num_points(), in.horizon(), {kModelImage, kModelImage});
  for (int p = 0; p < in.num_points(); ++p) {
    for (int t = 0; t < in.horizon(); ++t) {
      out.set_point(p, t, Eigen::Vector2f(in.x(p, t) * sx, in.y(p, t) * sy));
      out.set_visible(p, t, in.visible(p, t));
    }
  }
  return out;
}

constexpr int kSilhouetteCell = 4;
constexpr int kMinSilhouetteCells = 12;  // the object must cover at least this many 4x4 cells of the 256 image
constexpr int kMinGridObjectPoints = 6;  // grid layout: Algorithm 1's smallest rigid group

}  // namespace detail

// Where a track sample's 400 query points lie.
enum class QueryLayout {
  kObjectQuarter,  // a quarter on the object's visible silhouette, the rest uniform over the image (shuffled)
  kGrid,           // the default 20x20 grid, as the episodes query it (a 6 cm box covers about 14 points)
};

namespace detail {

struct SampleQueries {
  Points2f points;        // kPoints x 2, pixels of the world's camera image
  int object_points = 0;  // how many lie on the object
};

// The default grid, when at least kMinGridObjectPoints of it hit the object.
inline std::optional<SampleQueries> grid_queries(const SimWorld& world, int body) {
  SampleQueries q{default_query_grid({world.image_size(), world.image_size()}), 0};
  for (int p = 0; p < kPoints; ++p)
    q.object_points += world.cast(q.points.row(p).transpose().cast<double>()).body == body;
  if (q.object_points < kMinGridObjectPoints) return std::nullopt;
  return q;
}

// A quarter of the points on the object's silhouette `cells`, the rest uniform over the image, shuffled.
inline std::optional<SampleQueries> object_quarter_queries(const SimWorld& world, int body,
                                                           const std::vector<Eigen::Vector2i>& cells,
                                                           std::uint32_t scene_seed) {
  std::mt19937 rng(derived_seed(scene_seed, 200, 0));
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<Eigen::Vector2f> points;
  const int on_object = kPoints / 4, n = world.image_size();
  for (int tries = 0; static_cast<int>(points.size()) < on_object && tries < 100 * on_object; ++tries) {
    const auto& c = cells[std::uniform_int_distribution<size_t>(0, cells.size() - 1)(rng)];
    // y before x: g++'s order for the former one-call form (argument order is unspecified; see episode.hpp).
    const double uy = unit(rng), ux = unit(rng);
    const Eigen::Vector2d px(c.x() + kSilhouetteCell * ux, c.y() + kSilhouetteCell * uy);
    if (world.cast(px).body == body) points.push_back(px.cast<float>());
  }
  if (static_cast<int>(points.size()) < on_object) return std::nullopt;
  SampleQueries q{Points2f(kPoints, 2), static_cast<int>(points.size())};
  while (static_cast<int>(points.size()) < kPoints) {
    const double uy = unit(rng), ux = unit(rng);  // y first, as above
    points.emplace_back(static_cast<float>(n * ux), static_cast<float>(n * uy));
  }
  std::shuffle(points.begin(), points.end(), rng);
  for (int p = 0; p < kPoints; ++p) q.points.row(p) = points[static_cast<size_t>(p)].transpose();
  return q;
}

}  // namespace detail

// One track sample from its seed. A scene whose object is barely visible (kGrid: hit by fewer than 6 grid points)
// is re-drawn (derived seeds).
// `block_fraction`, `lift_fraction`: random_task's.
// `variation`: scene and sensor variation (variation.hpp), drawn from a stream of the scene's own (none: the samples
// of old, bit for bit). The tracks stay the object's motion in the start camera, also where the goal camera moved:
// the model learns the scene-relative motion that the planner needs.
inline TrackSample make_track_sample(std::uint32_t seed, QueryLayout layout = QueryLayout::kObjectQuarter,
                                     double block_fraction = 0.0, const Variation& variation = {},
                                     double lift_fraction = 0.0) {
  for (std::uint32_t attempt = 0;; ++attempt) {
    if (attempt > 50) throw Error("make_track_sample: no scene with an object the queries can hit after 50 draws");
    const std::uint32_t scene_seed = attempt == 0 ? seed : derived_seed(seed, 100, attempt);
    const unsigned variation_seed = derived_seed(scene_seed, 400, 0);
    TaskSpec task = random_task(scene_seed, block_fraction, lift_fraction);
    if (variation.any_scene()) task = varied_task(task, variation, variation_seed);
    SimWorld world(task.scene);
    world.step(50);  // free objects settle on the table
    const auto states = interpolated_states(world, task, kHorizon);
    world.restore(states.front());
    const int body = world.id(mjOBJ_BODY, task.goal.object);
    const auto cells = detail::silhouette_cells(world, body, detail::kSilhouetteCell);
    if (static_cast<int>(cells.size()) < detail::kMinSilhouetteCells) continue;
    const auto queries = layout == QueryLayout::kGrid ? detail::grid_queries(world, body)
                                                      : detail::object_quarter_queries(world, body, cells, scene_seed);
    if (!queries) continue;
    const Points2f& query = queries->points;
    const int object_points = queries->object_points;
    Tracks tracks = world.ground_truth_tracks(query, states);
    for (int p = 0; p < kPoints; ++p) tracks.set_point(p, 0, query.row(p).transpose());  // exactly the queries
    TrackSample s;
    s.task = task;
    s.seed = scene_seed;
    CameraSensor sensor(variation, variation_seed);
    const CameraMotion motion = goal_camera_motion(variation, variation_seed);
    world.restore(states.back());
    io::Image goal = motion.moved() ? world.render_moved(motion.shift, motion.turn).rgb : world.render().rgb;
    apply_exposure(goal, variation, variation_seed);
    sensor.colour(goal);
    s.goal = detail::to_model_image(goal);
    world.restore(states.front());
    io::Image initial = world.render().rgb;
    sensor.colour(initial);
    s.initial = detail::to_model_image(initial);
    s.tracks = detail::to_model_pixels(tracks);
    s.object_points = object_points;
    s.meta = task_json(task, scene_seed);
    s.meta["object_points"] = object_points;
    s.meta["queries"] = layout == QueryLayout::kGrid ? "grid" : "object_quarter";
    return s;
  }
}

// ---- Demonstrations ----------------------------------------------------------------------------------

// Who labels a demonstration.
//   kOraclePlan (default): the open-loop plan from the exact tracks, step t at control step t, so that the label
//     and the plan the policy is given share one timeline; the policy's plan ā comes from *degraded* tracks
//     (below), so the residual is what turns a plan from imperfect tracks into the one from exact tracks.
//   kExpert: the scripted expert (expert.hpp: grasps the handle site, follows the true object motion), from the
//     measured pose; ā is the exact-track plan. Its path and timing differ from any plan, so most of its residual
//     is not predictable from the inputs (measured: the policy trained on it lost to the open-loop plan).
enum class Demonstrator { kOraclePlan, kExpert };

// A track model for the demonstrations: tracks (input pixels) of `queries` from the start and the goal image,
// sampled with `seed`.
using PredictTracksFn =
    std::function<Tracks(const io::Image& start, const io::Image& goal, const Points2f& queries, std::uint32_t seed)>;

struct DemoOptions {
  int steps = kDemoSteps;  // T
  Demonstrator demonstrator = Demonstrator::kOraclePlan;
  // kOraclePlan: the tracks the policy's plan ā is made from (and the tracks stored with the episode) are the
  // exact ones with every point's displacement scaled by one factor per episode, plus Gaussian noise of
  // track_noise pixels (256-px image) from the second step on. The factor is 1 in a fraction exact_fraction of
  // the episodes (the policy must leave an exact plan alone), else drawn uniformly from [track_scale_min,
  // track_scale_max]: plans that fall short (the small track models' motions do) and plans that overshoot.
  // A degradation whose plan fails is re-drawn twice, then the exact tracks are used.
  double track_scale_min = 0.3;
  double track_scale_max = 1.4;
  double exact_fraction = 0.25;
  double track_noise = 1.5;
  // kOraclePlan: in a fraction predicted_fraction of the episodes the policy's plan comes instead from the tracks
  // that predict_tracks gives for the rendered start and goal images at the 20x20 grid (a track model's own
  // predictions: what the policy will correct; t2a-make-dataset --demo-track-weights). When they give no plan the
  // episode falls back to a degradation. Drawn from a stream of its own: fraction 0 changes nothing.
  PredictTracksFn predict_tracks;
  double predicted_fraction = 0.0;
  // The main job's planner options (t2a-eval --planar-motion --refine endpoints): every plan, the label's and the
  // policy's, refit as planar motions; the predicted tracks' ends refined against the goal image. Off: as before.
  bool planar_motion = false;
  std::optional<predict::EndpointRefinementOptions> refine_endpoints;
  double noise_fraction = 0.3;      // steps whose executed command gets small Gaussian noise
  double noise_translation = 0.01;  // m, per axis
  double noise_rotation = 0.05;     // rad, per axis
  double kick_fraction = 0.05;      // steps with a larger perturbation (not while grasping)
  double kick_translation = 0.03;
  double kick_rotation = 0.15;
  double max_step_translation = 0.035;  // m: the expert's label moves at most this far from the measured pose
  double max_step_rotation = 0.16;      // rad
};

inline const char* to_string(Demonstrator d) { return d == Demonstrator::kExpert ? "expert" : "oracle-plan"; }

inline Demonstrator demonstrator_from_string(const std::string& s) {
  if (s == "oracle-plan") return Demonstrator::kOraclePlan;
  if (s == "expert") return Demonstrator::kExpert;
  throw InvalidArgument("unknown demonstrator '" + s + "' (expected oracle-plan or expert)");
}

struct DemoEpisode {
  TaskSpec task;
  std::uint32_t seed = 0;
  io::Image goal;                       // 128x128
  std::vector<io::Image> images;        // T observations, 128x128
  Tracks tracks;                        // the 20x20 grid's tracks ā was made from (degraded or exact), 128-px
  std::vector<policy::PlanStep> plan;   // ā_t, t < T (padded with the last step)
  std::vector<policy::PlanStep> label;  // the clean demonstrator action at each step
  double track_scale = 1.0;             // the degradation of `tracks` (1 and no noise: the exact tracks)
  std::string plan_source = "exact";    // where `tracks` come from: exact, degraded or predicted
  int length = 0;
  bool success = false;
  SuccessReport report;
  int perturbed_steps = 0;
  nlohmann::json meta;
};

namespace detail {

// The first step from `from` toward `to`, at most max_t / max_r away; `reached` when that is `to` itself.
inline Pose step_toward(const Pose& from, const Pose& to, double max_t, double max_r, bool& reached) {
  const Eigen::Quaterniond qa(from.linear()), qb(to.linear());
  const double d = (to.translation() - from.translation()).norm(), a = qa.angularDistance(qb);
  double s = 1.0;
  if (d > max_t) s = std::min(s, max_t / d);
  if (a > max_r) s = std::min(s, max_r / a);
  reached = s >= 1.0;
  if (reached) return to;
  Pose out = Pose::Identity();
  out.linear() = qa.slerp(s, qb).toRotationMatrix();
  out.translation() = (1 - s) * from.translation() + s * to.translation();
  return out;
}

inline Eigen::Vector3d gaussian3(std::mt19937& rng, double sigma) {
  std::normal_distribution<double> g(0.0, sigma);
  const double x = g(rng), y = g(rng), z = g(rng);
  return {x, y, z};
}

// Every point's displacement from its first position times `scale`, plus Gaussian noise of `noise` pixels from
// the second step on (the first step, the queries, stays exact). Visibility is kept.
inline Tracks degraded_tracks(const Tracks& exact, double scale, double noise, std::mt19937& rng) {
  std::normal_distribution<double> g(0.0, noise > 0.0 ? noise : 1.0);  // its sigma must be positive
  const auto jitter = [&] { return noise > 0.0 ? g(rng) : 0.0; };
  Tracks out = exact;
  for (int p = 0; p < exact.num_points(); ++p) {
    for (int t = 1; t < exact.horizon(); ++t) {
      const double dx = scale * (exact.x(p, t) - exact.x(p, 0)) + jitter();
      const double dy = scale * (exact.y(p, t) - exact.y(p, 0)) + jitter();
      out.x(p, t) = static_cast<float>(exact.x(p, 0) + dx);
      out.y(p, t) = static_cast<float>(exact.y(p, 0) + dy);
    }
  }
  return out;
}

}  // namespace detail

// One demonstration from its seed: the demonstrator (DemoOptions) in closed loop through SafeRobot, noise on the
// executed command, its clean action as the label. Scenes whose exact-track plan fails are re-drawn (derived
// seeds); `redrawn` counts them. Compiled once, in dataset.cpp (the planner is slow to compile).
DemoEpisode make_demo_episode(std::uint32_t seed, const DemoOptions& options = {}, int* redrawn = nullptr);

// (translation, rotation vector, gripper)
inline void put7(float* out, const Eigen::Vector3d& tr, const Eigen::Vector3d& rot, double gripper) {
  for (int i = 0; i < 3; ++i) out[i] = static_cast<float>(tr[i]);
  for (int i = 0; i < 3; ++i) out[3 + i] = static_cast<float>(rot[i]);
  out[6] = static_cast<float>(gripper);
}

// ---- Shards ---------------------------------------------------------------------------------------

namespace detail {

inline void append_image(std::vector<std::uint8_t>& out, const io::Image& im) {
  if (im.width != kModelImage || im.height != kModelImage || im.channels != 3) {
    throw Error("dataset: an image is not 128x128 RGB");
  }
  out.insert(out.end(), im.pixels.begin(), im.pixels.end());
}

inline void append_tracks(std::vector<float>& xy, std::vector<std::uint8_t>& vis, const Tracks& tr) {
  for (int p = 0; p < tr.num_points(); ++p) {
    for (int t = 0; t < tr.horizon(); ++t) {
      xy.push_back(tr.x(p, t));
      xy.push_back(tr.y(p, t));
      vis.push_back(tr.visible(p, t) ? 1 : 0);
    }
  }
}

}  // namespace detail

inline void write_track_shard(const std::vector<TrackSample>& samples, const std::string& path) {
  const auto N = static_cast<std::int64_t>(samples.size());
  std::vector<std::uint8_t> initial, goal, visible;
  std::vector<float> tracks;
  nlohmann::json meta = nlohmann::json::array();
  for (const auto& s : samples) {
    detail::append_image(initial, s.initial);
    detail::append_image(goal, s.goal);
    detail::append_tracks(tracks, visible, s.tracks);
    meta.push_back(s.meta);
  }
  io::SafeTensorsWriter w;
  w.add("initial", io::Dtype::kU8, {N, kModelImage, kModelImage, 3}, initial.data(), initial.size());
  w.add("goal", io::Dtype::kU8, {N, kModelImage, kModelImage, 3}, goal.data(), goal.size());
  w.add_f32("tracks", {N, kPoints, kHorizon, 2}, tracks.data());
  w.add("visible", io::Dtype::kU8, {N, kPoints, kHorizon}, visible.data(), visible.size());
  w.set_metadata("format", "track2act.dataset.tracks");
  w.set_metadata("version", "1");
  w.set_metadata("samples", meta.dump());
  w.write(path);
}

inline void write_demo_shard(const std::vector<DemoEpisode>& episodes, int T, const std::string& path) {
  const auto E = static_cast<std::int64_t>(episodes.size());
  std::vector<std::uint8_t> images, goal, visible, success;
  std::vector<float> tracks, plan, action, residual, action_token;
  std::vector<std::int32_t> length;
  nlohmann::json meta = nlohmann::json::array();
  for (const auto& e : episodes) {
    for (int t = 0; t < T; ++t) detail::append_image(images, e.images[static_cast<size_t>(t)]);
    detail::append_image(goal, e.goal);
    detail::append_tracks(tracks, visible, e.tracks);
    for (int t = 0; t < T; ++t) {
      const auto& a = e.plan[static_cast<size_t>(t)];
      const auto& x = e.label[static_cast<size_t>(t)];
      const auto pt = policy::plan_token(a), xt = policy::plan_token(x);
      plan.insert(plan.end(), pt.data(), pt.data() + 10);
      action_token.insert(action_token.end(), xt.data(), xt.data() + 10);
      const auto abs = policy::action_of(x);
      float buf[7];
      put7(buf, abs.translation, abs.rotation, abs.gripper);
      action.insert(action.end(), buf, buf + 7);
      const auto d = policy::residual_between(a, x);
      put7(buf, d.translation, d.rotation, d.gripper);
      residual.insert(residual.end(), buf, buf + 7);
    }
    length.push_back(e.length);
    success.push_back(e.success ? 1 : 0);
    meta.push_back(e.meta);
  }
  io::SafeTensorsWriter w;
  w.add("images", io::Dtype::kU8, {E, T, kModelImage, kModelImage, 3}, images.data(), images.size());
  w.add("goal", io::Dtype::kU8, {E, kModelImage, kModelImage, 3}, goal.data(), goal.size());
  w.add_f32("tracks", {E, kPoints, kHorizon, 2}, tracks.data());
  w.add_f32("plan", {E, T, 10}, plan.data());
  w.add_f32("action", {E, T, 7}, action.data());
  w.add_f32("residual", {E, T, 7}, residual.data());
  w.add_f32("action_token", {E, T, 10}, action_token.data());
  w.add("length", io::Dtype::kI32, {E}, length.data(), length.size() * sizeof(std::int32_t));
  w.add("success", io::Dtype::kU8, {E}, success.data(), success.size());
  w.set_metadata("format", "track2act.dataset.demos");
  w.set_metadata("version", "1");
  w.set_metadata("samples", meta.dump());
  w.write(path);
}

// ---- The whole dataset ------------------------------------------------------------------------------

struct DatasetOptions {
  std::string out_dir;
  int track_samples = 1000;
  int demo_episodes = 50;
  int samples_per_shard = 256;  // track samples per shard
  int episodes_per_shard = 16;  // demo episodes per shard (an episode holds T images)
  int demo_steps = kDemoSteps;  // T
  double grid_fraction = 0.0;   // fraction of track samples with QueryLayout::kGrid (drawn per sample)
  double block_fraction = 0.0;  // fraction of track samples whose object is a stepped block (random_task)
  double lift_fraction = 0.0;   // fraction of box and block track samples lifted and tilted (random_task)
  Variation variation;          // scene and sensor variation of the track samples (make_track_sample)
  Demonstrator demonstrator = Demonstrator::kOraclePlan;
  double demo_track_scale_min = DemoOptions().track_scale_min;  // the demonstrations' degradation (DemoOptions)
  double demo_track_scale_max = DemoOptions().track_scale_max;
  double demo_exact_fraction = DemoOptions().exact_fraction;
  PredictTracksFn demo_predict_tracks;  // DemoOptions::predict_tracks / predicted_fraction
  double demo_predicted_fraction = 0.0;
  std::string demo_track_model;        // recorded in the manifest: the weights behind demo_predict_tracks
  bool demo_planar_motion = false;     // DemoOptions::planar_motion
  bool demo_refine_endpoints = false;  // DemoOptions::refine_endpoints (default options)
  bool demo_refine_groups = false;     // DemoOptions::refine_endpoints = EndpointRefinementOptions::with_groups()
  bool demo_refine_changes = false;    // DemoOptions::refine_endpoints = EndpointRefinementOptions::with_changes()
  std::uint64_t seed = 0;
  std::string command;                               // recorded in the manifest
  std::function<void(const std::string&)> progress;  // one line per call; null: silent
};

struct DatasetSummary {
  nlohmann::json manifest;
  double track_seconds = 0.0, demo_seconds = 0.0;
  int demo_successes = 0;
};

inline std::string shard_name(const char* prefix, int index) {
  char name[64];
  std::snprintf(name, sizeof name, "%s_%04d.safetensors", prefix, index);
  return name;
}

inline DatasetSummary write_dataset(const DatasetOptions& o) {
  namespace fs = std::filesystem;
  if (o.out_dir.empty()) throw InvalidArgument("write_dataset: no output folder");
  if (o.track_samples < 0 || o.demo_episodes < 0) throw InvalidArgument("write_dataset: negative counts");
  if (o.samples_per_shard < 1 || o.episodes_per_shard < 1 || o.demo_steps < 1) {
    throw InvalidArgument("write_dataset: shard sizes and steps must be positive");
  }
  if (!(o.grid_fraction >= 0.0 && o.grid_fraction <= 1.0)) {
    throw InvalidArgument("write_dataset: grid_fraction must be in [0, 1], got " + std::to_string(o.grid_fraction));
  }
  if (!(o.block_fraction >= 0.0 && o.block_fraction <= 1.0)) {
    throw InvalidArgument("write_dataset: block_fraction must be in [0, 1], got " + std::to_string(o.block_fraction));
  }
  if (!(o.lift_fraction >= 0.0 && o.lift_fraction <= 1.0)) {
    throw InvalidArgument("write_dataset: lift_fraction must be in [0, 1], got " + std::to_string(o.lift_fraction));
  }
  fs::create_directories(o.out_dir);
  using clock = std::chrono::steady_clock;
  auto say = [&](const std::string& s) {
    if (o.progress) o.progress(s);
  };
  DatasetSummary summary;
  nlohmann::json tracks_list = nlohmann::json::array(), demos_list = nlohmann::json::array();
  const auto t0 = clock::now();
  auto seconds_since = [](clock::time_point a) { return std::chrono::duration<double>(clock::now() - a).count(); };
  for (int first = 0, shard = 0; first < o.track_samples; first += o.samples_per_shard, ++shard) {
    const int n = std::min(o.samples_per_shard, o.track_samples - first);
    std::vector<TrackSample> samples;
    for (int i = first; i < first + n; ++i) {
      const auto u = static_cast<std::uint64_t>(i);
      const bool grid = static_cast<double>(derived_seed(o.seed, 2, u)) < o.grid_fraction * 4294967296.0;
      samples.push_back(make_track_sample(derived_seed(o.seed, 0, u),
                                          grid ? QueryLayout::kGrid : QueryLayout::kObjectQuarter, o.block_fraction,
                                          o.variation, o.lift_fraction));
      if ((i + 1) % 25 == 0 || i + 1 == o.track_samples) {
        char line[128];
        std::snprintf(line, sizeof line, "tracks %d/%d (%.1f s)", i + 1, o.track_samples, seconds_since(t0));
        say(line);
      }
    }
    const std::string name = shard_name("tracks", shard);
    write_track_shard(samples, o.out_dir + "/" + name);
    tracks_list.push_back({{"file", name}, {"samples", n}});
  }
  summary.track_seconds = seconds_since(t0);
  const auto t1 = clock::now();
  int redrawn = 0;
  DemoOptions demo_options;
  demo_options.steps = o.demo_steps;
  demo_options.demonstrator = o.demonstrator;
  demo_options.track_scale_min = o.demo_track_scale_min;
  demo_options.track_scale_max = o.demo_track_scale_max;
  demo_options.exact_fraction = o.demo_exact_fraction;
  demo_options.predict_tracks = o.demo_predict_tracks;
  demo_options.predicted_fraction = o.demo_predicted_fraction;
  demo_options.planar_motion = o.demo_planar_motion;
  if (o.demo_refine_endpoints) demo_options.refine_endpoints = predict::EndpointRefinementOptions{};
  if (o.demo_refine_groups) demo_options.refine_endpoints = predict::EndpointRefinementOptions::with_groups();
  if (o.demo_refine_changes) demo_options.refine_endpoints = predict::EndpointRefinementOptions::with_changes();
  int predicted = 0;
  for (int first = 0, shard = 0; first < o.demo_episodes; first += o.episodes_per_shard, ++shard) {
    const int n = std::min(o.episodes_per_shard, o.demo_episodes - first);
    std::vector<DemoEpisode> episodes;
    for (int i = first; i < first + n; ++i) {
      episodes.push_back(
          make_demo_episode(derived_seed(o.seed, 1, static_cast<std::uint64_t>(i)), demo_options, &redrawn));
      summary.demo_successes += episodes.back().success;
      predicted += episodes.back().plan_source == "predicted";
      char line[200];
      std::snprintf(
          line, sizeof line, "demos %d/%d (%.1f s), the demonstrator reached the goal in %d%s", i + 1, o.demo_episodes,
          seconds_since(t1), summary.demo_successes,
          o.demo_predicted_fraction > 0 ? (", plans from predicted tracks: " + std::to_string(predicted)).c_str() : "");
      say(line);
    }
    const std::string name = shard_name("demos", shard);
    write_demo_shard(episodes, o.demo_steps, o.out_dir + "/" + name);
    demos_list.push_back({{"file", name}, {"episodes", n}});
  }
  summary.demo_seconds = seconds_since(t1);
  nlohmann::json m;
  m["format"] = "track2act.dataset";
  m["version"] = 1;
  m["tracks"] = tracks_list;
  m["demos"] = demos_list;
  m["held_out"] = held_out_json(o.block_fraction > 0.0);
  m["seed"] = o.seed;
  m["grid_fraction"] = o.grid_fraction;
  if (o.block_fraction > 0.0) m["block_fraction"] = o.block_fraction;
  if (o.lift_fraction > 0.0) m["lift_fraction"] = o.lift_fraction;
  if (o.variation.any()) m["variation"] = to_string(o.variation);
  m["command"] = o.command;
  m["points"] = kPoints;
  m["horizon"] = kHorizon;
  m["demo_steps"] = o.demo_steps;
  m["demonstrator"] = to_string(o.demonstrator);
  if (o.demonstrator == Demonstrator::kOraclePlan) {
    m["demo_track_scale"] = {o.demo_track_scale_min, o.demo_track_scale_max};
    m["demo_exact_fraction"] = o.demo_exact_fraction;
    m["demo_planar_motion"] = o.demo_planar_motion;
    m["demo_refine_endpoints"] = o.demo_refine_endpoints;
    m["demo_refine_groups"] = o.demo_refine_groups;
    m["demo_refine_changes"] = o.demo_refine_changes;
    if (o.demo_predicted_fraction > 0) {
      m["demo_predicted_fraction"] = o.demo_predicted_fraction;
      m["demo_track_model"] = o.demo_track_model;
      m["demo_predicted_episodes"] = predicted;
    }
  }
  m["image_size"] = kModelImage;
  m["pixels"] = "tracks in pixels of the 128x128 model image (the 256-px renders scaled by 0.5)";
  m["demonstrator_success"] = {
      {"episodes", o.demo_episodes},
      {"successes", summary.demo_successes},
      {"fraction", o.demo_episodes > 0 ? static_cast<double>(summary.demo_successes) / o.demo_episodes : 0.0},
      {"scenes_redrawn_for_failed_plans", redrawn}};
  std::ofstream f(o.out_dir + "/manifest.json", std::ios::trunc);
  if (!f) throw IoError(o.out_dir + "/manifest.json: cannot open for writing");
  f << m.dump(2) << "\n";
  if (!f) throw IoError(o.out_dir + "/manifest.json: write failed");
  summary.manifest = m;
  return summary;
}

}  // namespace t2a::sim::dataset
