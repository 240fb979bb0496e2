// A pose as a command-line value, "x,y,z,qw,qx,qy,qz" (metres, a unit quaternion): t2a-spot's --capture-pose and
// --corrector-base, which t2a-spot-emulator prints for its scene.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/pose.hpp>

#include <Eigen/Geometry>

#include <array>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>

namespace t2a::spot {

// Throws InvalidArgument naming `flag` for anything but seven finite numbers whose last four are a unit quaternion
// (to 1e-3; it is normalised).
inline Pose parse_pose_flag(const std::string& flag, const std::string& text) {
  std::array<double, 7> v{};
  std::istringstream in(text);
  for (size_t i = 0; i < v.size(); ++i) {
    if (i > 0 && in.get() != ',') throw InvalidArgument(flag + " '" + text + "': need x,y,z,qw,qx,qy,qz");
    if (!(in >> v[i]) || !std::isfinite(v[i])) throw InvalidArgument(flag + " '" + text + "': need x,y,z,qw,qx,qy,qz");
  }
  if (in.peek() != std::char_traits<char>::eof()) throw InvalidArgument(flag + " '" + text + "': need seven numbers");
  const Eigen::Quaterniond q(v[3], v[4], v[5], v[6]);
  if (std::abs(q.norm() - 1.0) > 1e-3) {
    throw InvalidArgument(flag + " '" + text + "': the quaternion's norm is " + std::to_string(q.norm()) + ", not 1");
  }
  Pose p = Pose::Identity();
  p.linear() = q.normalized().toRotationMatrix();
  p.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
  return p;
}

// The flag's value for `pose`, the quaternion with qw >= 0; parse_pose_flag reads it back to 1e-6.
inline std::string pose_flag_text(const Pose& pose) {
  Eigen::Quaterniond q(pose.linear());
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  const Eigen::Vector3d t = pose.translation();
  char buf[160];
  std::snprintf(buf, sizeof buf, "%.6f,%.6f,%.6f,%.7f,%.7f,%.7f,%.7f", t.x(), t.y(), t.z(), q.w(), q.x(), q.y(), q.z());
  return buf;
}

}  // namespace t2a::spot
