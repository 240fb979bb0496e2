// track2act geometry: camera, SE(3), P3P, RANSAC, PnP, depth back-projection, rigid transforms from tracks (Algorithm
// 1), trajectories. Eigen only: no Ceres, no CGAL (those are in motion.hpp).
#pragma once

#include <track2act/geometry/camera.hpp>
#include <track2act/geometry/depth.hpp>
#include <track2act/geometry/options.hpp>
#include <track2act/geometry/p3p.hpp>
#include <track2act/geometry/planar_motion.hpp>
#include <track2act/geometry/pnp.hpp>
#include <track2act/geometry/pnp_linear.hpp>
#include <track2act/geometry/pnp_refine.hpp>
#include <track2act/geometry/ransac.hpp>
#include <track2act/geometry/rigid_transforms.hpp>
#include <track2act/geometry/robust_loss.hpp>
#include <track2act/geometry/se3.hpp>
#include <track2act/geometry/support_plane.hpp>
#include <track2act/geometry/trajectory.hpp>
