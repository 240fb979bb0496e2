#include <t2a_sim/expert.hpp>
#include <t2a_sim/sim_robot.hpp>
#include <t2a_sim/tasks.hpp>

#include <track2act/policy/residual_policy.hpp>
#include <track2act/robot/safety.hpp>

#include <gtest/gtest.h>

#include <filesystem>
#include <vector>

namespace {

using t2a::sim::ObjectKind;
using t2a::sim::ObjectSpec;
using t2a::sim::SceneSpec;
using t2a::sim::SimRobot;
using t2a::sim::SimWorld;

ObjectSpec object(const std::string& name, ObjectKind kind, Eigen::Vector2d xy, Eigen::Vector3d size) {
  ObjectSpec o;
  o.name = name;
  o.kind = kind;
  o.position = xy;
  o.size = size;
  return o;
}

// A camera straight above (0.5, 0) looking down from 0.8 m, and one box there.
SceneSpec top_down_box_scene() {
  SceneSpec s;
  s.objects = {object("box", ObjectKind::kBox, {0.5, 0.0}, {0.03, 0.03, 0.03})};
  s.camera.position = {0.5, 0.0, 0.8};
  s.camera.target = {0.5, 0.0, 0.0};
  s.gripper_start = {0.2, 0.3, 0.3};  // out of view
  return s;
}

t2a::robot::Pose at(double x, double y, double z) {
  t2a::robot::Pose p = t2a::robot::Pose::Identity();
  p.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();  // fingers down
  p.translation() = Eigen::Vector3d(x, y, z);
  return p;
}

// Moves the gripper and waits until the command is done.
void move(SimRobot& robot, const t2a::robot::Pose& target, double duration) {
  const auto id = robot.send_ee_pose(target, duration);
  ASSERT_NE(id, t2a::robot::kNoCommand);
  robot.wait(id, duration + 5.0);
}

}  // namespace

TEST(SimRenderer, KnownBoxRendersItsDepthAndSilhouette) {
  SimWorld world(top_down_box_scene());
  const auto frame = world.render();
  const auto K = world.intrinsics();
  ASSERT_EQ(frame.rgb.width, 256);
  // The box top (z = 0.06) seen at the image centre, 0.74 m away; the table (z = 0) around it at 0.8 m.
  EXPECT_NEAR(frame.depth.at(128, 128), 0.74, 0.003);
  EXPECT_NEAR(frame.depth.at(128, 20), 0.8, 0.005);
  // The silhouette: the box's 6 cm top spans fx * 0.06 / 0.74 pixels around the centre.
  const double half = K.fx * 0.03 / 0.74;
  int inside = 0, outside = 0;
  for (int x = 0; x < 256; ++x) {
    const float d = frame.depth.at(x, 128);
    if (std::abs(x + 0.5 - 128) < half - 1.5) inside += d < 0.75f;
    if (std::abs(x + 0.5 - 128) > half + 1.5) outside += d > 0.79f;
  }
  EXPECT_GE(inside, static_cast<int>(2 * (half - 2)));
  EXPECT_GE(outside, 256 - static_cast<int>(2 * (half + 2)));
  // The camera model agrees: the box's top centre projects to the image centre.
  const Eigen::Vector3d top = world.camera_to_base().inverse() * Eigen::Vector3d(0.5, 0.0, 0.06);
  EXPECT_NEAR(K.project(top).x(), 128.0, 0.5);
  EXPECT_NEAR(K.project(top).y(), 128.0, 0.5);
}

// The stepped block (training data's extra kind): a base box, and a box of 0.55 of its footprint and of its height on
// its +x end. It settles standing; the camera sees the step's top twice as high as the base's.
TEST(SimRenderer, AStepBlockStandsAndShowsItsStep) {
  SceneSpec s = top_down_box_scene();
  s.objects = {object("block", ObjectKind::kBlock, {0.5, 0.0}, {0.04, 0.03, 0.02})};
  SimWorld world(s);
  world.step(200);
  EXPECT_NEAR(world.body_pose("block").translation().z(), 0.02, 0.002);
  EXPECT_LT(Eigen::AngleAxisd(world.body_pose("block").linear()).angle(), 0.01);
  const auto frame = world.render();
  const auto K = world.intrinsics();
  const auto depth_above = [&](double x, double y) {
    const Eigen::Vector2d px = K.project(world.camera_to_base().inverse() * Eigen::Vector3d(x, y, 0.0));
    return frame.depth.at(static_cast<int>(px.x()), static_cast<int>(px.y()));
  };
  EXPECT_NEAR(depth_above(0.518, 0.0), 0.8 - 0.08, 0.004);  // the step's top
  EXPECT_NEAR(depth_above(0.475, 0.0), 0.8 - 0.04, 0.004);  // the base's top beside it
  EXPECT_NEAR(depth_above(0.5, 0.05), 0.8, 0.005);          // the table
  EXPECT_NEAR(t2a::sim::object_centre(s.objects[0]).z(), 0.04, 1e-12);
}

TEST(SimRenderer, GroundTruthTracksFollowTheRenderedTexture) {
  SimWorld world(top_down_box_scene());
  const auto start = world.save();
  const auto frame0 = world.render();
  t2a::robot::Pose moved = world.body_pose("box");
  moved.translation() += Eigen::Vector3d(0.02, 0.015, 0.0);
  moved.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix() * moved.linear();
  world.set_free_pose("box", moved);
  const auto end = world.save();
  const auto frame1 = world.render();

  // Points on the box top: each track's end must show the same texture the start showed.
  t2a::Points2f pixels(9, 2);
  for (int i = 0; i < 9; ++i) pixels.row(i) << 120.5f + 8.0f * (i % 3), 120.5f + 8.0f * (i / 3);
  const t2a::Tracks tracks = world.ground_truth_tracks(pixels, {start, end});
  double tracked_error = 0, static_error = 0;
  for (int i = 0; i < 9; ++i) {
    const int x0 = static_cast<int>(pixels(i, 0)), y0 = static_cast<int>(pixels(i, 1));
    const int x1 = static_cast<int>(tracks.x(i, 1)), y1 = static_cast<int>(tracks.y(i, 1));
    EXPECT_TRUE(tracks.visible(i, 1));
    EXPECT_GT((tracks.point(i, 1) - tracks.point(i, 0)).norm(), 3.0f);  // the box moved in the image
    for (int c = 0; c < 3; ++c) {
      tracked_error += std::abs(frame0.rgb.at(x0, y0, c) - frame1.rgb.at(x1, y1, c));
      static_error += std::abs(frame0.rgb.at(x0, y0, c) - frame1.rgb.at(x0, y0, c));
    }
  }
  EXPECT_LT(tracked_error, 0.5 * static_error) << "tracked " << tracked_error << " vs static " << static_error;
  // The world is back in the state it was in.
  EXPECT_TRUE(world.body_pose("box").isApprox(moved, 1e-9));
}

TEST(SimRobot, ReachesACommandedPoseWithinItsSpeedLimit) {
  SceneSpec scene = top_down_box_scene();
  SimWorld world(scene);
  t2a::sim::SimRobotOptions options;
  options.max_speed = 0.2;
  SimRobot robot(world, options);
  robot.activate();
  const double t0 = world.time();
  const auto target = at(0.4, 0.2, 0.25);
  const double distance = (target.translation() - robot.ee_pose().translation()).norm();
  const auto id = robot.send_ee_pose(target, 0.1);  // asks for more than 0.2 m/s
  EXPECT_EQ(robot.wait(id, 10.0), t2a::robot::WaitResult::kDone);
  EXPECT_TRUE(robot.ee_pose().isApprox(target, 1e-6));
  EXPECT_GE(world.time() - t0, distance / 0.2 - 0.01);
  // Inactive robots do not move.
  robot.deactivate();
  EXPECT_EQ(robot.send_ee_pose(at(0.5, 0.0, 0.3), 0.5), t2a::robot::kNoCommand);
}

// The gripper's tool frame is its pinch site, and it is the one the shipped residual policies were trained with
// (the executor composes their residuals in it: with this robot, nothing is converted).
TEST(SimRobot, ItsToolFrameIsThePinchSiteTheShippedPoliciesKnow) {
  SimWorld world(top_down_box_scene());
  SimRobot robot(world);
  const t2a::ToolFrame tool = robot.tool_frame();
  EXPECT_TRUE(tool.point().isApprox(t2a::sim::pinch_in_gripper(world), 1e-9));
  EXPECT_TRUE(tool.approach_axis().isApprox(Eigen::Vector3d::UnitZ()));
  EXPECT_TRUE(tool.closing_axis().isApprox(Eigen::Vector3d::UnitY()));
  const t2a::ToolFrame trained = t2a::parse_tool_frame(t2a::policy::kSimulatedGripperTool);
  EXPECT_TRUE(t2a::end_effector_offset(tool, trained).matrix() == t2a::Pose::Identity().matrix());
}

TEST(SimRobot, GraspHoldsOnlyWithinReachAndAReleasedObjectFallsAndRests) {
  SimWorld world(top_down_box_scene());
  SimRobot robot(world);
  robot.activate();
  robot.set_gripper(1.0);
  // Closing far from the box grasps nothing.
  move(robot, at(0.3, 0.2, 0.2), 0.5);
  robot.set_gripper(0.0);
  robot.run_for(0.3);
  EXPECT_FALSE(robot.grasped());
  robot.set_gripper(1.0);
  // Down around the box (the pinch site sits 6 cm beyond the palm), close, lift 10 cm.
  move(robot, at(0.5, 0.0, 0.15), 0.8);
  move(robot, at(0.5, 0.0, 0.09), 0.5);
  robot.set_gripper(0.0);
  robot.run_for(0.3);
  ASSERT_TRUE(robot.grasped());
  EXPECT_EQ(*robot.grasped(), "box");
  move(robot, at(0.5, 0.0, 0.19), 0.8);
  robot.run_for(0.2);
  EXPECT_NEAR(world.body_pose("box").translation().z(), 0.13, 0.02);
  // Open: the box falls back and comes to rest on the table.
  robot.set_gripper(1.0);
  robot.run_for(1.5);
  EXPECT_FALSE(robot.grasped());
  EXPECT_NEAR(world.body_pose("box").translation().z(), 0.03, 0.005);
  EXPECT_LT(std::abs(world.data()->qvel[0]) + std::abs(world.data()->qvel[2]), 0.01);
}

// A contact grasp: no weld, the fingers' friction alone lifts the box (the gripper a dynamic body on a weld to its
// mocap target, so that its fingers carry a velocity); opened, the box falls. On the mocap gripper, whose fingers'
// friction lets a box slip out, a contact grasp is refused.
TEST(SimRobot, AContactGraspLiftsByFrictionAloneAndNeedsTheGripperOnAWeld) {
  SceneSpec scene = top_down_box_scene();
  {
    SimWorld mocap_world(scene);
    EXPECT_EQ(t2a::sim::to_mjcf(scene).find("gripper_target"), std::string::npos);  // the weld grasp's MJCF of old
    t2a::sim::SimRobotOptions contact;
    contact.grasp = t2a::sim::GraspModel::kContact;
    EXPECT_THROW(SimRobot(mocap_world, contact), t2a::InvalidArgument);
  }
  scene.gripper_on_weld = true;
  SimWorld world(scene);
  t2a::sim::SimRobotOptions options;
  options.grasp = t2a::sim::GraspModel::kContact;
  SimRobot robot(world, options);
  robot.activate();
  robot.set_gripper(1.0);
  move(robot, at(0.5, 0.0, 0.15), 0.8);
  move(robot, at(0.5, 0.0, 0.09), 0.5);
  robot.set_gripper(0.0);
  robot.run_for(0.5);
  EXPECT_GT(robot.gripper_opening(), 0.3);  // the fingers stop at the box's sides
  EXPECT_FALSE(robot.grasped());
  move(robot, at(0.5, 0.0, 0.19), 0.8);
  robot.run_for(0.3);
  EXPECT_NEAR(world.body_pose("box").translation().z(), 0.13, 0.02);
  EXPECT_NEAR(robot.ee_pose().translation().z(), 0.19, 0.005);  // the weld to the target holds the gripper up
  robot.set_gripper(1.0);
  robot.run_for(1.5);
  EXPECT_NEAR(world.body_pose("box").translation().z(), 0.03, 0.005);
}

TEST(SimRobot, ADrawerSlidesOnlyAlongItsJoint) {
  SceneSpec scene;
  scene.objects = {object("drawer", ObjectKind::kDrawer, {0.72, 0.0}, {0.12, 0.15, 0.08})};
  SimWorld world(scene);
  SimRobot robot(world);
  robot.activate();
  const Eigen::Vector3d handle = world.site_position("drawer_handle");
  const double z0 = world.body_pose("drawer").translation().z();
  // Approach the handle from the front with the fingers pointing forward (+x).
  t2a::robot::Pose grasp = t2a::robot::Pose::Identity();
  grasp.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
  grasp.translation() = handle - grasp.linear() * Eigen::Vector3d(0, 0, 0.06);
  t2a::robot::Pose before = grasp;
  before.translation().x() -= 0.1;
  move(robot, before, 1.0);
  move(robot, grasp, 0.5);
  robot.set_gripper(0.0);
  robot.run_for(0.3);
  ASSERT_TRUE(robot.grasped());
  // Lifting does not lift the drawer.
  t2a::robot::Pose up = grasp;
  up.translation().z() += 0.1;
  move(robot, up, 1.0);
  robot.run_for(0.3);
  EXPECT_NEAR(world.body_pose("drawer").translation().z(), z0, 0.005);
  EXPECT_LT(world.joint_value("drawer_slide"), 0.02);
  // Pulling straight back opens it.
  move(robot, grasp, 1.0);
  t2a::robot::Pose pulled = grasp;
  pulled.translation().x() -= 0.15;
  move(robot, pulled, 1.5);
  robot.run_for(0.5);
  EXPECT_NEAR(world.joint_value("drawer_slide"), 0.15, 0.03);
  EXPECT_NEAR(world.body_pose("drawer").translation().z(), z0, 0.005);
}

TEST(SimRobot, WorksBehindTheLibrarySafetyLayer) {
  SimWorld world(top_down_box_scene());
  SimRobot sim(world);
  t2a::robot::SafetyLimits limits;
  limits.max_translation_per_command = 0.03;
  t2a::robot::SafeRobot robot(sim, limits, [&] { return world.time(); });
  robot.activate();
  const auto obs = robot.capture();
  EXPECT_EQ(obs.rgb.width, 256);
  EXPECT_EQ(obs.depth.width, 256);
  EXPECT_NEAR(obs.timestamp, world.time(), 1e-12);
  const auto report = robot.command_ee_pose(at(0.5, 0.0, 0.2), 0.5);  // 0.32 m away: clamped to 3 cm
  EXPECT_TRUE(report.tripped(t2a::robot::LimitEvent::kTranslationStep));
  robot.wait(report.id, 2.0);
  EXPECT_NEAR((sim.ee_pose().translation() - obs.ee_in_base.translation()).norm(), 0.03, 1e-6);
}

TEST(SimTasks, EveryShippedTaskLoadsAndItsGoalSatisfiesItsOwnTestButItsStartDoesNot) {
  int count = 0;
  std::vector<std::string> levels;
  std::vector<ObjectKind> kinds;
  for (const auto& entry : std::filesystem::directory_iterator(T2A_TASK_DIR)) {
    if (entry.path().extension() != ".json") continue;
    SCOPED_TRACE(entry.path().string());
    const auto task = t2a::sim::load_task(entry.path().string());
    SimWorld world(task.scene);
    world.step(50);  // let free objects settle on the table
    const t2a::robot::Pose start = world.body_pose(task.goal.object);
    EXPECT_FALSE(t2a::sim::evaluate(world, task, start).success);
    t2a::sim::apply_goal(world, task, start);
    EXPECT_TRUE(t2a::sim::evaluate(world, task, start).success);
    levels.push_back(task.level);
    for (const auto& o : task.scene.objects) kinds.push_back(o.kind);
    ++count;
  }
  EXPECT_GE(count, 8);
  for (const char* level : {"MG", "G", "CG", "TG"})
    EXPECT_NE(std::find(levels.begin(), levels.end(), level), levels.end());
  for (auto kind : {ObjectKind::kBox, ObjectKind::kCylinder, ObjectKind::kJug, ObjectKind::kDrawer, ObjectKind::kDoor})
    EXPECT_NE(std::find(kinds.begin(), kinds.end(), kind), kinds.end()) << t2a::sim::to_string(kind);
}

namespace {

// A task on top_down_box_scene's box (or a cylinder in its place) with the given goal, validated.
t2a::sim::TaskSpec free_object_task(ObjectKind kind, const Eigen::Vector3d& translation, double yaw) {
  t2a::sim::TaskSpec task;
  task.name = "whole_pose";
  task.level = "MG";
  task.scene = top_down_box_scene();
  task.scene.objects[0].kind = kind;
  task.goal.object = "box";
  task.goal.translation = translation;
  task.goal.yaw = yaw;
  t2a::sim::validate_task(task, "whole_pose");
  return task;
}

t2a::robot::Pose turned(const t2a::robot::Pose& pose, const Eigen::Vector3d& axis, double angle) {
  t2a::robot::Pose p = pose;
  p.linear() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix() * pose.linear();
  return p;
}

}  // namespace

TEST(SimTasks, ALiftIsNotSolvedByAnObjectLeftOnTheTable) {
  const auto task = free_object_task(ObjectKind::kBox, {0.0, 0.0, 0.10}, 0.0);
  SimWorld world(task.scene);
  world.step(50);
  const t2a::robot::Pose start = world.body_pose("box");
  const auto left = t2a::sim::evaluate(world, task, start);
  EXPECT_FALSE(left.success);
  EXPECT_NEAR(left.position_error, 0.10, 1e-6);
  EXPECT_NEAR(left.rotation_error, 0.0, 1e-9);
  t2a::sim::apply_goal(world, task, start);  // held in the air: the goal pose itself
  const auto lifted = t2a::sim::evaluate(world, task, start);
  EXPECT_TRUE(lifted.success);
  EXPECT_NEAR(lifted.position_error, 0.0, 1e-6);
}

TEST(SimTasks, SuccessJudgesTheWholeRotationAndACylindersSymmetry) {
  const Eigen::Vector3d push(0.08, 0.0, 0.0);
  for (const ObjectKind kind : {ObjectKind::kBox, ObjectKind::kCylinder}) {
    SCOPED_TRACE(t2a::sim::to_string(kind));
    const auto task = free_object_task(kind, push, 0.3);
    SimWorld world(task.scene);
    world.step(50);
    const t2a::robot::Pose start = world.body_pose("box");
    const t2a::robot::Pose goal = t2a::sim::goal_pose(start, task);
    const auto error_at = [&](const t2a::robot::Pose& pose) {
      world.set_free_pose("box", pose);
      return t2a::sim::evaluate(world, task, start);
    };
    // At the goal place, knocked onto its side (a turn about a horizontal axis): never upright.
    const auto side = error_at(turned(goal, Eigen::Vector3d::UnitX(), M_PI / 2));
    EXPECT_FALSE(side.success);
    EXPECT_NEAR(side.rotation_error, M_PI / 2, 1e-6);
    // Turned about its own upright axis by 10 degrees more than the goal: within 15 degrees, and exactly 10
    // for a box; a cylinder turned about its own axis is the same cylinder.
    const Eigen::Vector3d upright = goal.linear().col(2);
    const auto yawed = error_at(turned(goal, upright, 10 * M_PI / 180));
    EXPECT_TRUE(yawed.success);
    EXPECT_NEAR(yawed.rotation_error, kind == ObjectKind::kCylinder ? 0.0 : 10 * M_PI / 180, 1e-6);
    const auto half_turn = error_at(turned(goal, upright, M_PI));
    EXPECT_EQ(half_turn.success, kind == ObjectKind::kCylinder);
    // Tilted by 20 degrees about a diagonal axis: the angle on SO(3), whatever the axis.
    const auto tilted = error_at(turned(goal, Eigen::Vector3d(1, 1, 0), 20 * M_PI / 180));
    EXPECT_FALSE(tilted.success);
    EXPECT_NEAR(tilted.rotation_error, 20 * M_PI / 180, 1e-6);
    // 2 cm above the goal place and 2 cm beside it: 2.8 cm in 3D, within the 3 cm; 3 cm above it is not.
    t2a::robot::Pose off = goal;
    off.translation() += Eigen::Vector3d(0.02, 0.0, 0.02);
    EXPECT_TRUE(error_at(off).success);
    EXPECT_NEAR(error_at(off).position_error, std::sqrt(0.0008), 1e-9);
    off = goal;
    off.translation().z() += 0.031;
    EXPECT_FALSE(error_at(off).success);
  }
}

TEST(SimTasks, BadTaskFilesNameTheProblem) {
  auto error_of = [](const std::string& text) -> std::string {
    try {
      t2a::sim::task_from_json(nlohmann::json::parse(text), "task.json");
    } catch (const t2a::FormatError& e) {
      return e.what();
    }
    return "";
  };
  const std::string scene =
      R"("scene": {"objects": [{"name": "d", "kind": "drawer", "position": [0.7, 0], "size": [0.1, 0.1, 0.1]}]})";
  EXPECT_NE(error_of(R"({"name": "x", "level": "XX", )" + scene + "}").find("level"), std::string::npos);
  EXPECT_NE(error_of(R"({"name": "x", "level": "MG", )" + scene + R"(, "goal": {"object": "zz"}})").find("'zz'"),
            std::string::npos);
  EXPECT_NE(error_of(R"({"name": "x", "level": "MG", )" + scene + R"(, "goal": {"object": "d", "joint": 3}})")
                .find("outside"),
            std::string::npos);
  EXPECT_NE(
      error_of(
          R"({"name": "x", "level": "MG", "scene": {"objects": [{"name": "d", "kind": "sofa", "position": [0, 0], "size": [1, 1, 1]}]}})")
          .find("unknown object kind 'sofa'"),
      std::string::npos);
}

namespace {

// box_onto_stand's scene: a 5 cm stand and a 6 cm box beside it, seen from the default camera.
t2a::sim::TaskSpec onto_stand_task() {
  t2a::sim::TaskSpec task;
  task.name = "onto_stand";
  task.level = "CG";
  task.scene.objects = {object("stand", ObjectKind::kStand, {0.52, 0.08}, {0.05, 0.05, 0.025}),
                        object("box", ObjectKind::kBox, {0.48, -0.1}, {0.03, 0.03, 0.03})};
  task.goal.object = "box";
  task.goal.onto = "stand";
  task.goal.clearance = 0.05;
  t2a::sim::validate_task(task, "onto_stand");
  return task;
}

}  // namespace

// A stand is furniture: an object put on its top stays there, and the gripper closing on it welds nothing.
TEST(SimTasks, AnObjectRestsOnAStandAndAStandIsNeverGrasped) {
  const auto task = onto_stand_task();
  SimWorld world(task.scene);
  world.step(50);
  const t2a::robot::Pose start = world.body_pose("box");
  t2a::sim::apply_goal(world, task, start);
  world.step(500);  // a second of simulated time: it would have fallen by now
  const auto r = t2a::sim::evaluate(world, task, start);
  EXPECT_TRUE(r.success) << r.position_error << " m, " << r.rotation_error << " rad";
  EXPECT_NEAR(world.body_pose("box").translation().z(), 0.05 + 0.03, 0.003);
  EXPECT_NEAR(world.body_pose("stand").translation().z(), 0.025, 1e-9);

  SimWorld bare(task.scene);
  SimRobot robot(bare);
  robot.activate();
  move(robot, at(0.52, 0.08, 0.25), 1.0);
  move(robot, at(0.52, 0.08, 0.128), 1.0);  // the pinch point (6 cm below) 1.8 cm above the stand's top
  robot.set_gripper(0.0);
  robot.run_for(0.5);
  EXPECT_FALSE(robot.grasped().has_value()) << *robot.grasped();
}

// The way to the stand rises over its edge: no corner of the box is ever inside the stand, though the straight line
// to the top would take it through the stand's side.
TEST(SimTasks, TheWayOntoAStandClearsItsEdge) {
  auto task = onto_stand_task();
  const auto corners_inside = [&](int steps) {
    SimWorld world(task.scene);
    world.step(50);
    int inside = 0;
    for (const auto& state : t2a::sim::interpolated_states(world, task, steps)) {
      world.restore(state);
      const t2a::robot::Pose box = world.body_pose("box");
      for (int c = 0; c < 8; ++c) {
        const Eigen::Vector3d corner(c & 1 ? 0.03 : -0.03, c & 2 ? 0.03 : -0.03, c & 4 ? 0.03 : -0.03);
        inside +=
            t2a::sim::detail::inside_stand(task.scene.object("stand"), box * corner + Eigen::Vector3d(0, 0, 1e-3));
      }
    }
    return inside;
  };
  EXPECT_EQ(corners_inside(40), 0);
  task.goal.clearance = 0.0;
  EXPECT_GT(corners_inside(40), 0);
}

// A pour's goal: the translation, then the tilt about the task's horizontal axis; half way there, half of each.
TEST(SimTasks, APoursGoalTiltsAboutItsAxisAndTheWayThereTiltsByHalfAtTheMiddle) {
  auto task = free_object_task(ObjectKind::kBox, {0.0, 0.0, 0.08}, 0.0);
  task.goal.tilt = M_PI / 3;
  task.goal.tilt_axis = Eigen::Vector3d::UnitX();
  task.goal.clearance = 0.02;
  const t2a::robot::Pose start = t2a::robot::Pose(Eigen::Translation3d(0.5, 0.0, 0.03));
  const t2a::robot::Pose goal = t2a::sim::goal_pose(start, task);
  const Eigen::AngleAxisd turn(goal.linear() * start.linear().transpose());
  EXPECT_NEAR(turn.angle(), M_PI / 3, 1e-9);
  EXPECT_TRUE(turn.axis().isApprox(Eigen::Vector3d::UnitX(), 1e-9));
  EXPECT_TRUE(goal.translation().isApprox(Eigen::Vector3d(0.5, 0.0, 0.11), 1e-12));  // no clearance at the end
  const t2a::robot::Pose half = t2a::sim::pose_along_goal(start, task, 0.5);
  EXPECT_NEAR(Eigen::AngleAxisd(half.linear() * start.linear().transpose()).angle(), M_PI / 6, 1e-9);
  EXPECT_NEAR(half.translation().z(), 0.03 + 0.04 + 0.02, 1e-12);  // half the lift and all the clearance
}
