// From predicted tracks to an executable open-loop plan (docs/design.md §1, the middle of the pipeline):
//   tracks + depth + K  -> rigid object motions T_t (Algorithm 1, robust PnP)
//                       -> smoothed on SE(3) (Ceres)
//                       -> refit as planar motions on the table where asked, or where the tracks do not
//                          show the object leaving it (MotionModel::kAuto; geometry/planar_motion.hpp)
//   object points       -> outliers removed (CGAL; unless kFull also those on the support plane),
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

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

namespace t2a::policy {

struct TrackPlan {
  bool ok = false;
  std::string message;                  // why planning failed, or a note (e.g. "partial: ...")
  geometry::RigidTransforms rigid;      // Algorithm 1's output
  std::vector<geometry::Se3d> motions;  // T_t used for the plan (smoothed when asked), camera frame
  policy::MotionModel motion_model = policy::MotionModel::kFull;  // of `motions`: kFull or kPlanar
  MotionModelEvidence motion_evidence;                            // with kAuto
  Eigen::Vector3d object_centre_in_camera = Eigen::Vector3d::Zero();
  std::vector<PlanStep> waypoints;  // open_loop_plan
  std::vector<PlanStep> steps;      // one per control step, from e0 (densify_plan)
};

namespace detail {

// The object's tracked pixels at step t, in the order of plan.rigid.object_points.
inline std::vector<Eigen::Vector2d> object_pixels(const Tracks& tracks, const TrackPlan& plan, size_t t) {
  std::vector<Eigen::Vector2d> pixels;
  pixels.reserve(plan.rigid.object_points.size());
  for (const int p : plan.rigid.object_points)
    pixels.emplace_back(tracks.x(p, static_cast<int>(t)), tracks.y(p, static_cast<int>(t)));
  return pixels;
}

// RMS reprojection error (px) of the object's points moved by `motion` (camera frame) against `pixels`; points
// moved behind the camera are left out (infinity when none is left).
inline double reprojection_rms(const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Vector2d>& pixels,
                               const geometry::Se3d& motion, const geometry::PinholeCamera& camera) {
  double sq = 0.0;
  int n = 0;
  for (size_t k = 0; k < points.size(); ++k) {
    const Eigen::Vector3d X = motion * points[k];
    if (!(X.z() > 1e-6)) continue;
    sq += (camera.project(X) - pixels[k]).squaredNorm();
    ++n;
  }
  return n > 0 ? std::sqrt(sq / n) : INFINITY;
}

}  // namespace detail

// Replaces every motion after the first by the planar motion (about the object's centre) that best moves the
// object's points onto their tracks, started from the motion's own planar part. Returns each step's RMS
// reprojection error after the refit (0 at step 0; empty when the object has fewer than 2 points, left as it is).
inline std::vector<double> refit_planar(const Tracks& tracks, const geometry::PinholeCamera& camera,
                                        const Pose& camera_to_base, const geometry::PlanarFitOptions& options,
                                        TrackPlan& plan) {
  if (plan.rigid.object_points.size() < 2) return {};
  std::vector<double> rms(plan.motions.size(), 0.0);
  for (size_t t = 1; t < plan.motions.size(); ++t) {
    const geometry::PlanarMotion initial =
        geometry::planar_part(plan.motions[t], camera_to_base, plan.object_centre_in_camera);
    const geometry::PlanarFit fit =
        geometry::fit_planar_motion(plan.rigid.object_points_3d, detail::object_pixels(tracks, plan, t), camera,
                                    camera_to_base, plan.object_centre_in_camera, initial, options);
    plan.motions[t] = fit.motion.in_camera(camera_to_base, plan.object_centre_in_camera);
    rms[t] = fit.rms_px;
  }
  return rms;
}

// The height above `plane` (base frame) under which a tenth of `points` (camera frame) lie once moved by `motion`.
inline double lowest_tenth(const std::vector<Eigen::Vector3d>& points, const geometry::Se3d& motion,
                           const geometry::SupportPlane& plane, const Pose& camera_to_base) {
  std::vector<double> heights;
  heights.reserve(points.size());
  for (const auto& X : points) heights.push_back(plane.height(camera_to_base * (motion * X)));
  if (heights.empty()) return 0.0;
  const auto k = heights.begin() + static_cast<std::ptrdiff_t>(heights.size() / 10);
  std::nth_element(heights.begin(), k, heights.end());
  return *k;
}

// What kAuto's support test moves (camera frame): the object's points above the support plane and, where the
// object rests on it (the lowest tenth of those points within rest_height of the plane), their feet: each point
// dropped onto the plane along its normal, the footprint of an object whose sides stand upright (a box, a
// cylinder, a jug), which no motion of a rigid object on the plane takes below it.
inline std::vector<Eigen::Vector3d> support_probes(const std::vector<Eigen::Vector3d>& above_support,
                                                   const geometry::SupportPlane& plane, const Pose& camera_to_base,
                                                   double rest_height) {
  std::vector<Eigen::Vector3d> probes = above_support;
  if (!plane.found || above_support.empty()) return probes;
  if (lowest_tenth(above_support, geometry::Se3d::identity(), plane, camera_to_base) > rest_height) return probes;
  const Pose base_to_camera = camera_to_base.inverse();
  for (const auto& X : above_support) {
    const Eigen::Vector3d b = camera_to_base * X;
    probes.push_back(base_to_camera * (b - plane.height(b) * plane.normal));
  }
  return probes;
}

// kAuto's test (MotionModelTest) of the full motions `full` against the planar refit's errors `planar_rms`
// (refit_planar's), about the plan's object centre; `probes` (camera frame) are support_probes' points. The evidence
// returned is the step that decided: the deepest into the support where the full motion goes through it anywhere, else
// the first step that leaves the support, else the step furthest off the plane.
inline MotionModelEvidence test_motion_model(const Tracks& tracks, const geometry::PinholeCamera& camera,
                                             const Pose& camera_to_base, const std::vector<geometry::Se3d>& full,
                                             const std::vector<double>& planar_rms, const TrackPlan& plan,
                                             const geometry::SupportPlane& plane,
                                             const std::vector<Eigen::Vector3d>& probes, const MotionModelTest& test) {
  MotionModelEvidence furthest, deepest, first_leaving;
  furthest.tested = deepest.tested = first_leaving.tested = true;
  double furthest_score = -1.0;
  bool leaves = false;
  const Eigen::Vector3d centre = camera_to_base * plan.object_centre_in_camera;
  for (size_t t = 1; t < full.size() && t < planar_rms.size(); ++t) {
    const Pose m = camera_to_base * full[t].isometry() * camera_to_base.inverse();
    MotionModelEvidence e;
    e.tested = true;
    e.step = static_cast<int>(t);
    e.lift = (m * centre).z() - centre.z();
    e.tilt = std::acos(std::clamp(m.linear()(2, 2), -1.0, 1.0));
    e.planar_rms_px = planar_rms[t];
    e.full_rms_px =
        detail::reprojection_rms(plan.rigid.object_points_3d, detail::object_pixels(tracks, plan, t), full[t], camera);
    if (plane.found) e.lowest = lowest_tenth(probes, full[t], plane, camera_to_base);
    const bool off_plane = std::abs(e.lift) >= test.min_lift || e.tilt >= test.min_tilt;
    const bool explains = e.planar_rms_px >= test.min_gain_ratio * e.full_rms_px + test.min_gain_px;
    if (off_plane && explains && !leaves) leaves = true, first_leaving = e;
    if (e.lowest < deepest.lowest) deepest = e;
    const double score = std::max(std::abs(e.lift) / test.min_lift, e.tilt / test.min_tilt);
    if (score > furthest_score) furthest_score = score, furthest = e;
  }
  if (deepest.lowest < -test.max_sink) return deepest;  // through the support: the tracks' error, not a motion
  if (leaves) first_leaving.leaves_support = true;
  return leaves ? first_leaving : furthest;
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

// The 5th and 95th percentiles of the object's points (camera frame) along the base direction `axis_in_base`:
// where a view's stray points do not reach.
inline std::pair<double, double> extent_along(const std::vector<Eigen::Vector3d>& points_in_camera,
                                              const Pose& camera_to_base, const Eigen::Vector3d& axis_in_base) {
  std::vector<double> v;
  v.reserve(points_in_camera.size());
  for (const auto& X : points_in_camera) v.push_back(axis_in_base.dot(camera_to_base * X));
  std::sort(v.begin(), v.end());
  const auto at = [&](double q) {
    return v[static_cast<std::size_t>(std::lround(q * static_cast<double>(v.size() - 1)))];
  };
  return {at(0.05), at(0.95)};
}

// The grasp centre of the object's points (camera frame; at least one): GraspCentre's rule.
inline Eigen::Vector3d grasp_centre(const std::vector<Eigen::Vector3d>& points_in_camera, const Pose& camera_to_base,
                                    GraspCentre rule) {
  const Eigen::Vector3d c = geometry::centroid(points_in_camera);
  if (rule == GraspCentre::kCentroid) return c;
  Eigen::Vector3d middle = camera_to_base * c;
  for (int axis = 0; axis < 2; ++axis) {
    const auto [lo, hi] = extent_along(points_in_camera, camera_to_base, Eigen::Vector3d::Unit(axis));
    middle(axis) = 0.5 * (lo + hi);
  }
  return camera_to_base.inverse() * middle;
}

// The object's surface as the depth image shows it, from its tracked points `seeds_in_camera`: every pixel in the
// box around their pixels (padded by their spacing) whose 3D point lies within their spacing of one of them and,
// where `plane` was found, more than `margin` above it (camera frame; the seeds where fewer would come out). A grid
// of track queries puts a dozen points on a small object, too few to tell its footprint from.
template <class DepthT>
std::vector<Eigen::Vector3d> object_surface_points(const io::BasicImage<DepthT>& depth,
                                                   const geometry::PinholeCamera& camera, const Pose& camera_to_base,
                                                   const std::vector<Eigen::Vector3d>& seeds_in_camera,
                                                   const geometry::SupportPlane& plane, double margin,
                                                   const geometry::DepthOptions& depth_options) {
  const std::size_t n = seeds_in_camera.size();
  if (n < 2) return seeds_in_camera;
  // The seeds' spacing: the median distance to the nearest other seed, in metres and in pixels.
  std::vector<Eigen::Vector2d> pixels;
  for (const auto& X : seeds_in_camera) pixels.push_back(camera.project(X));
  std::vector<double> near_m(n), near_px(n);
  for (std::size_t i = 0; i < n; ++i) {
    double best_m = INFINITY, best_px = INFINITY;
    for (std::size_t j = 0; j < n; ++j) {
      if (j == i) continue;
      best_m = std::min(best_m, (seeds_in_camera[i] - seeds_in_camera[j]).norm());
      best_px = std::min(best_px, (pixels[i] - pixels[j]).norm());
    }
    near_m[i] = best_m, near_px[i] = best_px;
  }
  std::nth_element(near_m.begin(), near_m.begin() + static_cast<std::ptrdiff_t>(n / 2), near_m.end());
  std::nth_element(near_px.begin(), near_px.begin() + static_cast<std::ptrdiff_t>(n / 2), near_px.end());
  const double reach = near_m[n / 2], pad = near_px[n / 2];
  if (!(reach > 0.0 && std::isfinite(reach) && std::isfinite(pad))) return seeds_in_camera;
  Eigen::Vector2d lo = pixels[0], hi = pixels[0];
  for (const auto& u : pixels) lo = lo.cwiseMin(u), hi = hi.cwiseMax(u);
  const int x0 = std::max(0, static_cast<int>(std::floor(lo.x() - pad)));
  const int y0 = std::max(0, static_cast<int>(std::floor(lo.y() - pad)));
  const int x1 = std::min(depth.width - 1, static_cast<int>(std::ceil(hi.x() + pad)));
  const int y1 = std::min(depth.height - 1, static_cast<int>(std::ceil(hi.y() + pad)));
  const double reach2 = reach * reach;
  std::vector<Eigen::Vector3d> surface;
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      const double d = geometry::detail::depth_sample(depth, x, y, depth_options);
      if (d <= 0.0) continue;  // a hole
      const Eigen::Vector2d xn = camera.normalize(Eigen::Vector2d(x + 0.5, y + 0.5));
      const Eigen::Vector3d X(xn.x() * d, xn.y() * d, d);
      if (plane.found && plane.height(camera_to_base * X) <= margin) continue;
      bool near_seed = false;
      for (std::size_t i = 0; i < n && !near_seed; ++i) near_seed = (X - seeds_in_camera[i]).squaredNorm() <= reach2;
      if (near_seed) surface.push_back(X);
    }
  }
  return surface.size() >= n ? surface : seeds_in_camera;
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
  const MotionModelTest& test = options.motion_test;
  if (options.motion == MotionModel::kAuto &&
      !(test.min_lift > 0.0 && test.min_tilt > 0.0 && test.min_gain_ratio >= 1.0 && test.min_gain_px >= 0.0 &&
        test.max_sink >= 0.0 && test.rest_height >= 0.0 &&
        std::isfinite(test.min_lift + test.min_tilt + test.min_gain_ratio + test.min_gain_px + test.max_sink +
                      test.rest_height))) {
    throw InvalidArgument(
        "plan_from_tracks: motion_test needs min_lift > 0, min_tilt > 0, min_gain_ratio >= 1, min_gain_px >= 0, "
        "max_sink >= 0 and rest_height >= 0, all finite");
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
  if (out.rigid.whole_seed) {
    out.message += std::string(out.message.empty() ? "" : "; ") +
                   "the object's group was seeded by all the moving points (no image neighbourhood of them seeded one)";
  }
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
  geometry::SupportPlane plane;  // found only where the motion may be planar
  if (options.motion != MotionModel::kFull)
    plane = support_plane_of_still_points(tracks, out.rigid.moving, depth, camera, camera_to_base, options);
  const double margin = options.support_margin > 0.0 ? options.support_margin : 0.01;  // kAuto's without one
  const std::vector<Eigen::Vector3d> above_support =
      options.motion != MotionModel::kFull ? points_above_support(cleaned.inliers, plane, camera_to_base, margin)
                                           : std::vector<Eigen::Vector3d>{};
  const std::vector<Eigen::Vector3d>& grasped =
      options.motion != MotionModel::kFull && options.support_margin > 0.0 ? above_support : cleaned.inliers;
  if (options.grasp_centre == GraspCentre::kFootprint) {
    // The footprint from the depth image's pixels of the object; the height from its tracked points, as before.
    const auto surface =
        object_surface_points(depth, camera, camera_to_base, grasped, plane, margin, options.rigid.depth);
    Eigen::Vector3d centre = camera_to_base * grasp_centre(surface, camera_to_base, GraspCentre::kFootprint);
    centre.z() = (camera_to_base * geometry::centroid(grasped)).z();
    out.object_centre_in_camera = camera_to_base.inverse() * centre;
  } else {
    out.object_centre_in_camera = geometry::centroid(grasped);
  }
  if (options.motion != MotionModel::kFull) {
    const std::vector<geometry::Se3d> full = out.motions;
    const std::vector<double> planar_rms = refit_planar(tracks, camera, camera_to_base, options.planar, out);
    out.motion_model = MotionModel::kPlanar;
    if (options.motion == MotionModel::kAuto) {
      const auto probes = support_probes(above_support, plane, camera_to_base, options.motion_test.rest_height);
      out.motion_evidence =
          test_motion_model(tracks, camera, camera_to_base, full, planar_rms, out, plane, probes, options.motion_test);
      if (out.motion_evidence.leaves_support) out.motions = full, out.motion_model = MotionModel::kFull;
    }
  }
  out.waypoints = open_loop_plan(out.motions, camera_to_base, e0_in_base, out.object_centre_in_camera, options.plan);
  out.steps = densify_plan(out.waypoints, e0_in_base, e0_opening, options.densify);
  out.ok = true;
  return out;
}

}  // namespace t2a::policy
