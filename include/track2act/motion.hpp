// track2act motion: geometry.hpp plus SE(3) trajectory smoothing (Ceres) and object point clouds (CGAL).
#pragma once

#include <track2act/geometry.hpp>
#include <track2act/geometry/ceres_se3.hpp>
#include <track2act/geometry/point_cloud.hpp>
#include <track2act/geometry/trajectory_smoothing.hpp>
