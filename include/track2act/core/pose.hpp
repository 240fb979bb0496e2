// t2a::Pose: a rigid transform as Eigen users hold it (Eigen::Isometry3d), the type of the robot interface, the
// plan and the executor. geometry::Se3d is the estimators' type (tangent space, exp / log); Se3::isometry() and
// Se3::from_isometry() convert.
#pragma once

#include <Eigen/Geometry>

#include <cmath>

namespace t2a {

using Pose = Eigen::Isometry3d;

// Whether `pose` is a finite rigid transform: its rotation orthonormal (to `tolerance`) and not a reflection, its
// last row (0, 0, 0, 1).
inline bool is_rigid(const Pose& pose, double tolerance = 1e-6) {
  if (!pose.matrix().allFinite()) return false;
  const Eigen::Matrix3d r = pose.linear();
  return (r.transpose() * r).isIdentity(tolerance) && std::abs(r.determinant() - 1.0) < tolerance &&
         pose.matrix().row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1));
}

}  // namespace t2a
