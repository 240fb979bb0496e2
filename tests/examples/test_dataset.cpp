// t2a-make-dataset's data (examples/sim/t2a_sim/dataset.hpp): shard format, ground-truth tracks, determinism,
// the held-out generalisation split and the residual labels of the demonstrations. Small sizes: a few samples
// and two demo episodes of 10 steps.
#include <t2a_sim/dataset.hpp>

#include <track2act/io/json_file.hpp>

#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace {

namespace ds = t2a::sim::dataset;
namespace fs = std::filesystem;
using t2a::io::Dtype;
using t2a::io::SafeTensors;

std::string temp_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("t2a_test_dataset_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p.string();
}

ds::DatasetOptions small(const std::string& dir, std::uint64_t seed, int demos = 2) {
  ds::DatasetOptions o;
  o.out_dir = dir;
  o.track_samples = 3;
  o.samples_per_shard = 2;
  o.demo_episodes = demos;
  o.demo_steps = 10;
  o.seed = seed;
  o.command = "test";
  return o;
}

// One small dataset per test process (seed 7), removed when the process ends.
const std::string& dataset_dir() {
  struct Dir {
    std::string path;
    Dir() : path(temp_dir("main")) { ds::write_dataset(small(path, 7)); }
    ~Dir() {
      std::error_code ignored;
      fs::remove_all(path, ignored);
    }
  };
  static const Dir dir;
  return dir.path;
}

std::vector<char> bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

void expect_tensor(const SafeTensors& f, const std::string& name, Dtype dtype, const std::vector<std::int64_t>& shape) {
  ASSERT_TRUE(f.contains(name)) << name;
  EXPECT_EQ(f.info(name).dtype, dtype) << name;
  EXPECT_EQ(f.info(name).shape, shape) << name;
}

}  // namespace

TEST(Dataset, ShardsParseWithTheDocumentedDtypesAndShapes) {
  const std::string dir = dataset_dir();
  const auto manifest = t2a::io::read_json_file(dir + "/manifest.json");
  EXPECT_EQ(manifest["format"], "track2act.dataset");
  EXPECT_EQ(manifest["version"], 1);
  EXPECT_EQ(manifest["seed"], 7);
  ASSERT_EQ(manifest["tracks"].size(), 2u);
  EXPECT_EQ(manifest["tracks"][0]["file"], "tracks_0000.safetensors");
  EXPECT_EQ(manifest["tracks"][0]["samples"], 2);
  EXPECT_EQ(manifest["tracks"][1]["samples"], 1);
  ASSERT_EQ(manifest["demos"].size(), 1u);
  EXPECT_EQ(manifest["demos"][0]["episodes"], 2);
  EXPECT_TRUE(manifest.contains("held_out"));
  EXPECT_TRUE(manifest["demonstrator_success"].contains("fraction"));

  for (const auto& entry : manifest["tracks"]) {
    const auto f = SafeTensors::open(dir + "/" + entry["file"].get<std::string>());
    const std::int64_t N = entry["samples"];
    expect_tensor(f, "initial", Dtype::kU8, {N, 128, 128, 3});
    expect_tensor(f, "goal", Dtype::kU8, {N, 128, 128, 3});
    expect_tensor(f, "tracks", Dtype::kF32, {N, 400, 8, 2});
    expect_tensor(f, "visible", Dtype::kU8, {N, 400, 8});
    EXPECT_EQ(f.metadata_or("format", ""), "track2act.dataset.tracks");
    EXPECT_EQ(f.metadata_or("version", ""), "1");
    const auto samples = nlohmann::json::parse(f.metadata_or("samples", "[]"));
    ASSERT_EQ(static_cast<std::int64_t>(samples.size()), N);
    for (const auto& s : samples) {
      for (const char* key : {"kind", "level", "seed", "object", "goal"}) EXPECT_TRUE(s.contains(key)) << key;
    }
    for (float v : f.to_float("tracks")) {  // inside (or near) the 128x128 image
      EXPECT_GT(v, -64.0f);
      EXPECT_LT(v, 192.0f);
    }
  }
  const auto d = SafeTensors::open(dir + "/demos_0000.safetensors");
  expect_tensor(d, "images", Dtype::kU8, {2, 10, 128, 128, 3});
  expect_tensor(d, "goal", Dtype::kU8, {2, 128, 128, 3});
  expect_tensor(d, "tracks", Dtype::kF32, {2, 400, 8, 2});
  expect_tensor(d, "plan", Dtype::kF32, {2, 10, 10});
  expect_tensor(d, "action", Dtype::kF32, {2, 10, 7});
  expect_tensor(d, "residual", Dtype::kF32, {2, 10, 7});
  expect_tensor(d, "length", Dtype::kI32, {2});
  EXPECT_EQ(d.metadata_or("format", ""), "track2act.dataset.demos");
  for (auto l : d.to_int64("length")) EXPECT_EQ(l, 10);
  // The demo tracks start on the default 20x20 grid (of the 256 image, in 128-px pixels).
  const auto tracks = d.to_float("tracks");
  const auto grid = t2a::default_query_grid({256, 256});
  for (int p = 0; p < 400; ++p) {
    EXPECT_NEAR(tracks[static_cast<size_t>(p) * 16], 0.5f * grid(p, 0), 1e-3);
    EXPECT_NEAR(tracks[static_cast<size_t>(p) * 16 + 1], 0.5f * grid(p, 1), 1e-3);
  }
}

TEST(Dataset, TracksStartAtTheQueryPointsAndFollowTheObject) {
  const auto sample = ds::make_track_sample(ds::derived_seed(7, 0, 0));
  EXPECT_GE(sample.object_points, 100);
  // Recompute the ground truth of the same query points in the same scene: step 0 projects back onto the query
  // points (within float noise), the other steps are the stored ones.
  t2a::sim::SimWorld world(sample.task.scene);
  world.step(50);
  const auto states = t2a::sim::interpolated_states(world, sample.task, 8);
  t2a::Points2f query(400, 2);
  for (int p = 0; p < 400; ++p) query.row(p) = 2.0f * sample.tracks.point(p, 0).transpose();
  const auto gt = world.ground_truth_tracks(query, states);
  for (int p = 0; p < 400; ++p) {
    if (!gt.visible(p, 0)) continue;
    EXPECT_NEAR(gt.x(p, 0), query(p, 0), 0.02) << p;
    EXPECT_NEAR(gt.y(p, 0), query(p, 1), 0.02) << p;
    for (int t = 1; t < 8; ++t) {
      EXPECT_FLOAT_EQ(sample.tracks.x(p, t), 0.5f * gt.x(p, t));
      EXPECT_FLOAT_EQ(sample.tracks.y(p, t), 0.5f * gt.y(p, t));
    }
  }
}

TEST(Dataset, GridLayoutQueriesTheEpisodesGrid) {
  const auto s = ds::make_track_sample(ds::derived_seed(7, 0, 0), ds::QueryLayout::kGrid);
  EXPECT_EQ(s.meta.value("queries", ""), "grid");
  EXPECT_GE(s.object_points, 6);
  EXPECT_LT(s.object_points, 200);
  const auto grid = t2a::default_query_grid({256, 256});
  for (int p = 0; p < 400; ++p) {
    EXPECT_FLOAT_EQ(s.tracks.x(p, 0), 0.5f * grid(p, 0)) << p;
    EXPECT_FLOAT_EQ(s.tracks.y(p, 0), 0.5f * grid(p, 1)) << p;
  }
  // As many grid points move as the object covers (for a free object or a drawer: all of them).
  const auto moved = t2a::max_displacement(s.tracks);
  int moving = 0;
  for (int p = 0; p < 400; ++p) moving += moved[p] > 1.0f;
  EXPECT_GE(moving, s.object_points / 2);
  EXPECT_LE(moving, s.object_points + 20);  // a few background points may be occluded / revealed at the border
}

TEST(Dataset, AQuarterOfThePointsMoveForFreeObjects) {
  int boxes = 0;
  for (std::uint32_t i = 0; boxes < 3 && i < 40; ++i) {
    const std::uint32_t seed = ds::derived_seed(11, 0, i);
    if (ds::random_task(seed).scene.objects[0].kind != t2a::sim::ObjectKind::kBox) continue;
    const auto s = ds::make_track_sample(seed);
    if (s.task.scene.objects[0].kind != t2a::sim::ObjectKind::kBox) continue;  // redrawn scene
    ++boxes;
    const auto moved = t2a::max_displacement(s.tracks);
    int moving = 0;
    for (int p = 0; p < 400; ++p) moving += moved[p] > 1.0f;  // > 1 px of the 128 image
    EXPECT_GE(moving, 100) << "seed " << seed;
  }
  EXPECT_EQ(boxes, 3);
}

TEST(Dataset, TheSameSeedGivesTheSameBytesAnotherSeedDiffers) {
  const std::string a = dataset_dir(), b = temp_dir("again"), c = temp_dir("other");
  ds::write_dataset(small(b, 7));
  ds::write_dataset(small(c, 8, 0));
  for (const char* name : {"tracks_0000.safetensors", "tracks_0001.safetensors", "demos_0000.safetensors"}) {
    EXPECT_EQ(bytes(a + "/" + name), bytes(b + "/" + name)) << name;
  }
  EXPECT_NE(bytes(a + "/tracks_0000.safetensors"), bytes(c + "/tracks_0000.safetensors"));
  fs::remove_all(b);
  fs::remove_all(c);
}

TEST(Dataset, HeldOutKindsInstancesAndCombinationsNeverAppear) {
  // The held-out list covers every G-level instance of the shipped tasks, and those instances are refused.
  int g_tasks = 0;
  for (const auto& e : fs::directory_iterator(T2A_TASK_DIR)) {
    const auto task = t2a::sim::load_task(e.path().string());
    if (task.level != "G") continue;
    ++g_tasks;
    const auto& o = task.scene.object(task.goal.object);
    EXPECT_TRUE(ds::near_held_out_instance(o)) << task.name;
    t2a::sim::ObjectSpec nearby = o;
    nearby.size *= 1.08;
    EXPECT_TRUE(ds::near_held_out_instance(nearby)) << task.name;
    EXPECT_FALSE(ds::allowed_in_training(task.scene)) << task.name;
  }
  EXPECT_GE(g_tasks, 2);
  for (std::uint32_t i = 0; i < 50; ++i) {
    const auto task = ds::random_task(ds::derived_seed(3, 2, i));
    ASSERT_EQ(task.scene.objects.size(), 1u);
    const auto& o = task.scene.objects[0];
    EXPECT_NE(o.kind, t2a::sim::ObjectKind::kCylinder);
    EXPECT_NE(o.kind, t2a::sim::ObjectKind::kJug);
    EXPECT_FALSE(ds::near_held_out_instance(o)) << i;
    EXPECT_TRUE(ds::allowed_in_training(task.scene)) << i;
    if (o.kind == t2a::sim::ObjectKind::kBox) {
      const double d = task.goal.translation.norm();
      EXPECT_GE(d, 0.05 - 1e-9);
      EXPECT_LE(d, 0.20 + 1e-9);
      EXPECT_LE(std::abs(task.goal.yaw), M_PI / 4 + 1e-9);
    } else if (o.kind == t2a::sim::ObjectKind::kDrawer) {
      EXPECT_GE(task.goal.joint, 0.05);
      EXPECT_LE(task.goal.joint, 0.22);
    } else {
      EXPECT_GE(task.goal.joint, 20 * M_PI / 180 - 1e-9);
      EXPECT_LE(task.goal.joint, 75 * M_PI / 180 + 1e-9);
    }
  }
  const auto manifest = t2a::io::read_json_file(dataset_dir() + "/manifest.json");
  EXPECT_EQ(manifest["held_out"]["held_out_kinds"], nlohmann::json({"cylinder", "jug"}));
  EXPECT_EQ(manifest["held_out"]["held_out_instances"].size(), ds::held_out_instances().size());
}

// --block-fraction: its own stream picks the block, so the other tasks are those of fraction 0 (the shipped models'
// datasets stay reproducible); blocks are allowed training scenes that move as boxes do, and the manifest says so.
TEST(Dataset, StepBlocksAppearOnlyWhereAskedAndLeaveTheOtherTasksAsTheyWere) {
  int blocks = 0;
  for (std::uint32_t i = 0; i < 200; ++i) {
    const std::uint32_t seed = ds::derived_seed(5, 2, i);
    const auto plain = ds::random_task(seed), some = ds::random_task(seed, 0.5), all = ds::random_task(seed, 1.0);
    EXPECT_NE(plain.scene.objects[0].kind, t2a::sim::ObjectKind::kBlock);
    ASSERT_EQ(all.scene.objects[0].kind, t2a::sim::ObjectKind::kBlock) << i;
    EXPECT_TRUE(ds::allowed_in_training(all.scene)) << i;
    const auto& o = all.scene.objects[0];
    EXPECT_GE(o.size.minCoeff(), 0.012 - 1e-12);
    EXPECT_LE(o.size.maxCoeff(), 0.045 + 1e-12);
    EXPECT_GE(all.goal.translation.norm(), 0.05 - 1e-9);
    EXPECT_LE(all.goal.translation.norm(), 0.20 + 1e-9);
    EXPECT_EQ(all.name.rfind("block_", 0), 0u) << all.name;
    if (some.scene.objects[0].kind == t2a::sim::ObjectKind::kBlock) {
      ++blocks;
      EXPECT_EQ(some.name, all.name);
    } else {
      EXPECT_EQ(some.name, plain.name);
      EXPECT_EQ(some.scene.objects[0].size, plain.scene.objects[0].size);
      EXPECT_EQ(some.scene.objects[0].color, plain.scene.objects[0].color);
    }
  }
  EXPECT_GT(blocks, 70);
  EXPECT_LT(blocks, 130);

  ds::DatasetOptions o = small(temp_dir("blocks"), 7, 0);
  o.track_samples = 2;
  o.block_fraction = 1.0;
  const auto summary = ds::write_dataset(o);
  EXPECT_EQ(summary.manifest["block_fraction"], 1.0);
  EXPECT_EQ(summary.manifest["held_out"]["trained_kinds"], nlohmann::json({"box", "drawer", "door", "block"}));
  EXPECT_EQ(summary.manifest["held_out"]["held_out_kinds"], nlohmann::json({"cylinder", "jug"}));
  EXPECT_FALSE(t2a::io::read_json_file(dataset_dir() + "/manifest.json").contains("block_fraction"));
  fs::remove_all(o.out_dir);
  o.block_fraction = 1.5;
  EXPECT_THROW(ds::write_dataset(o), t2a::InvalidArgument);
}

// --lift-fraction: its own streams pick and shape the lift, so the other tasks and every task at fraction 0 are
// those of old; a lifted box or block rises 4 to 12 cm, half of them also tilt about a horizontal axis, and no
// corner of the base box ever passes through the table on the way; drawers and doors are never lifted.
TEST(Dataset, LiftsAndTiltsAppearOnlyWhereAskedAndNeverGoThroughTheTable) {
  int lifted = 0, tilted = 0, free_objects = 0;
  for (std::uint32_t i = 0; i < 200; ++i) {
    const std::uint32_t seed = ds::derived_seed(5, 2, i);
    const auto plain = ds::random_task(seed), none = ds::random_task(seed, 0.0, 0.0);
    const auto all = ds::random_task(seed, 0.3, 1.0), with_blocks = ds::random_task(seed, 0.3);
    EXPECT_EQ(none.name, plain.name);
    EXPECT_EQ(none.goal.translation, plain.goal.translation);
    const auto& o = all.scene.objects[0];
    EXPECT_EQ(o.kind, with_blocks.scene.objects[0].kind);
    EXPECT_EQ(all.goal.translation.head<2>(), with_blocks.goal.translation.head<2>());
    EXPECT_EQ(all.goal.yaw, with_blocks.goal.yaw);
    if (!t2a::sim::is_free(o.kind)) {
      EXPECT_EQ(all.goal.translation, with_blocks.goal.translation);
      EXPECT_EQ(all.goal.tilt, 0.0);
      continue;
    }
    ++free_objects;
    const Eigen::Vector3d d = all.goal.translation;
    EXPECT_GE(d.z(), 0.04 - 1e-12);
    EXPECT_LE(d.z(), 0.12 + 1e-12);
    lifted += d.z() > 0.0;
    EXPECT_NE(all.name.find("_lift_"), std::string::npos) << all.name;
    if (all.goal.tilt != 0.0) {
      ++tilted;
      EXPECT_GE(all.goal.tilt, 20 * M_PI / 180 - 1e-12);
      EXPECT_LE(all.goal.tilt, 75 * M_PI / 180 + 1e-12);
      EXPECT_NEAR(all.goal.tilt_axis.norm(), 1.0, 1e-12);
      EXPECT_EQ(all.goal.tilt_axis.z(), 0.0);
    }
    // The base box's corners along the way, from the object's rest pose.
    t2a::robot::Pose start = t2a::robot::Pose::Identity();
    start.translation() = Eigen::Vector3d(o.position.x(), o.position.y(), o.size.z());
    start.linear() = Eigen::AngleAxisd(o.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    double lowest = 1.0;
    for (int k = 0; k <= 50; ++k) {
      const t2a::robot::Pose p = t2a::sim::pose_along_goal(start, all, k / 50.0);
      for (int c = 0; c < 8; ++c) {
        const Eigen::Vector3d corner((c & 1 ? 1 : -1) * o.size.x(), (c & 2 ? 1 : -1) * o.size.y(),
                                     (c & 4 ? 1 : -1) * o.size.z());
        lowest = std::min(lowest, (p * corner).z());
      }
    }
    EXPECT_GE(lowest, -1e-3) << all.name;
  }
  EXPECT_EQ(lifted, free_objects);
  EXPECT_GT(tilted, free_objects / 3);
  EXPECT_LT(tilted, 2 * free_objects / 3);
  EXPECT_GT(free_objects, 40);

  // A lifted box's points end higher in the image than the same box's slide.
  for (std::uint32_t i = 0;; ++i) {
    ASSERT_LT(i, 50u);
    const std::uint32_t seed = ds::derived_seed(13, 0, i);
    const auto task = ds::random_task(seed, 0.0, 1.0);
    if (task.scene.objects[0].kind != t2a::sim::ObjectKind::kBox || task.goal.tilt != 0.0) continue;
    const auto slide = ds::make_track_sample(seed, ds::QueryLayout::kGrid);
    const auto lift = ds::make_track_sample(seed, ds::QueryLayout::kGrid, 0.0, {}, 1.0);
    if (lift.seed != seed || slide.seed != seed) continue;  // a redrawn scene
    const auto moved = t2a::max_displacement(slide.tracks);
    double rise = 0.0;
    int n = 0;
    for (int p = 0; p < 400; ++p) {
      if (moved[p] < 1.0f) continue;
      rise += slide.tracks.point(p, 7).y() - lift.tracks.point(p, 7).y();
      ++n;
    }
    ASSERT_GT(n, 5);
    EXPECT_GT(rise / n, 5.0) << "pixels of the 128-px image, " << task.goal.translation.z() << " m lift";
    break;
  }
  ds::DatasetOptions o = small(temp_dir("lifts"), 7, 0);
  o.track_samples = 2;
  o.lift_fraction = 1.0;
  EXPECT_EQ(ds::write_dataset(o).manifest["lift_fraction"], 1.0);
  fs::remove_all(o.out_dir);
  o.lift_fraction = -0.5;
  EXPECT_THROW(ds::write_dataset(o), t2a::InvalidArgument);
}

// A block's track sample: its points move with it, the step's points as well (they lie above the base's top).
TEST(Dataset, ABlocksPointsMoveWithIt) {
  const auto s = ds::make_track_sample(ds::derived_seed(12, 0, 0), ds::QueryLayout::kObjectQuarter, 1.0);
  ASSERT_EQ(s.task.scene.objects[0].kind, t2a::sim::ObjectKind::kBlock);
  EXPECT_EQ(s.meta["kind"], "block");
  const auto moved = t2a::max_displacement(s.tracks);
  int moving = 0;
  for (int p = 0; p < 400; ++p) moving += moved[p] > 1.0f;
  EXPECT_GE(moving, 100);
  EXPECT_LE(moving, s.object_points + 20);
}

// The training scenes are scenes a user could write, but for a few boxes at the edge of the view: with the camera
// jittered by up to 2 cm, 52 of these 2000 tasks put a box's centre (or its goal's) just outside the image, which a
// task file may not. The generator is left as it is, so that the shipped models' datasets stay reproducible.
TEST(Dataset, RandomTasksPassTheTaskFileValidationButForAFewAtTheEdgeOfTheView) {
  int outside_view = 0;
  for (std::uint32_t i = 0; i < 2000; ++i) {
    const auto task = ds::random_task(ds::derived_seed(7, 2, i));
    try {
      t2a::sim::validate_task(task, "random task " + std::to_string(i));
    } catch (const t2a::FormatError& e) {
      EXPECT_NE(std::string(e.what()).find("outside the camera's view"), std::string::npos) << e.what();
      ++outside_view;
    }
  }
  EXPECT_LE(outside_view, 60);
}

TEST(Dataset, ThePlanComposedWithTheResidualIsTheDemonstratorsAction) {
  const auto d = SafeTensors::open(dataset_dir() + "/demos_0000.safetensors");
  const auto plan = d.to_double("plan"), action = d.to_double("action"), residual = d.to_double("residual");
  double largest_residual = 0.0;
  for (size_t i = 0; i < 2 * 10; ++i) {
    t2a::policy::PlanStep planned;
    Eigen::Matrix<double, 6, 1> r6;
    for (int k = 0; k < 6; ++k) r6[k] = plan[i * 10 + 3 + k];
    planned.ee_in_base.linear() = t2a::policy::rotation_from_6d(r6);
    planned.ee_in_base.translation() = Eigen::Vector3d(plan[i * 10], plan[i * 10 + 1], plan[i * 10 + 2]);
    planned.gripper_opening = plan[i * 10 + 9];
    t2a::policy::ActionDelta delta;
    delta.translation = Eigen::Vector3d(residual[i * 7], residual[i * 7 + 1], residual[i * 7 + 2]);
    delta.rotation = Eigen::Vector3d(residual[i * 7 + 3], residual[i * 7 + 4], residual[i * 7 + 5]);
    delta.gripper = residual[i * 7 + 6];
    largest_residual = std::max(largest_residual, delta.translation.norm());
    const auto composed = t2a::policy::compose(planned, delta);
    const Eigen::Vector3d t(action[i * 7], action[i * 7 + 1], action[i * 7 + 2]);
    const Eigen::Vector3d w(action[i * 7 + 3], action[i * 7 + 4], action[i * 7 + 5]);
    EXPECT_LT((composed.ee_in_base.translation() - t).cwiseAbs().maxCoeff(), 1e-6) << i;
    // Rotations compared as matrices: near pi (the gripper points down) a rotation vector's sign is arbitrary.
    EXPECT_LT((composed.ee_in_base.linear() - t2a::geometry::so3_exp(w)).cwiseAbs().maxCoeff(), 1e-6) << i;
    EXPECT_NEAR(composed.gripper_opening, action[i * 7 + 6], 1e-6) << i;
  }
  EXPECT_GT(largest_residual, 1e-3);  // ā (from degraded tracks) is not the demonstrator's plan
}

TEST(Dataset, DegradedTracksScaleTheMotionAndKeepTheQueries) {
  t2a::Tracks exact(2, 3, {256, 256});
  for (int t = 0; t < 3; ++t) {
    exact.set_point(0, t, Eigen::Vector2f(10.0f + 4.0f * t, 20.0f));
    exact.set_point(1, t, Eigen::Vector2f(50.0f, 60.0f - 2.0f * t));
  }
  std::mt19937 rng(3);
  const auto half = ds::detail::degraded_tracks(exact, 0.5, 0.0, rng);
  EXPECT_FLOAT_EQ(half.x(0, 0), 10.0f);
  EXPECT_FLOAT_EQ(half.x(0, 2), 14.0f);
  EXPECT_FLOAT_EQ(half.y(1, 2), 58.0f);
  const auto noisy = ds::detail::degraded_tracks(exact, 1.0, 2.0, rng);
  EXPECT_FLOAT_EQ(noisy.x(1, 0), 50.0f);  // the queries stay exact
  EXPECT_FLOAT_EQ(noisy.y(1, 0), 60.0f);
  EXPECT_NE(noisy.x(1, 2), 50.0f);
}

TEST(Dataset, WithoutDegradationTheOraclePlanDemonstratorsLabelIsThePlan) {
  ds::DemoOptions o;
  o.steps = 12;
  o.track_scale_min = o.track_scale_max = 1.0;
  o.track_noise = 0.0;
  const auto ep = ds::make_demo_episode(11, o);
  ASSERT_EQ(ep.label.size(), 12u);
  EXPECT_EQ(ep.track_scale, 1.0);
  for (size_t t = 0; t < ep.label.size(); ++t) {  // noise and kicks move the robot, never the label
    EXPECT_TRUE(ep.label[t].ee_in_base.isApprox(ep.plan[t].ee_in_base, 1e-12)) << t;
    EXPECT_EQ(ep.label[t].gripper_opening, ep.plan[t].gripper_opening) << t;
  }
  EXPECT_GT(ep.perturbed_steps, 0);

  o.track_scale_min = 0.3;
  o.track_scale_max = 0.5;
  o.exact_fraction = 0.0;
  const auto short_motion = ds::make_demo_episode(11, o);  // same scene, ā from tracks of a shorter motion
  EXPECT_GE(short_motion.track_scale, 0.3);
  EXPECT_LE(short_motion.track_scale, 0.5);
  for (size_t t = 0; t < ep.label.size(); ++t) {
    EXPECT_TRUE(short_motion.label[t].ee_in_base.isApprox(ep.label[t].ee_in_base, 1e-12)) << t;
  }
}

TEST(Dataset, BadDegradationSettingsAreRefusedByName) {
  ds::DemoOptions o;
  o.track_scale_min = o.track_scale_max + 0.1;  // above the maximum
  EXPECT_THROW(
      {
        try {
          ds::make_demo_episode(1, o);
        } catch (const t2a::InvalidArgument& e) {
          EXPECT_NE(std::string(e.what()).find("track_scale_min"), std::string::npos) << e.what();
          throw;
        }
      },
      t2a::InvalidArgument);
  o = ds::DemoOptions();
  o.track_noise = -1.0;
  EXPECT_THROW(ds::make_demo_episode(1, o), t2a::InvalidArgument);
  o = ds::DemoOptions();
  o.exact_fraction = 1.5;
  try {
    ds::make_demo_episode(1, o);
    ADD_FAILURE() << "exact_fraction 1.5 was accepted";
  } catch (const t2a::InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("exact_fraction"), std::string::npos) << e.what();
  }
}

TEST(Dataset, TheExactFractionGivesPlansFromUnscaledTracks) {
  ds::DemoOptions o;
  o.steps = 4;
  o.track_scale_min = 0.3;
  o.track_scale_max = 0.5;
  o.exact_fraction = 1.0;  // every episode: the exact motion (with the noise)
  const auto exact = ds::make_demo_episode(11, o);
  EXPECT_EQ(exact.track_scale, 1.0);
  EXPECT_EQ(exact.meta["track_scale"], 1.0);
  o.exact_fraction = 0.0;  // never: a factor from the range
  const auto scaled = ds::make_demo_episode(11, o);
  EXPECT_GE(scaled.track_scale, 0.3);
  EXPECT_LE(scaled.track_scale, 0.5);
}

// Plans from a track model's predictions: the predictor sees the start and goal renders and the 20x20 grid, its
// tracks become the policy's plan and the stored tracks; when they give no plan the episode falls back to a
// degradation. Here the "track model" is the exact motion scaled by 0.6 (as the small models fall short), computed
// from the same scene; a second one predicts no motion at all.
TEST(Dataset, PlansFromPredictedTracksAreThePolicysPlanAndFallBackWhenNoPlan) {
  ds::DemoOptions o;
  o.steps = 4;
  o.predicted_fraction = 1.0;
  int calls = 0;
  std::uint32_t seen_seed = 0;
  t2a::Tracks given;
  o.predict_tracks = [&](const t2a::io::Image& start, const t2a::io::Image& goal, const t2a::Points2f& queries,
                         std::uint32_t seed) {
    ++calls;
    seen_seed = seed;
    EXPECT_EQ(start.width, 256);
    EXPECT_EQ(goal.width, 256);
    EXPECT_EQ(queries.rows(), 400);
    EXPECT_NE(start.pixels, goal.pixels);
    // Exact motion from a world in the episode's start state, scaled by 0.6 about each query.
    const auto task = ds::random_task(seed);
    t2a::sim::SimWorld world(task.scene);
    world.step(50);
    const auto states = t2a::sim::interpolated_states(world, task, ds::kHorizon);
    t2a::Tracks t = world.ground_truth_tracks(queries, states);
    for (int p = 0; p < t.num_points(); ++p)
      for (int h = 1; h < t.horizon(); ++h) {
        t.x(p, h) = t.x(p, 0) + 0.6f * (t.x(p, h) - t.x(p, 0));
        t.y(p, h) = t.y(p, 0) + 0.6f * (t.y(p, h) - t.y(p, 0));
      }
    given = t;
    return t;
  };
  const auto ep = ds::make_demo_episode(13, o);
  EXPECT_EQ(calls, 1);
  EXPECT_EQ(seen_seed, ep.seed);
  EXPECT_EQ(ep.plan_source, "predicted");
  EXPECT_EQ(ep.meta["plan_source"], "predicted");
  const t2a::Tracks stored = ds::detail::to_model_pixels(given);
  ASSERT_EQ(ep.tracks.data().size(), stored.data().size());
  for (std::size_t i = 0; i < stored.data().size(); ++i) EXPECT_FLOAT_EQ(ep.tracks.data()[i], stored.data()[i]);

  // No motion: no rigid group, no plan; the episode falls back to a degradation of the exact tracks.
  o.predict_tracks = [](const t2a::io::Image&, const t2a::io::Image&, const t2a::Points2f& queries, std::uint32_t) {
    t2a::Tracks t(static_cast<int>(queries.rows()), ds::kHorizon, {256, 256});
    for (int p = 0; p < t.num_points(); ++p)
      for (int h = 0; h < t.horizon(); ++h) t.set_point(p, h, queries.row(p).transpose());
    return t;
  };
  const auto fallback = ds::make_demo_episode(13, o);
  EXPECT_NE(fallback.plan_source, "predicted");
  EXPECT_GT(fallback.track_scale, 0.0);

  // predicted_fraction without a model, or outside [0, 1], is refused by name.
  o.predict_tracks = nullptr;
  EXPECT_THROW(ds::make_demo_episode(13, o), t2a::InvalidArgument);
  o.predicted_fraction = 1.5;
  EXPECT_THROW(ds::make_demo_episode(13, o), t2a::InvalidArgument);
}

// planar_motion (t2a-make-dataset --planar-motion): every motion is a turn about the vertical plus a horizontal
// shift, so once the object is held the label keeps the end effector at the grasp height.
TEST(Dataset, PlanarMotionKeepsTheLabelAtTheGraspHeightWhileMoving) {
  ds::DemoOptions o;
  o.exact_fraction = 1.0;
  o.planar_motion = true;
  const auto ep = ds::make_demo_episode(11, o);
  int moving = 0;
  double height = 0.0;
  for (const auto& step : ep.label) {
    if (step.phase != t2a::policy::PlanPhase::kMove) continue;
    if (moving++ == 0) height = step.ee_in_base.translation().z();
    EXPECT_NEAR(step.ee_in_base.translation().z(), height, 1e-9);
  }
  EXPECT_GT(moving, 5);
}

// refine_endpoints (--refine endpoints): the predicted tracks' ends are refined against the goal render before
// the plan is made, as in the main job. The "track model" is the exact motion scaled by 0.6 (a box, whose faces
// match well); the stored tracks are its refinement by predict::refine_endpoints, nearer the true ends.
// The refinements the CLI offers: --refine endpoints (the defaults), --refine groups (with_groups()) and
// --refine changes (with_changes()).
TEST(Dataset, PredictedTracksAreRefinedAgainstTheGoalRender) {
  for (const auto& refinement :
       {t2a::predict::EndpointRefinementOptions{}, t2a::predict::EndpointRefinementOptions::with_groups(),
        t2a::predict::EndpointRefinementOptions::with_changes()}) {
    SCOPED_TRACE(refinement.still_max_difference > 0.0 ? "with changes"
                 : refinement.propagate_groups         ? "with groups"
                                                       : "defaults");
    ds::DemoOptions o;
    o.steps = 4;
    o.predicted_fraction = 1.0;
    o.refine_endpoints = refinement;
    t2a::Tracks exact, given, expected;
    t2a::predict::EndpointRefinementReport report;
    o.predict_tracks = [&](const t2a::io::Image& start, const t2a::io::Image& goal, const t2a::Points2f& queries,
                           std::uint32_t seed) {
      const auto task = ds::random_task(seed);
      t2a::sim::SimWorld world(task.scene);
      world.step(50);
      exact = world.ground_truth_tracks(queries, t2a::sim::interpolated_states(world, task, ds::kHorizon));
      given = exact;
      for (int p = 0; p < given.num_points(); ++p)
        for (int h = 1; h < given.horizon(); ++h) {
          given.x(p, h) = exact.x(p, 0) + 0.6f * (exact.x(p, h) - exact.x(p, 0));
          given.y(p, h) = exact.y(p, 0) + 0.6f * (exact.y(p, h) - exact.y(p, 0));
        }
      expected = given;
      report = t2a::predict::refine_endpoints(start, goal, expected, *o.refine_endpoints);
      return given;
    };
    const auto ep = ds::make_demo_episode(12, o);
    ASSERT_EQ(ep.plan_source, "predicted");
    EXPECT_GE(report.refined, 5) << report.considered << " considered";
    const t2a::Tracks stored = ds::detail::to_model_pixels(expected);
    ASSERT_EQ(ep.tracks.data().size(), stored.data().size());
    for (std::size_t i = 0; i < stored.data().size(); ++i) ASSERT_FLOAT_EQ(ep.tracks.data()[i], stored.data()[i]) << i;
    // The refined ends are nearer the true ones than the prediction's.
    const int last = exact.horizon() - 1;
    double before = 0.0, after = 0.0;
    for (int p = 0; p < exact.num_points(); ++p) {
      before += (given.point(p, last) - exact.point(p, last)).norm();
      after += (expected.point(p, last) - exact.point(p, last)).norm();
    }
    EXPECT_LT(after, 0.5 * before);
  }
}

TEST(Dataset, TheExpertDemonstratorLabelsFromTheExactPlan) {
  ds::DemoOptions o;
  o.steps = 8;
  o.demonstrator = ds::Demonstrator::kExpert;
  const auto ep = ds::make_demo_episode(11, o);
  EXPECT_EQ(ep.track_scale, 1.0);
  EXPECT_EQ(ep.meta["demonstrator"], "expert");
  EXPECT_EQ(ds::demonstrator_from_string("oracle-plan"), ds::Demonstrator::kOraclePlan);
  EXPECT_THROW(ds::demonstrator_from_string("human"), t2a::InvalidArgument);
}
