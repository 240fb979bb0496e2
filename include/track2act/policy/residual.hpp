// Residual actions and their composition with the open-loop plan (docs/design.md §4):
//   â_t = ā_t ⊕ Δa_t : translation adds (base frame), rotation composes on SO(3) as R̂ = exp(Δω) · R̄ (Δω in the
//   base frame), the gripper opening adds and is clamped to 0..1.
// The policy's plan tokens encode a plan step as 10 numbers: translation (3, m, base frame), the 6D rotation of
// Zhou et al. (the first two columns of R, column-major: R00 R10 R20 R01 R11 R21) and the gripper opening.
// Receding horizon: at control step t the policy sees the plan window ā_{t..t+h-1} (padded with the last plan
// step past the end), predicts h actions, and the executor carries out only the first.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/geometry/se3.hpp>
#include <track2act/policy/open_loop_plan.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <string>
#include <utility>
#include <vector>

namespace t2a::policy {

// One output of the policy network: a residual (or, in the "actions" mode, an absolute action).
struct ActionDelta {
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();  // m, base frame
  Eigen::Vector3d rotation = Eigen::Vector3d::Zero();     // rotation vector, rad, base frame
  double gripper = 0.0;                                   // opening fraction

  static constexpr int kSize = 7;  // translation, rotation vector, gripper
  bool is_zero() const { return translation.isZero(0.0) && rotation.isZero(0.0) && gripper == 0.0; }
  bool all_finite() const { return translation.allFinite() && rotation.allFinite() && std::isfinite(gripper); }
};

// How the policy's outputs are used.
enum class ControlMode {
  kOpenLoop,  // the plan as it is; the policy is not run
  kResidual,  // â = ā ⊕ Δa
  kActions,   // the paper's ablation: the network predicts the absolute pose and gripper itself
};

inline const char* to_string(ControlMode m) {
  switch (m) {
    case ControlMode::kOpenLoop: return "open-loop";
    case ControlMode::kResidual: return "residual";
    case ControlMode::kActions: return "actions";
  }
  return "?";
}

inline ControlMode control_mode_from_string(const std::string& s) {
  if (s == "open-loop" || s == "open_loop") return ControlMode::kOpenLoop;
  if (s == "residual") return ControlMode::kResidual;
  if (s == "actions") return ControlMode::kActions;
  throw InvalidArgument("unknown control mode '" + s + "' (expected open-loop, residual or actions)");
}

// A trust region around the plan for the residual mode: in each phase of the plan a residual translation longer
// than its limit (m) is shortened to it, direction kept; rotation and gripper are not limited. Infinity: no limit.
// A policy a few millimetres off can spoil a tight grasp that the plan had right (docs/design.md §4); limits on the
// approach and the grasp alone keep the plan's grasp where it is exact and leave the policy the move.
struct ResidualLimits {
  static constexpr double kNone = std::numeric_limits<double>::infinity();
  double pre_grasp = kNone;
  double grasp = kNone;
  double move = kNone;

  double translation(PlanPhase phase) const {
    switch (phase) {
      case PlanPhase::kPreGrasp: return pre_grasp;
      case PlanPhase::kGrasp: return grasp;
      case PlanPhase::kMove: return move;
    }
    return kNone;
  }
  bool any() const { return pre_grasp < kNone || grasp < kNone || move < kNone; }
  void validate() const {
    for (const auto& [name, v] :
         {std::pair<const char*, double>{"pre_grasp", pre_grasp}, {"grasp", grasp}, {"move", move}}) {
      if (!(v > 0.0)) {  // infinity is allowed (no limit), NaN and non-positive values are not
        throw InvalidArgument(std::string("ResidualLimits: ") + name + " must be positive metres or infinity (got " +
                              std::to_string(v) + ")");
      }
    }
  }
};

// ResidualLimits from centimetres as a command line gives them: "X" for every phase or "X,Y,Z" for pre-grasp, grasp
// and move, each in (0, 100] or "none" (no limit). "0.2,0.2,0.5" is the main job's setting.
inline ResidualLimits parse_residual_limits_cm(const std::string& text) {
  const auto bad = [&text] {
    return InvalidArgument(
        "residual limits must be X or X,Y,Z (pre-grasp, grasp, move), each centimetres in (0, 100] or none, got '" +
        text + "'");
  };
  std::vector<double> metres;
  size_t from = 0;
  while (from <= text.size()) {
    const size_t comma = std::min(text.find(',', from), text.size());
    const std::string item = text.substr(from, comma - from);
    if (item == "none") {
      metres.push_back(ResidualLimits::kNone);
    } else {
      char* end = nullptr;
      const double cm = std::strtod(item.c_str(), &end);
      if (item.empty() || *end != '\0' || !(cm > 0.0 && cm <= 100.0)) throw bad();
      metres.push_back(cm / 100.0);
    }
    from = comma + 1;
  }
  if (metres.size() == 1) metres.assign(3, metres[0]);
  if (metres.size() != 3) throw bad();
  return {metres[0], metres[1], metres[2]};
}

// Shortens `delta`'s translation to `max_norm` (m) where it is longer, keeping its direction; rotation and gripper
// stay. Returns whether it shortened it. An infinite max_norm changes nothing.
inline bool limit_translation(ActionDelta& delta, double max_norm) {
  if (!(max_norm > 0.0)) throw InvalidArgument("limit_translation: max_norm must be positive (or infinity)");
  const double norm = delta.translation.norm();
  if (!(norm > max_norm)) return false;
  delta.translation *= max_norm / norm;
  return true;
}

// â = ā ⊕ Δa. The phase of the planned step is kept.
inline PlanStep compose(const PlanStep& planned, const ActionDelta& delta) {
  if (!delta.all_finite()) throw InvalidArgument("compose: the residual action is not finite");
  PlanStep out = planned;
  out.ee_in_base.translation() = planned.ee_in_base.translation() + delta.translation;
  out.ee_in_base.linear() = geometry::so3_exp(delta.rotation) * planned.ee_in_base.linear();
  out.gripper_opening = std::clamp(planned.gripper_opening + delta.gripper, 0.0, 1.0);
  return out;
}

// The inverse of compose (for building training targets): Δa such that compose(planned, Δa) == target, up to the
// gripper clamp.
inline ActionDelta residual_between(const PlanStep& planned, const PlanStep& target) {
  ActionDelta d;
  d.translation = target.ee_in_base.translation() - planned.ee_in_base.translation();
  const Eigen::Matrix3d dR = target.ee_in_base.linear() * planned.ee_in_base.linear().transpose();
  d.rotation = geometry::so3_log(dR);
  d.gripper = target.gripper_opening - planned.gripper_opening;
  return d;
}

// The "actions" mode: the network's output read as an absolute pose (translation, rotation vector) and opening.
inline PlanStep absolute_action(const ActionDelta& action, PlanPhase phase = PlanPhase::kMove) {
  if (!action.all_finite()) throw InvalidArgument("absolute_action: the action is not finite");
  PlanStep out;
  out.ee_in_base = Pose::Identity();
  out.ee_in_base.translation() = action.translation;
  out.ee_in_base.linear() = geometry::so3_exp(action.rotation);
  out.gripper_opening = std::clamp(action.gripper, 0.0, 1.0);
  out.phase = phase;
  return out;
}

// The action that absolute_action() turns back into `step` (for building "actions" training targets).
inline ActionDelta action_of(const PlanStep& step) {
  ActionDelta a;
  a.translation = step.ee_in_base.translation();
  a.rotation = geometry::so3_log(Eigen::Matrix3d(step.ee_in_base.linear()));
  a.gripper = step.gripper_opening;
  return a;
}

using PlanToken = Eigen::Matrix<float, 10, 1>;

// translation (3), 6D rotation (first two columns of R, column-major), gripper opening.
inline PlanToken plan_token(const PlanStep& step) {
  PlanToken tok;
  const Eigen::Matrix3d R = step.ee_in_base.linear();
  const Eigen::Vector3d p = step.ee_in_base.translation();
  tok << static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()),     //
      static_cast<float>(R(0, 0)), static_cast<float>(R(1, 0)), static_cast<float>(R(2, 0)),  //
      static_cast<float>(R(0, 1)), static_cast<float>(R(1, 1)), static_cast<float>(R(2, 1)),  //
      static_cast<float>(step.gripper_opening);
  return tok;
}

// The rotation of a 6D encoding (Gram-Schmidt on the two columns; the third is their cross product).
inline Eigen::Matrix3d rotation_from_6d(const Eigen::Matrix<double, 6, 1>& r6) {
  const Eigen::Vector3d a = r6.head<3>(), b = r6.tail<3>();
  if (!(a.norm() > 1e-12)) throw InvalidArgument("rotation_from_6d: the first column is zero");
  const Eigen::Vector3d c0 = a.normalized();
  const Eigen::Vector3d b_perp = b - c0.dot(b) * c0;
  if (!(b_perp.norm() > 1e-12)) throw InvalidArgument("rotation_from_6d: the two columns are parallel");
  const Eigen::Vector3d c1 = b_perp.normalized();
  Eigen::Matrix3d R;
  R.col(0) = c0;
  R.col(1) = c1;
  R.col(2) = c0.cross(c1);
  return R;
}

// The plan window ā_{t..t+h-1}, padded with the plan's last step past its end.
inline std::vector<PlanStep> plan_window(const std::vector<PlanStep>& plan, int t, int h) {
  if (plan.empty()) throw InvalidArgument("plan_window: empty plan");
  if (t < 0 || h <= 0) throw InvalidArgument("plan_window: need t >= 0 and h > 0");
  std::vector<PlanStep> window;
  window.reserve(static_cast<size_t>(h));
  for (int k = 0; k < h; ++k) {
    const size_t i = std::min(static_cast<size_t>(t) + static_cast<size_t>(k), plan.size() - 1);
    window.push_back(plan[i]);
  }
  return window;
}

}  // namespace t2a::policy
