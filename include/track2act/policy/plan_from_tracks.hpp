// From predicted tracks to an executable open-loop plan (docs/design.md §1, the middle of the pipeline):
//   tracks + depth + K  -> rigid object motions T_t (Algorithm 1, robust PnP)
//                       -> smoothed on SE(3) (Ceres)
//                       -> optionally refit as planar motions on the table (geometry/planar_motion.hpp)
//   object points       -> outliers removed (CGAL; with planar motion also those on the support plane),
//                          centroid = the grasp point
//   e0, T_t, centre     -> waypoints (pre-grasp, grasp, close, a_t = T_t . e1)
//                       -> one pose per control step (densify_plan), ready for the executor.
// This header pulls in Ceres and CGAL (through trajectory_smoothing.hpp and point_cloud.hpp); the stages
// themselves stay usable alone from their own, lighter headers.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/image.hpp>
#include <track2act/core/tracks.hpp>
#include <track2act/geometry/camera.hpp>
#include <track2act/geometry/point_cloud.hpp>
#include <track2act/geometry/rigid_transforms.hpp>
#include <track2act/geometry/support_plane.hpp>
#include <track2act/geometry/trajectory_smoothing.hpp>
#include <track2act/policy/open_loop_plan.hpp>
#include <track2act/policy/track_planner_options.hpp>

#include <cmath>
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

// Replaces every motion after the first by the planar motion (about the object's centre) that best moves the
// object's points onto their tracks, started from the motion's own planar part.
inline void refit_planar(const Tracks& tracks, const geometry::PinholeCamera& camera, const Pose& camera_to_base,
                         const geometry::PlanarFitOptions& options, TrackPlan& plan) {
  const std::vector<int>& ids = plan.rigid.object_points;
  if (ids.size() < 2) return;
  std::vector<Eigen::Vector2d> pixels(ids.size());
  for (size_t t = 1; t < plan.motions.size(); ++t) {
    for (size_t k = 0; k < ids.size(); ++k) {
      pixels[k] = Eigen::Vector2d(tracks.x(ids[k], static_cast<int>(t)), tracks.y(ids[k], static_cast<int>(t)));
    }
    const geometry::PlanarMotion initial =
        geometry::planar_part(plan.motions[t], camera_to_base, plan.object_centre_in_camera);
    const geometry::PlanarFit fit = geometry::fit_planar_motion(
        plan.rigid.object_points_3d, pixels, camera, camera_to_base, plan.object_centre_in_camera, initial, options);
    plan.motions[t] = fit.motion.in_camera(camera_to_base, plan.object_centre_in_camera);
  }
}

// The support plane in the base frame, fitted to the step-0 points of the tracks that do not move (`moving` lists
// those that do).
template <class DepthT>
geometry::SupportPlane support_plane_of_still_points(const Tracks& tracks, const std::vector<int>& moving,
                                                     const io::BasicImage<DepthT>& depth,
                                                     const geometry::PinholeCamera& camera, const Pose& camera_to_base,
                                                     const TrackPlannerOptions& options) {
  std::vector<char> is_moving(static_cast<size_t>(tracks.num_points()), 0);
  for (int p : moving) is_moving[static_cast<size_t>(p)] = 1;
  std::vector<Eigen::Vector3d> still;
  for (int p = 0; p < tracks.num_points(); ++p) {
    if (is_moving[static_cast<size_t>(p)]) continue;
    const auto b = geometry::back_project(depth, camera, tracks.point(p, 0).cast<double>(), options.rigid.depth);
    if (geometry::usable(b.status)) still.push_back(camera_to_base * b.point);
  }
  return geometry::fit_support_plane(still, options.support);
}

// The points (camera frame) that stand more than `margin` above `plane` (base frame); all of them when the plane was
// not found or fewer than 3 would remain (an object too flat to tell from its support keeps every point).
inline std::vector<Eigen::Vector3d> points_above_support(const std::vector<Eigen::Vector3d>& points_in_camera,
                                                         const geometry::SupportPlane& plane,
                                                         const Pose& camera_to_base, double margin) {
  if (!plane.found) return points_in_camera;
  std::vector<Eigen::Vector3d> kept;
  for (const auto& X : points_in_camera)
    if (plane.height(camera_to_base * X) > margin) kept.push_back(X);
  return kept.size() >= 3 ? kept : points_in_camera;
}

// `tracks` in pixels of `depth` (metres, same image), `e0_in_base` and `e0_opening` the end effector now.
template <class DepthT>
TrackPlan plan_from_tracks(const Tracks& tracks, const io::BasicImage<DepthT>& depth,
                           const geometry::PinholeCamera& camera, const Pose& camera_to_base, const Pose& e0_in_base,
                           double e0_opening, const TrackPlannerOptions& options = {}) {
  if (!(std::isfinite(options.support_margin) && options.support_margin >= 0.0)) {
    throw InvalidArgument("plan_from_tracks: support_margin must be finite and at least 0 (0 turns it off), got " +
                          std::to_string(options.support_margin));
  }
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
  if (options.planar_motion && options.support_margin > 0.0) {
    const auto plane = support_plane_of_still_points(tracks, out.rigid.moving, depth, camera, camera_to_base, options);
    out.object_centre_in_camera =
        geometry::centroid(points_above_support(cleaned.inliers, plane, camera_to_base, options.support_margin));
  } else {
    out.object_centre_in_camera = geometry::centroid(cleaned.inliers);
  }
  if (options.planar_motion) refit_planar(tracks, camera, camera_to_base, options.planar, out);
  out.waypoints = open_loop_plan(out.motions, camera_to_base, e0_in_base, out.object_centre_in_camera, options.plan);
  out.steps = densify_plan(out.waypoints, e0_in_base, e0_opening, options.densify);
  out.ok = true;
  return out;
}

}  // namespace t2a::policy
