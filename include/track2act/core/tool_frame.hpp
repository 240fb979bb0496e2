// t2a::ToolFrame: where a robot's tool acts, in its end-effector frame. Robots name different frames "the end
// effector": the simulated gripper's approaches along its z axis, Spot's `hand` frame along its x axis. The planner
// (the grasp and the pre-grasp), the residual composition and SafeRobot's workspace all go through the tool frame,
// so that one plan means the same motion of the fingers on every robot.
//   origin: the tool point, where the jaws close (the point that is put at the object's grasp centre);
//   z axis: the approach direction (the gripper moves along +z to reach the object);
//   y axis: the direction in which the jaws close.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/pose.hpp>

#include <Eigen/Geometry>

#include <cmath>
#include <cstdlib>
#include <string>

namespace t2a {

struct ToolFrame {
  Pose tool_in_ee = Pose::Identity();  // maps tool-frame points to the end-effector frame

  // A gripper that approaches along its end-effector z axis and closes along y, its tool point `reach` m along z
  // (the simulated gripper's convention).
  static ToolFrame approach_along_z(double reach) {
    ToolFrame t;
    t.tool_in_ee.translation() = Eigen::Vector3d(0.0, 0.0, reach);
    t.validate();
    return t;
  }

  // A gripper that approaches along its end-effector x axis and closes along z, its tool point `reach` m along x:
  // Spot's `hand` frame (x out of the gripper along the wrist's last axis, the jaw opening about y).
  static ToolFrame approach_along_x(double reach) {
    ToolFrame t;
    Eigen::Matrix3d axes;  // columns: the tool's x, y (closing), z (approach) in the end-effector frame
    axes.col(0) = Eigen::Vector3d::UnitY();
    axes.col(1) = Eigen::Vector3d::UnitZ();
    axes.col(2) = Eigen::Vector3d::UnitX();
    t.tool_in_ee.linear() = axes;
    t.tool_in_ee.translation() = Eigen::Vector3d(reach, 0.0, 0.0);
    t.validate();
    return t;
  }

  Eigen::Vector3d point() const { return tool_in_ee.translation(); }            // end-effector frame, m
  Eigen::Vector3d approach_axis() const { return tool_in_ee.linear().col(2); }  // end-effector frame, unit
  Eigen::Vector3d closing_axis() const { return tool_in_ee.linear().col(1); }   // end-effector frame, unit

  // The tool's pose for an end-effector pose, and the end-effector pose that puts the tool at `tool_in_base`.
  Pose tool_pose(const Pose& ee_in_base) const { return ee_in_base * tool_in_ee; }
  Pose ee_pose(const Pose& tool_in_base) const { return tool_in_base * tool_in_ee.inverse(); }

  // The end-effector pose that leaves the tool point and approach axis where `ee_in_base` puts them, turned half a
  // turn about the approach axis: the jaws exchanged, which for a parallel-jaw gripper is the same grasp. (A wrist
  // whose roll is limited may reach one and not the other.)
  Pose half_turned(const Pose& ee_in_base) const { return ee_in_base * half_turn(); }
  // That turn in the end-effector frame (its own inverse): half_turned(ee) = ee * half_turn().
  Pose half_turn() const {
    Pose turn = Pose::Identity();
    turn.linear() = Eigen::Matrix3d(Eigen::AngleAxisd(3.14159265358979323846, Eigen::Vector3d::UnitZ()));
    return tool_in_ee * turn * tool_in_ee.inverse();
  }

  // A finite rigid transform whose tool point lies within 1 m of the end-effector frame's origin; InvalidArgument
  // naming what is wrong otherwise.
  void validate() const {
    if (!tool_in_ee.matrix().allFinite()) throw InvalidArgument("ToolFrame: tool_in_ee is not finite");
    const Eigen::Matrix3d R = tool_in_ee.linear();
    if (!(R.transpose() * R).isIdentity(1e-9) || !(std::abs(R.determinant() - 1.0) < 1e-9)) {
      throw InvalidArgument("ToolFrame: tool_in_ee's rotation is not a rotation (orthonormal, determinant 1)");
    }
    if (!(point().norm() <= 1.0)) {
      throw InvalidArgument("ToolFrame: the tool point is " + std::to_string(point().norm()) +
                            " m from the end-effector frame; at most 1 m");
    }
    if (!tool_in_ee.matrix().row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1))) {
      throw InvalidArgument("ToolFrame: tool_in_ee's last row is not (0, 0, 0, 1)");
    }
  }
};

// A tool frame as a policy's metadata names it: "approach_along_z R" or "approach_along_x R" (R in metres, as the
// factories take it). InvalidArgument naming the text otherwise.
inline ToolFrame parse_tool_frame(const std::string& text) {
  const auto bad = [&text](const std::string& why) {
    return InvalidArgument("tool frame '" + text + "': " + why +
                           " (expected \"approach_along_z R\" or \"approach_along_x R\", R in metres)");
  };
  const std::size_t space = text.find(' ');
  if (space == std::string::npos) throw bad("no reach");
  const std::string name = text.substr(0, space), number = text.substr(space + 1);
  char* end = nullptr;
  const double reach = std::strtod(number.c_str(), &end);
  if (number.empty() || *end != '\0' || !std::isfinite(reach)) throw bad("the reach is not a number");
  if (name != "approach_along_z" && name != "approach_along_x") throw bad("unknown convention '" + name + "'");
  try {
    return name == "approach_along_z" ? ToolFrame::approach_along_z(reach) : ToolFrame::approach_along_x(reach);
  } catch (const InvalidArgument& e) {
    throw bad(e.what());
  }
}

// Two robots' end-effector poses that put their tools at the same pose differ by this: ee_to = ee_from * offset. It
// maps a robot's poses into the end-effector frame that a policy was trained with, and back (its inverse).
inline Pose end_effector_offset(const ToolFrame& from, const ToolFrame& to) {
  return from.tool_in_ee * to.tool_in_ee.inverse();
}

}  // namespace t2a
