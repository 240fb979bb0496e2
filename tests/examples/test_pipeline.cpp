// The full pipeline on the simulated robot (examples/sim/t2a_sim/episode.hpp):
//  - the scripted expert, which knows the true object state, solves every shipped task through the executor and
//    SafeRobot (this checks the simulator and the executor, not the learned parts);
//  - the geometry half of the pipeline, from the simulator's exact tracks (oracle) to the open-loop plan, solves
//    a free-object and an articulated task, and every task that leaves the table (lift, place, pour, lid) with the
//    full SE(3) motion that the planner chooses itself;
//  - change-focused queries put more tracks on the object and the geometry still solves the task from them;
//  - the shipped track model opens the drawer of the main job's episode;
//  - an untrained residual policy (zero output layer) reproduces the open-loop episode exactly;
//  - the track-model scoring of t2a-eval --delta (track_eval.hpp): exact tracks score 1, the baselines less.
#include <t2a_sim/episode.hpp>
#include <t2a_sim/track_eval.hpp>

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "../policy/policy_test_util.hpp"

namespace fs = std::filesystem;

namespace {

std::vector<std::string> task_files() {
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(T2A_TASK_DIR))
    if (e.path().extension() == ".json") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  return files;
}

TEST(Pipeline, TheScriptedExpertSolvesEveryShippedTask) {
  for (const auto& file : task_files()) {
    const auto task = t2a::sim::load_task(file);
    t2a::sim::EpisodeConfig c;
    c.plan_source = t2a::sim::PlanSource::kExpert;
    const auto out = t2a::sim::run_episode(task, c);
    EXPECT_TRUE(out.run.ok()) << task.name << ": " << out.run.message;
    EXPECT_TRUE(out.success.success) << task.name << ": joint error " << out.success.joint_error << ", position error "
                                     << out.success.position_error << ", rotation error " << out.success.rotation_error;
    // The plan fits the episode: the last steps hold still at the goal.
    EXPECT_LT(out.run.plan.size(), static_cast<size_t>(c.pipeline.executor.max_steps)) << task.name;
  }
}

TEST(Pipeline, OracleTracksThroughGeometryAndPlanSolveTasks) {
  for (const char* name : {"box_push", "drawer_open"}) {
    const auto task = t2a::sim::load_task(std::string(T2A_TASK_DIR) + "/" + name + ".json");
    t2a::sim::EpisodeConfig c;
    c.plan_source = t2a::sim::PlanSource::kOracleTracks;
    const auto out = t2a::sim::run_episode(task, c);
    EXPECT_TRUE(out.run.ok()) << name << ": " << out.run.message;
    EXPECT_TRUE(out.success.success) << name << ": joint error " << out.success.joint_error << ", position error "
                                     << out.success.position_error << ", rotation error " << out.success.rotation_error;
  }
}

// The tasks that leave the table (examples/sim/tasks_3d: a lift, two places on a stand, a pour, a lid): the expert
// solves each, and so do exact tracks through the planner's own choice of motion, which must be the full SE(3) motion;
// the planar refit, which keeps the object on the table, must fail the lift.
TEST(Pipeline, EveryTaskThatLeavesTheTableIsSolvedFromExactTracksWithTheFullMotion) {
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(T2A_TASK_3D_DIR))
    if (e.path().extension() == ".json") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  ASSERT_GE(files.size(), 4u);
  for (const auto& file : files) {
    const auto task = t2a::sim::load_task(file);
    SCOPED_TRACE(task.name);
    t2a::sim::EpisodeConfig expert;
    expert.plan_source = t2a::sim::PlanSource::kExpert;
    const auto by_expert = t2a::sim::run_episode(task, expert);
    EXPECT_TRUE(by_expert.success.success)
        << by_expert.success.position_error << " m, " << by_expert.success.rotation_error << " rad";
    t2a::sim::EpisodeConfig oracle;
    oracle.plan_source = t2a::sim::PlanSource::kOracleTracks;
    oracle.pipeline.planner.motion = t2a::policy::MotionModel::kAuto;
    const auto out = t2a::sim::run_episode(task, oracle);
    EXPECT_TRUE(out.run.ok()) << out.run.message;
    EXPECT_EQ(out.motion_model, t2a::policy::MotionModel::kFull) << out.plan_message;
    EXPECT_TRUE(out.success.success) << out.success.position_error << " m, " << out.success.rotation_error << " rad";
    if (task.name == "box_lift") {
      oracle.pipeline.planner.motion = t2a::policy::MotionModel::kPlanar;
      const auto planar = t2a::sim::run_episode(task, oracle);
      EXPECT_FALSE(planar.success.success);
      EXPECT_GT(planar.success.position_error, 0.07);
    }
  }
}

// Held by friction alone, a cylinder pinched off its axis and dragged along the table turns between the fingers and
// tips over; pinched at the centre of its footprint and carried 1 cm up (contact_grasp_planner) it arrives upright.
TEST(Pipeline, AContactGraspCarriesACylinderUprightFromItsFootprintsCentre) {
  const auto task = t2a::sim::load_task(std::string(T2A_TASK_DIR) + "/cylinder_forward.json");
  t2a::sim::EpisodeConfig c;
  c.plan_source = t2a::sim::PlanSource::kOracleTracks;
  c.position_jitter = 0.02;  // as the programs draw it
  c.grasp = t2a::sim::GraspModel::kContact;
  const auto carried = t2a::sim::run_episode(task, c);
  EXPECT_TRUE(carried.success.success) << carried.success.position_error << " m, " << carried.success.rotation_error
                                       << " rad";
  c.contact_planner = false;  // the paper's grasp: the centroid of the seen points, the object slid
  const auto slid = t2a::sim::run_episode(task, c);
  EXPECT_FALSE(slid.success.success);
  EXPECT_GT(slid.success.rotation_error, 0.5);  // tipped
}

// Change-focused queries (EpisodeConfig::change_queries) put several times more tracks on the pushed box than the
// grid does, and the geometry still solves the task from them.
TEST(Pipeline, ChangeFocusedQueriesPutMoreTracksOnTheObject) {
  const auto task = t2a::sim::load_task(std::string(T2A_TASK_DIR) + "/box_push.json");
  t2a::sim::EpisodeConfig c;
  c.plan_source = t2a::sim::PlanSource::kOracleTracks;
  c.pipeline.executor.max_steps = 1;  // only the plan's tracks are compared here
  const auto grid = t2a::sim::run_episode(task, c);
  c.pipeline.change_queries = t2a::predict::ChangeQueryOptions{};
  c.pipeline.executor.max_steps = 50;
  const auto focused = t2a::sim::run_episode(task, c);
  ASSERT_TRUE(grid.tracks && focused.tracks);
  EXPECT_EQ(focused.tracks->num_points(), 400);
  const auto moving = [](const t2a::Tracks& t) { return (t2a::max_displacement(t).array() > 5.0f).count(); };
  EXPECT_GE(moving(*focused.tracks), 3 * moving(*grid.tracks) + 1)
      << moving(*focused.tracks) << " moving tracks at change-focused queries, " << moving(*grid.tracks)
      << " on the grid";
  EXPECT_TRUE(focused.run.ok()) << focused.run.message;
  EXPECT_TRUE(focused.success.success) << "position error " << focused.success.position_error;
}

// The shipped demo model (models/track_small.safetensors) through the whole pipeline: the main job's episode
// (drawer_open, seed 4, DDPM-250 at one thread) opens the drawer; its Δ and success tables are in the README.
// t2a-eval's episode `seed` (2 cm start jitter) planned from `predictor`'s tracks, open loop.
static t2a::sim::EpisodeConfig shipped_model_episode(t2a::predict::TrackPredictor& predictor, unsigned seed) {
  t2a::sim::EpisodeConfig c;
  c.plan_source = t2a::sim::PlanSource::kTrackModel;
  c.predictor = &predictor;
  c.seed = seed;
  c.position_jitter = 0.02;
  return c;
}

TEST(Pipeline, TheShippedTrackModelOpensTheDrawer) {
  auto predictor = t2a::predict::TrackPredictor::load(std::string(T2A_MODELS_DIR) + "/track_small.safetensors", 1);
  const auto task = t2a::sim::load_task(std::string(T2A_TASK_DIR) + "/drawer_open.json");
  const auto c = shipped_model_episode(predictor, 4);
  const auto out = t2a::sim::run_episode(task, c);
  EXPECT_TRUE(out.run.ok()) << out.run.message << " / " << out.plan_message;
  EXPECT_TRUE(out.success.success) << "joint error " << out.success.joint_error;
}

// The shipped residual policy (models/residual_small_mw.safetensors) on the shipped track model's plan:
// drawer_open_wide at seed 7, which the open-loop plan leaves 7 cm short (README success table), is finished in
// closed loop.
TEST(Pipeline, TheShippedResidualPolicyFinishesADrawerTheOpenLoopPlanLeavesShort) {
  const std::string models = T2A_MODELS_DIR;
  auto predictor = t2a::predict::TrackPredictor::load(models + "/track_small.safetensors", 1);
  t2a::policy::ResidualPolicyOptions po;
  po.num_threads = 1;
  auto policy = t2a::policy::ResidualPolicy::load(models + "/residual_small_mw.safetensors", po);
  ASSERT_EQ(policy.mode(), t2a::policy::ControlMode::kResidual);
  const auto task = t2a::sim::load_task(std::string(T2A_TASK_DIR) + "/drawer_open_wide.json");
  auto c = shipped_model_episode(predictor, 7);
  const auto open = t2a::sim::run_episode(task, c);
  c.pipeline.executor.mode = t2a::policy::ControlMode::kResidual;
  c.policy = &policy;
  const auto closed = t2a::sim::run_episode(task, c);
  ASSERT_TRUE(open.run.ok()) << open.run.message << " / " << open.plan_message;
  EXPECT_FALSE(open.success.success) << "joint error " << open.success.joint_error;
  EXPECT_TRUE(closed.run.ok()) << closed.run.message;
  EXPECT_TRUE(closed.success.success) << "joint error " << closed.success.joint_error;
  EXPECT_LT(closed.success.joint_error, open.success.joint_error);
}

TEST(Pipeline, AnUntrainedResidualPolicyReproducesTheOpenLoopEpisode) {
  // A policy with the encoder (random) and a zero output layer: every residual is exactly zero.
  t2a_test::TinyPolicyConfig pc;
  pc.zero_output = true;
  pc.with_encoder = true;
  auto policy = t2a::policy::ResidualPolicy::load(t2a_test::tiny_policy_file(pc));
  const auto task = t2a::sim::load_task(std::string(T2A_TASK_DIR) + "/box_push.json");
  t2a::sim::EpisodeConfig c;
  c.plan_source = t2a::sim::PlanSource::kOracleTracks;
  c.pipeline.executor.max_steps = 12;
  const auto open = t2a::sim::run_episode(task, c);
  c.pipeline.executor.mode = t2a::policy::ControlMode::kResidual;
  c.policy = &policy;
  const auto residual = t2a::sim::run_episode(task, c);
  ASSERT_TRUE(open.run.ok()) << open.run.message;
  ASSERT_TRUE(residual.run.ok()) << residual.run.message;
  ASSERT_EQ(open.run.steps.size(), residual.run.steps.size());
  for (size_t t = 0; t < open.run.steps.size(); ++t) {
    EXPECT_TRUE(residual.run.steps[t].residual.is_zero()) << "step " << t;
    EXPECT_EQ(residual.run.steps[t].commanded_pose.matrix(), open.run.steps[t].commanded_pose.matrix()) << "step " << t;
    EXPECT_EQ(residual.run.steps[t].commanded_gripper, open.run.steps[t].commanded_gripper) << "step " << t;
  }
  EXPECT_GT(residual.policy_seconds, 0.0);
}

TEST(TrackEval, ExactTracksScoreOneAndTheBaselinesLess) {
  const auto task = t2a::sim::load_task(std::string(T2A_TASK_DIR) + "/box_push.json");
  const auto s = t2a::sim::track_eval_sample(task, 1, 0.02);
  ASSERT_EQ(s.ground_truth.num_points(), 400);
  ASSERT_EQ(s.ground_truth.horizon(), 8);
  EXPECT_EQ(s.ground_truth.image_size().width, 128);
  EXPECT_EQ(s.start_rgb.size().width, s.goal_rgb.size().width);
  const auto moving = t2a::sim::moving_points(s.ground_truth);
  ASSERT_GE(moving.size(), 6u);    // the pushed box covers several grid points
  EXPECT_LT(moving.size(), 200u);  // the background does not move
  for (int p : moving) EXPECT_GE(t2a::final_displacement(s.ground_truth)[p], t2a::sim::kMovingPx);

  const auto exact = t2a::sim::delta_score(s.ground_truth, s.ground_truth);
  EXPECT_DOUBLE_EQ(exact.all, 1.0);
  ASSERT_TRUE(exact.has_moving);
  EXPECT_DOUBLE_EQ(exact.moving, 1.0);
  // Predictions in the camera's pixels are rescaled to the 128-px ground truth first.
  const auto big = t2a::sim::delta_score(t2a::rescaled(s.ground_truth, s.start_rgb.size()), s.ground_truth);
  EXPECT_NEAR(big.moving, 1.0, 1e-9);

  const auto still = t2a::sim::delta_score(t2a::sim::no_motion_tracks(s.ground_truth), s.ground_truth);
  const auto linear = t2a::sim::delta_score(t2a::sim::linear_to_final_tracks(s.ground_truth), s.ground_truth);
  EXPECT_LT(still.moving, 0.5);
  EXPECT_GT(still.all, 0.5);  // the static background
  EXPECT_GT(linear.moving, still.moving);
  EXPECT_LE(linear.moving, 1.0);
  // The linear baseline ends exactly at the true final positions and starts at the queries.
  const auto lin = t2a::sim::linear_to_final_tracks(s.ground_truth);
  for (int p : moving) {
    EXPECT_EQ(lin.point(p, 7), s.ground_truth.point(p, 7));
    EXPECT_EQ(lin.point(p, 0), s.ground_truth.point(p, 0));
  }
}

TEST(Pipeline, BadConfigurationsAreErrors) {
  const auto task = t2a::sim::load_task(std::string(T2A_TASK_DIR) + "/box_push.json");
  t2a::sim::EpisodeConfig c;
  c.plan_source = t2a::sim::PlanSource::kTrackModel;  // without a predictor
  EXPECT_THROW(t2a::sim::run_episode(task, c), t2a::InvalidArgument);
  c = {};
  c.pipeline.executor.mode = t2a::policy::ControlMode::kResidual;  // without a policy
  EXPECT_THROW(t2a::sim::run_episode(task, c), t2a::InvalidArgument);
}

}  // namespace
