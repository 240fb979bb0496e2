// The settings of plan_from_tracks (plan_from_tracks.hpp) in a light header: a robot stack's configuration can hold
// them without compiling the solvers (Eigen eigensolvers, Ceres, CGAL) in every translation unit.
#pragma once

#include <track2act/geometry/options.hpp>
#include <track2act/geometry/planar_motion.hpp>
#include <track2act/policy/open_loop_plan.hpp>

namespace t2a::policy {

struct TrackPlannerOptions {
  geometry::RigidTransformOptions rigid;
  bool smooth = true;  // smooth the motions jointly (Ceres) before planning
  geometry::SmoothingOptions smoothing;
  geometry::OutlierRemovalOptions outliers;
  // Objects that stay on a horizontal support (tabletop pushes and slides, drawers, doors): refit every motion as
  // a planar one (geometry/planar_motion.hpp: a turn about the vertical through the object's centre and a
  // horizontal shift) to the object's tracks. Off by default: Algorithm 1's full SE(3) motions.
  bool planar_motion = false;
  geometry::PlanarFitOptions planar;
  // With planar_motion the grasp centre leaves out the object's points within support_margin (m) of the support
  // plane, fitted to the depth of the points that do not move (geometry/support_plane.hpp): table points that a
  // track model moved along with the object. 0: the centroid of the whole group, as without planar_motion; negative
  // or not finite: refused (plan_from_tracks throws InvalidArgument).
  double support_margin = 0.01;
  geometry::SupportPlaneOptions support;
  PlanOptions plan;
  DensifyOptions densify;
};

}  // namespace t2a::policy
