// t2a::Pose: a rigid transform as Eigen users hold it (Eigen::Isometry3d), the type of the robot interface, the
// plan and the executor. geometry::Se3d is the estimators' type (tangent space, exp / log); Se3::isometry() and
// Se3::from_isometry() convert.
#pragma once

#include <Eigen/Geometry>

namespace t2a {

using Pose = Eigen::Isometry3d;

}  // namespace t2a
