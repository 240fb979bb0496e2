// Scene and sensor variation (examples/sim/t2a_sim/variation.hpp): parsing and refusals by name, seeded and
// independent streams, each factor doing what it says to the scene or the images, and an episode under all of them.
#include <t2a_sim/dataset.hpp>
#include <t2a_sim/episode.hpp>
#include <t2a_sim/variation.hpp>

#include <track2act/io/json_file.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <string>

namespace {

namespace sim = t2a::sim;
using sim::Factor;
using sim::Variation;

sim::TaskSpec task(const std::string& name) { return sim::load_task(std::string(T2A_TASK_DIR) + "/" + name); }

Variation only(Factor f, double level) {
  Variation v;
  v[f] = level;
  return v;
}

double rms_difference(const t2a::Image& a, const t2a::Image& b) {
  double sum = 0.0;
  for (size_t i = 0; i < a.pixels.size(); ++i) sum += std::pow(double(a.pixels[i]) - double(b.pixels[i]), 2);
  return std::sqrt(sum / static_cast<double>(a.pixels.size()));
}

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const t2a::Error& e) {
    return e.what();
  }
  return "(no error)";
}

// ---- Parsing -------------------------------------------------------------------------------------------------

TEST(Variation, ParsesFactorsLevelsAndThePreset) {
  const Variation v = sim::parse_variation("light,noise=3,jpeg=80");
  EXPECT_EQ(v[Factor::kLight], 1.0);  // alone: its realistic level
  EXPECT_EQ(v[Factor::kNoise], 3.0);
  EXPECT_EQ(v[Factor::kJpeg], 80.0);
  EXPECT_EQ(v[Factor::kDepth], 0.0);
  EXPECT_EQ(sim::to_string(v), "light=1,noise=3,jpeg=80");
  const Variation all = sim::parse_variation("realistic,noise=4");
  for (const auto& f : sim::factor_table()) {
    EXPECT_EQ(all[f.factor], f.factor == Factor::kNoise ? 4.0 : f.realistic) << f.name;
  }
  EXPECT_FALSE(sim::parse_variation("none").any());
  EXPECT_EQ(sim::to_string(Variation{}), "none");
}

TEST(Variation, RefusesBadFactorsAndLevelsByName) {
  EXPECT_NE(message_of([] { sim::parse_variation("glare"); }).find("unknown factor 'glare'"), std::string::npos);
  EXPECT_NE(message_of([] { sim::parse_variation("noise=40"); }).find("noise = 40 outside 0..20"), std::string::npos);
  EXPECT_NE(message_of([] { sim::parse_variation("noise=-1"); }).find("noise"), std::string::npos);
  EXPECT_NE(message_of([] { sim::parse_variation("noise=abc"); }).find("noise needs a number"), std::string::npos);
  EXPECT_NE(message_of([] { sim::parse_variation("camera-motion=6"); }).find("camera-motion = 6 outside 0..5"),
            std::string::npos);
  EXPECT_NE(message_of([] { sim::parse_variation("distractors=1.5"); }).find("whole number"), std::string::npos);
  EXPECT_NE(message_of([] { sim::parse_variation("jpeg=5"); }).find("0 or 10..100"), std::string::npos);
  EXPECT_NE(message_of([] { sim::parse_variation(""); }).find("empty"), std::string::npos);
  EXPECT_NE(message_of([] { sim::parse_variation("noise=nan"); }).find("noise needs a number"), std::string::npos);
}

TEST(Variation, TaskFilesCarryAVariationAndBadOnesNameTheField) {
  nlohmann::json j = t2a::io::read_json_file(std::string(T2A_TASK_DIR) + "/box_push.json");
  j["variation"] = {{"noise", 3}, {"distractors", 2}};
  const sim::TaskSpec t = sim::task_from_json(j, "t.json");
  EXPECT_EQ(t.variation[Factor::kNoise], 3.0);
  EXPECT_EQ(t.variation[Factor::kDistractors], 2.0);
  // The command line's factors replace the file's, the others stay.
  const Variation merged = t.variation.overridden_by(only(Factor::kNoise, 1.0));
  EXPECT_EQ(merged[Factor::kNoise], 1.0);
  EXPECT_EQ(merged[Factor::kDistractors], 2.0);

  j["variation"] = {{"glare", 1}};
  EXPECT_THROW(sim::task_from_json(j, "t.json"), t2a::FormatError);
  EXPECT_NE(message_of([&] { sim::task_from_json(j, "t.json"); }).find("variation.glare"), std::string::npos);
  j["variation"] = {{"noise", 99}};
  EXPECT_NE(message_of([&] { sim::task_from_json(j, "t.json"); }).find("noise = 99"), std::string::npos);
  j["variation"] = {{"noise", "loud"}};
  EXPECT_THROW(sim::task_from_json(j, "t.json"), t2a::FormatError);
  j["variation"] = 3;
  EXPECT_THROW(sim::task_from_json(j, "t.json"), t2a::FormatError);
}

// ---- Scene factors -------------------------------------------------------------------------------------------

TEST(Variation, OffLeavesTheSceneAsWrittenAndEachFactorIsSeeded) {
  const sim::TaskSpec t = task("box_move_turn.json");
  EXPECT_EQ(sim::to_mjcf(sim::varied_task(t, Variation{}, 7).scene), sim::to_mjcf(t.scene));
  const Variation v = sim::parse_variation("light,background,textures,distractors,lookalikes,camera");
  const std::string a = sim::to_mjcf(sim::varied_task(t, v, 7).scene);
  EXPECT_EQ(a, sim::to_mjcf(sim::varied_task(t, v, 7).scene));  // repeatable
  EXPECT_NE(a, sim::to_mjcf(sim::varied_task(t, v, 8).scene));  // another seed, another scene
  EXPECT_NE(a, sim::to_mjcf(t.scene));
}

TEST(Variation, AFactorsDrawsDoNotDependOnTheOtherFactors) {
  const sim::TaskSpec t = task("drawer_open.json");
  const auto lit = sim::varied_task(t, only(Factor::kLight, 1.0), 3);
  const auto both = sim::varied_task(t, sim::parse_variation("light,background,distractors"), 3);
  EXPECT_EQ(lit.scene.lights.main_dir, both.scene.lights.main_dir);
  EXPECT_EQ(lit.scene.lights.main_diffuse, both.scene.lights.main_diffuse);
  EXPECT_NE(lit.scene.lights.main_dir, t.scene.lights.main_dir);
  EXPECT_EQ(lit.scene.table_color, t.scene.table_color);
  EXPECT_NE(both.scene.table_color, t.scene.table_color);
}

TEST(Variation, DistractorsStandClearOfTheTaskAndInView) {
  for (const char* name : {"box_move_turn.json", "drawer_open.json", "door_open.json", "jug_slide.json"}) {
    const sim::TaskSpec t = task(name);
    for (unsigned seed = 0; seed < 5; ++seed) {
      const auto v = sim::varied_task(t, sim::parse_variation("distractors=4,lookalikes=2"), seed);
      EXPECT_NO_THROW(sim::validate_task(v, name));
      EXPECT_GE(v.scene.objects.size(), t.scene.objects.size() + 3) << name << " seed " << seed;
      EXPECT_LE(v.scene.objects.size(), t.scene.objects.size() + 6);
      const auto zones = sim::detail::keep_out_zones(t);
      for (size_t i = t.scene.objects.size(); i < v.scene.objects.size(); ++i) {
        const sim::ObjectSpec& d = v.scene.objects[i];
        EXPECT_FALSE(sim::is_articulated(d.kind));
        EXPECT_TRUE(sim::camera_sees(v.scene.camera, sim::object_centre(d))) << d.name;
        EXPECT_TRUE(sim::detail::clear_of(zones, d.position, sim::detail::footprint_radius(d), 0.039)) << d.name;
      }
    }
  }
  // Look-alikes copy the goal object.
  const sim::TaskSpec t = task("box_move_turn.json");
  const auto v = sim::varied_task(t, only(Factor::kLookalikes, 1), 1);
  ASSERT_EQ(v.scene.objects.size(), t.scene.objects.size() + 1);
  const auto& goal = t.scene.object(t.goal.object);
  EXPECT_EQ(v.scene.objects.back().kind, goal.kind);
  EXPECT_EQ(v.scene.objects.back().size, goal.size);
  EXPECT_EQ(v.scene.objects.back().color, goal.color);
}

TEST(Variation, TheSceneCameraMovesWithinItsLevelAndKeepsTheTaskInView) {
  const sim::TaskSpec t = task("box_push.json");
  for (unsigned seed = 0; seed < 10; ++seed) {
    const auto v = sim::varied_task(t, only(Factor::kCamera, 3.0), seed);
    EXPECT_LE((v.scene.camera.position - t.scene.camera.position).norm(), 0.03 + 1e-12);
    EXPECT_LE((v.scene.camera.target - t.scene.camera.target).norm(), 0.03 + 1e-12);
    EXPECT_NO_THROW(sim::validate_task(v, "varied"));
  }
}

TEST(Variation, TexturesAndBackgroundsRenderOtherwiseThanTheChecker) {
  const sim::TaskSpec t = task("box_push.json");
  sim::SimWorld clean(t.scene);
  const auto base = clean.render().rgb;
  for (Factor f : {Factor::kTextures, Factor::kBackground, Factor::kLight}) {
    sim::SimWorld varied(sim::varied_task(t, only(f, 1.0), 2).scene);
    EXPECT_GT(rms_difference(varied.render().rgb, base), 2.0) << sim::factor_info(f).name;
  }
}

// ---- Between the start and the goal image, and the sensor ---------------------------------------------------

TEST(Variation, TheGoalCameraMovesByHalfToAllOfItsLevelAndIsPutBack) {
  for (unsigned seed = 0; seed < 20; ++seed) {
    const auto m = sim::goal_camera_motion(only(Factor::kCameraMotion, 2.0), seed);
    EXPECT_GE(m.shift.norm(), 0.01 - 1e-12);
    EXPECT_LE(m.shift.norm(), 0.02 + 1e-12);
    const double degrees = Eigen::AngleAxisd(m.turn).angle() * 180.0 / M_PI;
    EXPECT_GE(degrees, 1.0 - 1e-9);
    EXPECT_LE(degrees, 2.0 + 1e-9);
  }
  EXPECT_FALSE(sim::goal_camera_motion(Variation{}, 0).moved());
  sim::SimWorld world(task("box_push.json").scene);
  const auto before = world.render().rgb;
  const auto pose = world.camera_to_base();
  const auto m = sim::goal_camera_motion(only(Factor::kCameraMotion, 2.0), 4);
  EXPECT_GT(rms_difference(world.render_moved(m.shift, m.turn).rgb, before), 3.0);
  EXPECT_TRUE(world.camera_to_base().isApprox(pose, 1e-12));
  EXPECT_EQ(rms_difference(world.render().rgb, before), 0.0);
}

TEST(Variation, ExposureScalesTheGoalImageWithinItsLevel) {
  t2a::Image flat(32, 32, 3, 100);
  for (unsigned seed = 0; seed < 20; ++seed) {
    t2a::Image im = flat;
    sim::apply_exposure(im, only(Factor::kExposure, 0.2), seed);
    for (int c = 0; c < 3; ++c) {
      const double ratio = im.at(5, 5, c) / 100.0;
      EXPECT_GE(ratio, 0.8 * 0.9 - 0.01);
      EXPECT_LE(ratio, 1.2 * 1.1 + 0.01);
      EXPECT_GT(std::abs(ratio - 1.0), 0.0) << "seed " << seed;
    }
  }
}

TEST(Variation, ReadNoiseHasItsSigmaAndJpegItsQuality) {
  t2a::Image flat(64, 64, 3, 128);
  sim::VariationRng r(1, Factor::kNoise);
  t2a::Image noisy = flat;
  sim::apply_read_noise(noisy, 3.0, r);
  EXPECT_NEAR(rms_difference(noisy, flat), 3.0, 0.15);
  // JPEG: quality 0 is off; at 85 a rendered scene comes back close but not equal, at 20 farther.
  const auto scene = sim::SimWorld(task("box_push.json").scene).render().rgb;
  t2a::Image off = scene;
  sim::apply_jpeg(off, 0);
  EXPECT_EQ(rms_difference(off, scene), 0.0);
  t2a::Image q85 = scene, q20 = scene;
  sim::apply_jpeg(q85, 85);
  sim::apply_jpeg(q20, 20);
  EXPECT_GT(rms_difference(q85, scene), 0.3);
  EXPECT_LT(rms_difference(q85, scene), 8.0);
  EXPECT_GT(rms_difference(q20, scene), rms_difference(q85, scene));
}

TEST(Variation, TheDepthSensorsNoiseGrowsWithTheSquareOfRange) {
  const sim::DepthSensorModel model;
  const t2a::Image bright(128, 128, 3, 200);
  for (double z : {0.6, 1.0}) {
    t2a::BasicImage<float> depth(128, 128, 1, static_cast<float>(z));
    sim::VariationRng r(5, Factor::kDepth);
    sim::apply_depth_sensor(depth, bright, 1.0, r);
    double sum = 0.0;
    int n = 0, holes = 0;
    for (float d : depth.pixels) {
      if (d == 0.0f) {
        ++holes;
        continue;
      }
      sum += (d - z) * (d - z);
      ++n;
    }
    const double expected = z * z * model.disparity_rms_px / (model.focal_px * model.baseline_m);
    EXPECT_NEAR(std::sqrt(sum / n), expected, 0.1 * expected) << "z " << z << " rms " << std::sqrt(sum / n);
    EXPECT_LT(holes, 0.01 * 128 * 128);  // dropout alone on a flat bright wall
  }
  // Below the minimum range, at depth edges and on dark surfaces, readings go missing; level 0 is off.
  t2a::BasicImage<float> depth(64, 64, 1, 0.6f);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 8; ++x) depth.at(x, y) = 0.2f;  // too near
  for (int y = 0; y < 64; ++y) depth.at(40, y) = 0.5f;  // an edge on both sides of column 40
  t2a::Image rgb(64, 64, 3, 200);
  for (int y = 48; y < 64; ++y)
    for (int x = 12; x < 36; ++x)
      for (int c = 0; c < 3; ++c) rgb.at(x, y, c) = 5;  // black
  const auto clean = depth;
  sim::VariationRng r(9, Factor::kDepth);
  sim::apply_depth_sensor(depth, rgb, 1.0, r);
  const auto holes_in = [&](int x0, int x1, int y0, int y1) {
    int n = 0;
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) n += depth.at(x, y) == 0.0f;
    return static_cast<double>(n) / ((x1 - x0) * (y1 - y0));
  };
  EXPECT_EQ(holes_in(0, 7, 0, 64), 1.0);
  EXPECT_GT(holes_in(39, 42, 0, 64), 0.4);
  EXPECT_GT(holes_in(12, 36, 48, 64), 0.6);
  EXPECT_LT(holes_in(12, 36, 10, 40), 0.02);
  auto untouched = clean;
  sim::apply_depth_sensor(untouched, rgb, 0.0, r);
  EXPECT_EQ(untouched.pixels, clean.pixels);
}

TEST(Variation, TheRobotsCapturesGoThroughTheSensor) {
  const sim::TaskSpec t = task("box_push.json");
  sim::SimWorld world(t.scene);
  sim::SimRobot robot(world);
  const auto clean = robot.capture();
  sim::CameraSensor sensor(sim::parse_variation("noise=3,depth"), 1);
  robot.set_sensor([&](sim::RgbdFrame& f) {
    sensor.depth(f.depth, f.rgb);
    sensor.colour(f.rgb);
  });
  const auto first = robot.capture(), second = robot.capture();
  EXPECT_NEAR(rms_difference(first.rgb, clean.rgb), 3.0, 0.5);
  EXPECT_GT(rms_difference(first.rgb, second.rgb), 3.0);  // fresh noise every capture
  EXPECT_NE(first.depth.pixels, clean.depth.pixels);
}

// ---- Episodes ------------------------------------------------------------------------------------------------

TEST(Variation, AnEpisodeRunsUnderEveryFactorAndIsRepeatable) {
  sim::EpisodeConfig c;
  c.plan_source = sim::PlanSource::kOracleTracks;
  c.pipeline.planner.motion = t2a::policy::MotionModel::kPlanar;
  c.pipeline.executor.max_steps = 3;
  c.seed = 2;
  c.position_jitter = 0.02;
  c.variation = Variation::realistic();
  const sim::TaskSpec t = task("box_push.json");
  const auto a = sim::run_episode(t, c);
  const auto b = sim::run_episode(t, c);
  EXPECT_EQ(a.goal_rgb.pixels, b.goal_rgb.pixels);
  EXPECT_EQ(a.start_rgb.pixels, b.start_rgb.pixels);
  c.variation = Variation{};
  const auto clean = sim::run_episode(t, c);
  EXPECT_GT(rms_difference(a.goal_rgb, clean.goal_rgb), 5.0);
  EXPECT_EQ(a.run.steps.size(), b.run.steps.size());
}

TEST(Variation, TrackSamplesVaryAndKeepTheirLabelsWithoutIt) {
  const auto clean = sim::dataset::make_track_sample(11, sim::dataset::QueryLayout::kGrid);
  const auto again = sim::dataset::make_track_sample(11, sim::dataset::QueryLayout::kGrid, 0.0, Variation{});
  EXPECT_EQ(clean.initial.pixels, again.initial.pixels);  // no variation: the samples of old
  EXPECT_EQ(clean.goal.pixels, again.goal.pixels);
  const auto varied = sim::dataset::make_track_sample(11, sim::dataset::QueryLayout::kGrid, 0.0,
                                                      sim::parse_variation("noise,exposure"));
  EXPECT_GT(rms_difference(varied.goal, clean.goal), 1.0);
  EXPECT_EQ(varied.tracks.num_points(), clean.tracks.num_points());
  // Sensor factors leave the scene, and so the labels, as they were.
  for (int p = 0; p < clean.tracks.num_points(); ++p)
    EXPECT_EQ(varied.tracks.point(p, clean.tracks.horizon() - 1), clean.tracks.point(p, clean.tracks.horizon() - 1));
}

}  // namespace
