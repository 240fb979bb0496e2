// The settings of plan_from_tracks (plan_from_tracks.hpp) in a light header: a robot stack's configuration can hold
// them without compiling the solvers (Eigen eigensolvers, Ceres, CGAL) in every translation unit.
#pragma once

#include <track2act/geometry/options.hpp>
#include <track2act/policy/open_loop_plan.hpp>

namespace t2a::policy {

struct TrackPlannerOptions {
  geometry::RigidTransformOptions rigid;
  bool smooth = true;  // smooth the motions jointly (Ceres) before planning
  geometry::SmoothingOptions smoothing;
  geometry::OutlierRemovalOptions outliers;
  PlanOptions plan;
  DensifyOptions densify;
};

}  // namespace t2a::policy
