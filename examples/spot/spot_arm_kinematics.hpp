// Spot's arm (SpotArm) as a kinematic chain: forward kinematics and closed-form inverse kinematics within its joint
// limits, in Spot's body frame. Needs only Eigen (no SDK), so that the emulator moves its arm by it and a user can
// ask, before sending a pose, whether the arm can take it.
//
// The chain (the public Spot URDF): the shoulder at (0.292, 0, 0.188) in the body frame; sh0 about z, sh1 about y at
// the same point; el0 about y 0.3385 m along the upper arm's x; el1 about x at (0.4033, 0, 0.075) from el0; wr0 about
// y and wr1 about x at el1's origin. At zero angles every link frame is aligned with the body. el1, wr0 and wr1 meet
// in one point (the wrist centre, arm_link_wr1's origin), so the wrist centre fixes sh0, sh1 and el0, and the hand's
// orientation the three wrist angles (an x-y-x Euler decomposition). Spot's `hand` frame is arm_link_wr1 moved
// 0.19557 m along its x axis (the default wrist_tform_tool): x out of the gripper (the approach), z the direction the
// jaw closes.
#pragma once

#include <Eigen/Geometry>

#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <string>

namespace t2a::spot {

struct SpotArmJoints {
  // sh0, sh1, el0, el1, wr0, wr1 (rad)
  std::array<double, 6> q{};
  double& operator[](size_t i) { return q[i]; }
  double operator[](size_t i) const { return q[i]; }
};

struct SpotArmKinematics {
  static constexpr double kPi = 3.14159265358979323846;
  static constexpr std::array<const char*, 6> kNames = {"arm0.sh0", "arm0.sh1", "arm0.el0",
                                                        "arm0.el1", "arm0.wr0", "arm0.wr1"};
  static constexpr std::array<double, 6> kLower = {-2.61799, -3.14159, 0.0, -2.79253, -1.8326, -2.87979};
  static constexpr std::array<double, 6> kUpper = {3.14159, 0.523599, 3.14159, 2.79253, 1.8326, 2.87979};
  static constexpr double kUpperArm = 0.3385;                     // sh1 -> el0, along x
  static constexpr double kForearmX = 0.4033, kForearmZ = 0.075;  // el0 -> el1
  static constexpr double kHandReach = 0.19557;                   // arm_link_wr1 -> hand, along x

  static Eigen::Vector3d shoulder() { return {0.292, 0.0, 0.188}; }
  static Eigen::Isometry3d wrist_to_hand() {
    Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
    t.translation() = Eigen::Vector3d(kHandReach, 0.0, 0.0);
    return t;
  }

  static bool within_limits(const SpotArmJoints& j, double margin = 0.0) {
    for (size_t i = 0; i < 6; ++i) {
      if (!(j[i] >= kLower[i] - margin && j[i] <= kUpper[i] + margin)) return false;
    }
    return true;
  }

  // arm_link_wr1 in the body frame.
  static Eigen::Isometry3d wrist_in_body(const SpotArmJoints& j) {
    using Eigen::AngleAxisd;
    using Eigen::Vector3d;
    const auto rot = [](double a, const Vector3d& axis) { return Eigen::Matrix3d(AngleAxisd(a, axis)); };
    const Eigen::Matrix3d r_upper = rot(j[0], Vector3d::UnitZ()) * rot(j[1], Vector3d::UnitY());
    const Eigen::Matrix3d r_fore = r_upper * rot(j[2], Vector3d::UnitY());
    Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
    t.translation() = shoulder() + r_upper * Vector3d(kUpperArm, 0, 0) + r_fore * Vector3d(kForearmX, 0, kForearmZ);
    t.linear() = r_fore * rot(j[3], Vector3d::UnitX()) * rot(j[4], Vector3d::UnitY()) * rot(j[5], Vector3d::UnitX());
    return t;
  }

  // Spot's `hand` frame in the body frame.
  static Eigen::Isometry3d hand_in_body(const SpotArmJoints& j) { return wrist_in_body(j) * wrist_to_hand(); }

  struct Solution {
    std::optional<SpotArmJoints> joints;  // within the joint limits; nearest to the seed of all solutions
    std::string why_not;                  // when none: out of reach, or which joint's limit
  };

  // The joint angles that put the hand at `hand` (body frame), of the up to eight closed-form solutions the one
  // within the limits nearest to `seed` (the current angles: no flips between neighbouring poses). `margin` (rad)
  // narrows every joint's range on both sides (room for corrections around a planned pose).
  static Solution inverse(const Eigen::Isometry3d& hand, const SpotArmJoints& seed, double margin = 0.0) {
    Solution out;
    if (!hand.matrix().allFinite()) {
      out.why_not = "the pose is not finite";
      return out;
    }
    const Eigen::Isometry3d wrist = hand * wrist_to_hand().inverse();
    const Eigen::Vector3d d = wrist.translation() - shoulder();
    const double l2 = std::hypot(kForearmX, kForearmZ), phi = std::atan2(kForearmZ, kForearmX);
    const double r_xy = std::hypot(d.x(), d.y());
    const double reach2 = r_xy * r_xy + d.z() * d.z();
    const double c = (reach2 - kUpperArm * kUpperArm - l2 * l2) / (2.0 * kUpperArm * l2);
    if (c > 1.0 || c < -1.0) {
      out.why_not = "the wrist centre is " + std::to_string(std::sqrt(reach2)) +
                    " m from the shoulder (the arm reaches " + std::to_string(std::abs(kUpperArm - l2)) + ".." +
                    std::to_string(kUpperArm + l2) + " m)";
      return out;
    }
    double best = std::numeric_limits<double>::infinity();
    std::string limit;
    for (int turn = 0; turn < 2; ++turn) {  // sh0 towards the wrist, or away with the arm folded back over
      const double sh0 = std::atan2(d.y(), d.x()) + (turn ? kPi : 0.0);
      const double r = turn ? -r_xy : r_xy;
      for (int elbow = 0; elbow < 2; ++elbow) {
        const double el0 = phi + (elbow ? -1.0 : 1.0) * std::acos(c);
        // In the arm's plane a point (x, z) at angle a reads (cos a, -sin a) (positive about y tilts x down).
        const double k = el0 - phi;
        const double sh1 = std::atan2(-d.z(), r) - std::atan2(l2 * std::sin(k), kUpperArm + l2 * std::cos(k));
        const Eigen::Matrix3d r_fore = Eigen::Matrix3d(Eigen::AngleAxisd(sh0, Eigen::Vector3d::UnitZ()) *
                                                       Eigen::AngleAxisd(sh1 + el0, Eigen::Vector3d::UnitY()));
        const Eigen::Matrix3d m = r_fore.transpose() * wrist.linear();  // = Rx(el1) Ry(wr0) Rx(wr1)
        const double wr0_abs = std::acos(std::clamp(m(0, 0), -1.0, 1.0));
        for (int flip = 0; flip < 2; ++flip) {
          SpotArmJoints j;
          j[0] = sh0, j[1] = sh1, j[2] = el0;
          if (std::sin(wr0_abs) < 1e-9) {
            // The wrist straight: only el1 + wr1 (or el1 - wr1) is fixed; keep the seed's el1.
            j[3] = seed[3];
            j[4] = flip ? -wr0_abs : wr0_abs;
            const double sum = std::atan2(m(2, 1), m(1, 1));
            j[5] = m(0, 0) > 0 ? sum - j[3] : j[3] - sum;
          } else {
            const double s = flip ? -1.0 : 1.0;
            j[4] = s * wr0_abs;
            j[3] = std::atan2(s * m(1, 0), -s * m(2, 0));
            j[5] = std::atan2(s * m(0, 1), s * m(0, 2));
          }
          for (size_t i = 0; i < 6; ++i) j[i] = nearest_turn(j[i], seed[i], kLower[i], kUpper[i]);
          if (!within_limits(j, 1e-9 - margin)) {
            if (limit.empty()) limit = first_limit(j, margin);
            continue;
          }
          double dist = 0.0;
          for (size_t i = 0; i < 6; ++i) dist += (j[i] - seed[i]) * (j[i] - seed[i]);
          if (dist < best) best = dist, out.joints = j;
        }
      }
    }
    if (!out.joints) out.why_not = "no solution within the joint limits (" + limit + ")";
    return out;
  }

 private:
  // `a` moved by whole turns to the one nearest `seed` within [lo, hi] (itself when none is).
  static double nearest_turn(double a, double seed, double lo, double hi) {
    double best = a, best_d = std::numeric_limits<double>::infinity();
    for (int k = -2; k <= 2; ++k) {
      const double v = a + 2.0 * kPi * k;
      if (v < lo - 1e-9 || v > hi + 1e-9) continue;
      if (std::abs(v - seed) < best_d) best = v, best_d = std::abs(v - seed);
    }
    return best;
  }

  static std::string first_limit(const SpotArmJoints& j, double margin) {
    for (size_t i = 0; i < 6; ++i) {
      if (j[i] < kLower[i] + margin || j[i] > kUpper[i] - margin) {
        return std::string(kNames[i]) + " would be " + std::to_string(j[i]) + " rad, limits " +
               std::to_string(kLower[i]) + ".." + std::to_string(kUpper[i]) +
               (margin > 0.0 ? " less a margin of " + std::to_string(margin) : std::string());
      }
    }
    return "";
  }
};

}  // namespace t2a::spot
