// From predicted tracks to an executable open-loop plan (docs/design.md §1, the middle of the pipeline):
//   tracks + depth + K  -> rigid object motions T_t (Algorithm 1, robust PnP)
//                       -> smoothed on SE(3) (Ceres)
//   object points       -> outliers removed (CGAL), centroid = the grasp point
//   e0, T_t, centre     -> waypoints (pre-grasp, grasp, close, a_t = T_t . e1)
//                       -> one pose per control step (densify_plan), ready for the executor.
// This header pulls in Ceres and CGAL (through trajectory_smoothing.hpp and point_cloud.hpp); the stages
// themselves stay usable alone from their own, lighter headers.
#pragma once

#include <track2act/core/image.hpp>
#include <track2act/core/tracks.hpp>
#include <track2act/geometry/camera.hpp>
#include <track2act/geometry/point_cloud.hpp>
#include <track2act/geometry/rigid_transforms.hpp>
#include <track2act/geometry/trajectory_smoothing.hpp>
#include <track2act/policy/open_loop_plan.hpp>
#include <track2act/policy/track_planner_options.hpp>

#include <string>
#include <vector>

namespace t2a::policy {

struct TrackPlan {
  bool ok = false;
  std::string message;                  // why planning failed, or a note (e.g. "partial: ...")
  geometry::RigidTransforms rigid;      // Algorithm 1's output
  std::vector<geometry::Se3d> motions;  // T_t used for the plan (smoothed when asked), camera frame
  Eigen::Vector3d object_centre_in_camera = Eigen::Vector3d::Zero();
  std::vector<PlanStep> waypoints;  // open_loop_plan
  std::vector<PlanStep> steps;      // one per control step, from e0 (densify_plan)
};

// `tracks` in pixels of `depth` (metres, same image), `e0_in_base` and `e0_opening` the end effector now.
template <class DepthT>
TrackPlan plan_from_tracks(const Tracks& tracks, const io::BasicImage<DepthT>& depth,
                           const geometry::PinholeCamera& camera, const Pose& camera_to_base, const Pose& e0_in_base,
                           double e0_opening, const TrackPlannerOptions& options = {}) {
  TrackPlan out;
  out.rigid = geometry::rigid_transforms_from_tracks(tracks, depth, camera, options.rigid);
  const auto status = out.rigid.status;
  if (status != geometry::RigidTransformStatus::kSuccess && status != geometry::RigidTransformStatus::kPartial) {
    out.message = std::string("no object motion from the tracks: ") + geometry::to_string(status) +
                  (out.rigid.message.empty() ? "" : " (" + out.rigid.message + ")");
    return out;
  }
  if (status == geometry::RigidTransformStatus::kPartial) out.message = "partial: " + out.rigid.message;
  out.motions = out.rigid.poses();
  if (options.smooth) {
    const auto smoothed = geometry::smooth_rigid_transforms(out.rigid, tracks, camera, options.smoothing);
    if (smoothed.converged) out.motions = smoothed.poses;
  }
  const auto cleaned = geometry::remove_statistical_outliers(out.rigid.object_points_3d, options.outliers);
  if (cleaned.inliers.empty()) {
    out.message = "the object has no 3D points left after outlier removal";
    return out;
  }
  out.object_centre_in_camera = geometry::centroid(cleaned.inliers);
  out.waypoints = open_loop_plan(out.motions, camera_to_base, e0_in_base, out.object_centre_in_camera, options.plan);
  out.steps = densify_plan(out.waypoints, e0_in_base, e0_opening, options.densify);
  out.ok = true;
  return out;
}

}  // namespace t2a::policy
