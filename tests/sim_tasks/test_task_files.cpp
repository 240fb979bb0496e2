// Task files: every shipped one loads; every defect, including the files that once crashed t2a-run
// (fuzz/corpus/task/task-*.json), is a FormatError that names the field and the limit.
#include <t2a_sim/task_spec.hpp>

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace {

std::string error_of_file(const std::string& path) {
  try {
    t2a::sim::load_task(path);
  } catch (const t2a::FormatError& e) {
    return e.what();
  }
  return "";
}

std::string error_of(const std::string& text) {
  try {
    t2a::sim::task_from_json(nlohmann::json::parse(text), "task.json");
  } catch (const t2a::FormatError& e) {
    return e.what();
  }
  return "";
}

// A valid box task with `object` and `goal` spliced in.
std::string box_task(const std::string& object, const std::string& goal, const std::string& extra = "") {
  return R"({"name": "t", "level": "MG", "scene": {"objects": [)" + object + R"(]}, "goal": )" + goal + extra + "}";
}
const std::string kBox = R"({"name": "box", "kind": "box", "position": [0.5, -0.1], "size": [0.03, 0.03, 0.03]})";
const std::string kPush = R"({"object": "box", "translation": [0, 0.15, 0]})";
const std::string kCorpus = T2A_FUZZ_CORPUS_DIR "/task/";

}  // namespace

TEST(TaskFiles, EveryShippedTaskLoadsAndValidates) {
  int count = 0;
  for (const auto& entry : std::filesystem::directory_iterator(T2A_TASK_DIR)) {
    if (entry.path().extension() != ".json") continue;
    SCOPED_TRACE(entry.path().string());
    EXPECT_EQ(error_of_file(entry.path().string()), "");
    ++count;
  }
  EXPECT_GE(count, 9);
  EXPECT_EQ(error_of(box_task(kBox, kPush)), "");
  int lifts = 0;  // the tasks that leave the table: lift, place on a stand, pour
  for (const auto& entry : std::filesystem::directory_iterator(T2A_TASK_3D_DIR)) {
    if (entry.path().extension() != ".json") continue;
    SCOPED_TRACE(entry.path().string());
    EXPECT_EQ(error_of_file(entry.path().string()), "");
    ++lifts;
  }
  EXPECT_GE(lifts, 4);
}

namespace {

const std::string kStand =
    R"({"name": "stand", "kind": "stand", "position": [0.52, 0.08], "size": [0.05, 0.05, 0.025]})";

t2a::sim::TaskSpec task_of(const std::string& text) {
  return t2a::sim::task_from_json(nlohmann::json::parse(text), "task.json");
}

}  // namespace

TEST(TaskFiles, APlaceOnAStandPutsTheObjectUprightOnItsTop) {
  const auto t = task_of(box_task(kStand + ", " + kBox, R"({"object": "box", "onto": "stand"})"));
  EXPECT_EQ(t.goal.onto, "stand");
  EXPECT_DOUBLE_EQ(t.goal.clearance, 0.05);  // over the edge by default
  // The box's origin (3 cm above its bottom) on the 5 cm top at the stand's centre: from (0.5, -0.1, 0.03).
  const Eigen::Vector3d d = t2a::sim::goal_translation(t);
  EXPECT_NEAR(d.x(), 0.02, 1e-12);
  EXPECT_NEAR(d.y(), 0.18, 1e-12);
  EXPECT_NEAR(d.z(), 0.05, 1e-12);
  const auto offset =
      task_of(box_task(kStand + ", " + kBox, R"({"object": "box", "onto": "stand", "place_offset": [0.02, -0.01]})"));
  EXPECT_NEAR(t2a::sim::goal_translation(offset).x(), 0.04, 1e-12);
  EXPECT_NEAR(t2a::sim::goal_translation(offset).y(), 0.17, 1e-12);
  // A pour: tilted about a horizontal axis, given as any non-zero multiple of it.
  const auto pour = task_of(box_task(kBox, R"({"object": "box", "translation": [0, 0, 0.1], "tilt_deg": 60,
                                               "tilt_axis": [0, 2, 0]})"));
  EXPECT_NEAR(pour.goal.tilt, M_PI / 3, 1e-12);
  EXPECT_TRUE(pour.goal.tilt_axis.isApprox(Eigen::Vector3d::UnitY()));
}

TEST(TaskFiles, GoalsOnOrInsideStandsAndBadTiltsAreRefusedByName) {
  const std::string scene = kStand + ", " + kBox;
  EXPECT_EQ(error_of(box_task(scene, R"({"object": "box", "onto": "ghost"})")),
            "task.json: goal.onto: 'ghost' is not in the scene");
  EXPECT_EQ(error_of(box_task(kBox + R"(, {"name": "b2", "kind": "box", "position": [0.6, 0.1], "size": [0.03, 0.03,
            0.03]})",
                              R"({"object": "box", "onto": "b2"})")),
            "task.json: goal.onto: 'b2' is a box, not a stand");
  EXPECT_EQ(error_of(box_task(scene, R"({"object": "box", "onto": "stand", "translation": [0, 0.1, 0]})")),
            "task.json: goal.translation: a place on a stand ('onto') takes no translation");
  EXPECT_EQ(error_of(box_task(scene, R"({"object": "box", "onto": "stand", "place_offset": [0.08, 0]})")),
            "task.json: goal.place_offset: (0.08, 0) m is off the stand's top (half extents (0.05, 0.05) m)");
  // A translation that ends inside the stand (the box's goal at table height over its footprint).
  EXPECT_EQ(error_of(box_task(scene, R"({"object": "box", "translation": [0.02, 0.18, 0]})")),
            "task.json: goal.translation: moves the box to (0.52, 0.08) m, inside the stand 'stand' (place it on the "
            "top with goal.onto)");
  // The same place lifted above the top is a place in all but name: accepted.
  EXPECT_EQ(error_of(box_task(scene, R"({"object": "box", "translation": [0.02, 0.18, 0.05]})")), "");
  EXPECT_EQ(error_of(box_task(scene, R"({"object": "stand", "translation": [0, 0.1, 0]})")),
            "task.json: goal.object: 'stand' is a stand, fixed to the table");
  EXPECT_EQ(error_of(box_task(kBox, R"({"object": "box", "tilt_deg": 30, "tilt_axis": [0, 0, 1]})")),
            "task.json: goal.tilt_axis: must be a horizontal direction (x, y, 0)");
  EXPECT_EQ(error_of(box_task(kBox, R"({"object": "box", "tilt_deg": 30, "tilt_axis": [0, 0, 0]})")),
            "task.json: goal.tilt_axis: must not be zero");
  EXPECT_EQ(error_of(box_task(kBox, R"({"object": "box", "tilt_deg": 190})")),
            "task.json: goal.tilt_deg: outside -180..180");
  EXPECT_EQ(error_of(box_task(kBox, R"({"object": "box", "translation": [0, 0.1, 0], "clearance": -0.1})")),
            "task.json: goal.clearance: -0.100000 m outside 0..0.3");
}

// Only the goal object and its goal must be in view: a distractor may stand partly or wholly outside it (a door
// beside a drawer, at the edge of the table), as in a real scene.
TEST(TaskFiles, ADistractorOutsideTheViewIsAcceptedTheGoalObjectIsNot) {
  const std::string door_outside =
      R"({"name": "door", "kind": "door", "position": [0.25, -0.5], "size": [0.1, 0.01, 0.15]})";
  EXPECT_EQ(error_of(box_task(kBox + ", " + door_outside, kPush)), "");
  EXPECT_EQ(error_of(box_task(door_outside + ", " + kBox, R"({"object": "door", "joint": 0.5})")),
            "task.json: scene.objects[0].position: the door 'door' at (0.25, -0.5) m is outside the camera's view");
}

TEST(TaskFileRegressions, TheFilesThatCrashedOrWereAcceptedAreRefusedByName) {
  const std::string dir = kCorpus;
  EXPECT_EQ(error_of_file(dir + "task-description-object-aborts.json"),
            dir + "task-description-object-aborts.json: description: expected a string, found an object");
  EXPECT_EQ(error_of_file(dir + "task-kind-array-aborts.json"),
            dir + "task-kind-array-aborts.json: scene.objects[0].kind: expected a string, found an array");
  EXPECT_EQ(error_of_file(dir + "task-object-50m-away-accepted.json"),
            dir +
                "task-object-50m-away-accepted.json: scene.objects[0].position: the box 'box' at (50, -0.1) m is not "
                "on the table (the table is x 0.2..1 m, y -0.6..0.6 m)");
  EXPECT_EQ(error_of_file(dir + "task-goal-15m-accepted.json"),
            dir +
                "task-goal-15m-accepted.json: goal.translation: moves the box to (0.5, 14.9) m, off the table (the "
                "table is x 0.2..1 m, y -0.6..0.6 m)");
}

TEST(TaskFiles, WrongTypesNameTheField) {
  EXPECT_EQ(error_of("[1, 2]"), "task.json: a task must be a JSON object");
  EXPECT_EQ(error_of(R"({"level": "MG"})"), "task.json: missing 'name'");
  EXPECT_EQ(error_of(R"({"name": 3})"), "task.json: name: expected a string, found a number");
  EXPECT_EQ(error_of(box_task(kBox, "[]")), "task.json: goal: expected an object, found an array");
  EXPECT_EQ(error_of(box_task(kBox, R"({"object": "box", "translation": [0, "a", 0]})")),
            "task.json: goal.translation[1]: expected a number, found a string");
  EXPECT_EQ(error_of(box_task(kBox, R"({"object": "box", "translation": [0, 1]})")),
            "task.json: goal.translation: expected an array of 3 numbers");
  EXPECT_EQ(error_of(box_task(kBox, R"({"object": "box", "yaw_deg": null})")),
            "task.json: goal.yaw_deg: expected a number, found null");
  EXPECT_EQ(error_of(box_task(kBox, kPush, R"(, "success": {"position_tolerance": true})")),
            "task.json: success.position_tolerance: expected a number, found a boolean");
  EXPECT_EQ(error_of(box_task(
                R"({"name": "box", "kind": "box", "position": [0.5, -0.1], "size": [0.03, 0.03, 0.03], "color": {}})",
                kPush)),
            "task.json: scene.objects[0].color: expected an array of 3 numbers");
  EXPECT_EQ(error_of(R"({"name": "t", "level": "MG", "scene": {"objects": {}}})"),
            "task.json: scene.objects: must be a non-empty array");
}

TEST(TaskFiles, ScenesAndGoalsOutsideTheRobotsWorldAreRefusedWithTheLimit) {
  // Beside the table, behind the camera, the gripper outside the workspace, an unusable camera.
  EXPECT_EQ(error_of(box_task(R"({"name": "box", "kind": "box", "position": [0.5, 0.7], "size": [0.03, 0.03, 0.03]})",
                              kPush)),
            "task.json: scene.objects[0].position: the box 'box' at (0.5, 0.7) m is not on the table (the table is x "
            "0.2..1 m, y -0.6..0.6 m)");
  EXPECT_EQ(error_of(box_task(R"({"name": "box", "kind": "box", "position": [0.25, -0.5], "size": [0.03, 0.03, 0.03]})",
                              kPush)),
            "task.json: scene.objects[0].position: the box 'box' at (0.25, -0.5) m is outside the camera's view");
  EXPECT_NE(error_of(R"({"name": "t", "level": "MG", "scene": {"objects": [)" + kBox +
                     R"(], "gripper_start": [0.3, 0, 2]}, "goal": )" + kPush + "}")
                .find("task.json: scene.gripper_start: outside the robot's workspace"),
            std::string::npos);
  EXPECT_EQ(error_of(R"({"name": "t", "level": "MG", "scene": {"objects": [)" + kBox +
                     R"(], "camera": {"fovy_deg": 170}}, "goal": )" + kPush + "}"),
            "task.json: scene.camera.fovy_deg: 170.000000 outside 10..120");
  EXPECT_EQ(
      error_of(R"({"name": "t", "level": "MG", "scene": {"objects": [)" + kBox +
               R"(], "camera": {"position": [0.6, 0, 0.06], "target": [0.62, 0.02, 0.06]}}, "goal": )" + kPush + "}"),
      "task.json: scene.camera.target: less than 5 cm from the camera's position");
  // Goals: lifted, out of view, turned more than half a turn; tolerances that are not positive.
  EXPECT_EQ(error_of(box_task(kBox, R"({"object": "box", "translation": [0, 0, 0.5]})")),
            "task.json: goal.translation: lifts the object 0.500000 m (at most 0.3 m)");
  EXPECT_EQ(error_of(box_task(kBox, R"({"object": "box", "translation": [-0.25, -0.35, 0]})")),
            "task.json: goal.translation: moves the box to (0.25, -0.45) m, outside the camera's view");
  EXPECT_EQ(error_of(box_task(kBox, R"({"object": "box", "yaw_deg": 200})")),
            "task.json: goal.yaw_deg: outside -180..180");
  EXPECT_EQ(error_of(box_task(kBox, kPush, R"(, "success": {"position_tolerance": 0})")),
            "task.json: success.position_tolerance: 0.000000 m outside (0, 0.5]");
  EXPECT_EQ(error_of(box_task(kBox, kPush, R"(, "success": {"rotation_tolerance_deg": -5})")),
            "task.json: success.rotation_tolerance_deg: -5.000000 outside (0, 180]");
  // The yaw-only tolerance of older task files is refused by name, not read as the whole rotation's.
  EXPECT_EQ(error_of(box_task(kBox, kPush, R"(, "success": {"yaw_tolerance_deg": 20})")),
            "task.json: success.yaw_tolerance_deg: renamed rotation_tolerance_deg: the whole rotation is judged (its "
            "angle on SO(3))");
  const std::string drawer =
      R"({"name": "d", "kind": "drawer", "position": [0.72, -0.05], "size": [0.12, 0.15, 0.08]})";
  EXPECT_EQ(error_of(box_task(drawer, R"({"object": "d", "joint": 0.3})")),
            "task.json: goal.joint: joint goal 0.300000 outside 0..0.250000 m");
  EXPECT_EQ(error_of(box_task(drawer, R"({"object": "d", "joint": 0.1})", R"(, "success": {"joint_tolerance": -1})")),
            "task.json: success.joint_tolerance: -1.000000 outside (0, 0.250000]");
  EXPECT_EQ(error_of(box_task(drawer, R"({"object": "d"})")), "task.json: goal: a drawer goal needs 'joint'");
}
