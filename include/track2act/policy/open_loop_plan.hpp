// The open-loop plan: a grasp heuristic and end-effector targets that carry the grasp along the
// object's predicted motion. e1 keeps the initial end-effector orientation e0 and puts the robot's tool point
// (PlanOptions::tool, core/tool_frame.hpp) at the centre of the object's 3D points; the pre-grasp waits back
// along the tool's approach axis; then a_t = T_t . e1 for the object motions T_t (camera frame), expressed in the
// robot base frame:
//   a_t(base) = C T_t C^-1 e1(base),  C = camera_to_base.
// The gripper is open on the way to e1, closes at e1 and stays closed along the motion.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/pose.hpp>
#include <track2act/core/tool_frame.hpp>
#include <track2act/geometry/se3.hpp>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace t2a::policy {

using t2a::Pose;  // core/pose.hpp

struct PlanOptions {
  // The robot's tool in its end-effector frame (RobotInterface::tool_frame(); run_pipeline takes it from the robot).
  // The default puts the end-effector frame's origin at the object and approaches along its z axis.
  ToolFrame tool;
  double pre_grasp_offset = 0.08;  // m: a waypoint this far back along the tool's approach axis before e1 (0: none)
  // m: the object is carried this far above its predicted path, along the base's z axis (up): raised right after
  // the grasp, lowered onto the last motion's pose at the end (0: the paper's plan, which slides it). What a grasp
  // held by friction needs: dragged along the table, an object turns between the fingers.
  double carry_height = 0.0;
};

enum class PlanPhase { kPreGrasp, kGrasp, kMove };

inline const char* to_string(PlanPhase p) {
  switch (p) {
    case PlanPhase::kPreGrasp: return "pre_grasp";
    case PlanPhase::kGrasp: return "grasp";
    case PlanPhase::kMove: return "move";
  }
  return "?";
}

struct PlanStep {
  Pose ee_in_base = Pose::Identity();
  double gripper_opening = 1.0;  // 0 closed .. 1 open
  PlanPhase phase = PlanPhase::kMove;
};

// e1: the orientation of e0, with the tool point at `object_centre_in_base`.
inline Pose grasp_pose(const Pose& e0_in_base, const Eigen::Vector3d& object_centre_in_base,
                       const ToolFrame& tool = {}) {
  if (!e0_in_base.matrix().allFinite() || !object_centre_in_base.allFinite()) {
    throw InvalidArgument("grasp_pose: the end-effector pose and the object centre must be finite");
  }
  Pose e1 = e0_in_base;
  e1.translation() = object_centre_in_base - e0_in_base.linear() * tool.point();
  return e1;
}

// The tool's approach direction at end-effector pose `ee_in_base`, in the base frame.
inline Eigen::Vector3d approach_in_base(const Pose& ee_in_base, const ToolFrame& tool) {
  return ee_in_base.linear() * tool.approach_axis();
}

// The plan: [pre-grasp (open)], e1 (open), e1 (closed), then a_t for every motion after the first.
// `motions_in_camera[0]` should be the identity (Algorithm 1's T_0); it is the grasp itself.
inline std::vector<PlanStep> open_loop_plan(const std::vector<geometry::Se3d>& motions_in_camera,
                                            const Pose& camera_to_base, const Pose& e0_in_base,
                                            const Eigen::Vector3d& object_centre_in_camera,
                                            const PlanOptions& options = {}) {
  if (motions_in_camera.empty()) throw InvalidArgument("open_loop_plan: no object motions");
  for (size_t t = 0; t < motions_in_camera.size(); ++t) {
    if (!motions_in_camera[t].matrix().allFinite()) {
      throw InvalidArgument("open_loop_plan: object motion " + std::to_string(t) + " is not finite");
    }
  }
  if (!camera_to_base.matrix().allFinite()) throw InvalidArgument("open_loop_plan: camera_to_base is not finite");
  if (!(options.carry_height >= 0.0 && options.carry_height < 1.0)) {
    throw InvalidArgument("open_loop_plan: carry_height must be in [0, 1) m, not " +
                          std::to_string(options.carry_height));
  }
  options.tool.validate();
  const Pose e1 = grasp_pose(e0_in_base, camera_to_base * object_centre_in_camera, options.tool);
  std::vector<PlanStep> plan;
  if (options.pre_grasp_offset > 0.0) {
    Pose pre = e1;
    pre.translation() -= options.pre_grasp_offset * approach_in_base(e1, options.tool);
    plan.push_back({pre, 1.0, PlanPhase::kPreGrasp});
  }
  plan.push_back({e1, 1.0, PlanPhase::kGrasp});
  plan.push_back({e1, 0.0, PlanPhase::kGrasp});
  const Pose base_to_camera = camera_to_base.inverse();
  const bool carry = options.carry_height > 0.0 && motions_in_camera.size() > 1;
  auto raised = [&](Pose p) {
    p.translation().z() += options.carry_height;
    return p;
  };
  if (carry) plan.push_back({raised(e1), 0.0, PlanPhase::kMove});
  for (size_t t = 1; t < motions_in_camera.size(); ++t) {
    const Pose a = camera_to_base * motions_in_camera[t].isometry() * base_to_camera * e1;
    plan.push_back({carry ? raised(a) : a, 0.0, PlanPhase::kMove});
  }
  if (carry) {
    PlanStep last = plan.back();
    last.ee_in_base.translation().z() -= options.carry_height;
    plan.push_back(last);
  }
  return plan;
}

struct DensifyOptions {
  double max_translation = 0.03;  // m between consecutive control steps
  double max_rotation = 0.15;     // rad between consecutive control steps
  int grasp_dwell_steps = 3;      // extra steps holding still where the gripper changes (fingers need time)
};

// Time-parameterises a plan for a fixed control rate: one entry per control step, starting from the current
// end-effector pose `e0` (with its opening), consecutive entries at most max_translation / max_rotation apart
// (straight lines and slerps between the waypoints), and the waypoint where the gripper changes repeated
// grasp_dwell_steps times. Each entry keeps the phase and gripper opening of the waypoint it leads to.
inline std::vector<PlanStep> densify_plan(const std::vector<PlanStep>& waypoints, const Pose& e0, double e0_opening,
                                          const DensifyOptions& options = {}) {
  if (!(options.max_translation > 0.0) || !(options.max_rotation > 0.0) || options.grasp_dwell_steps < 0) {
    throw InvalidArgument("densify_plan: need positive step limits and a non-negative dwell");
  }
  if (!e0.matrix().allFinite()) throw InvalidArgument("densify_plan: the start pose is not finite");
  std::vector<PlanStep> out;
  Pose from = e0;
  double opening = e0_opening;
  for (const PlanStep& to : waypoints) {
    if (!to.ee_in_base.matrix().allFinite()) throw InvalidArgument("densify_plan: a waypoint is not finite");
    const Eigen::Quaterniond qa(from.linear()), qb(to.ee_in_base.linear());
    const double distance = (to.ee_in_base.translation() - from.translation()).norm();
    const double angle = qa.angularDistance(qb);
    const int n = std::max(
        1,
        static_cast<int>(std::ceil(std::max(distance / options.max_translation, angle / options.max_rotation) - 1e-9)));
    for (int k = 1; k <= n; ++k) {
      const double s = static_cast<double>(k) / n;
      PlanStep step = to;
      if (k < n) {
        step.ee_in_base.linear() = qa.slerp(s, qb).toRotationMatrix();
        step.ee_in_base.translation() = (1 - s) * from.translation() + s * to.ee_in_base.translation();
        step.gripper_opening = opening;  // the gripper changes only on arrival
      }
      out.push_back(step);
    }
    if (to.gripper_opening != opening) {
      for (int k = 0; k < options.grasp_dwell_steps; ++k) out.push_back(to);
    }
    from = to.ee_in_base;
    opening = to.gripper_opening;
  }
  return out;
}

}  // namespace t2a::policy
