// The options of the geometry stages (robust PnP, Algorithm 1, SE(3) smoothing, point-cloud outlier removal, the
// support plane) in one light header: configuration code (a planner's settings, a robot stack's config struct)
// includes this and not the solvers, whose headers instantiate Eigen's eigensolvers, Ceres and CGAL in every
// translation unit.
// Each solver's header includes this one, so its options stay where they always were.
#pragma once

#include <track2act/geometry/depth.hpp>
#include <track2act/geometry/pnp_refine.hpp>
#include <track2act/geometry/ransac.hpp>

#include <cstddef>
#include <cstdint>

namespace t2a::geometry {

// solve_pnp_ransac (pnp.hpp).
struct PnpRansacOptions {
  double max_reprojection_error = 4.0;  // pixels: MSAC threshold and final inlier threshold (the final one grows
                                        // with the inliers' noise where adapt_to_noise, up to 2.5 times this)
  RansacOptions ransac;
  int local_optimization_iterations = 2;  // Gauss-Newton steps per LO (truncated loss on the inliers)
  int final_refinement_passes = 2;        // inlier reselection + refinement rounds after RANSAC
  RefineOptions refine;                   // final refinement
  double loss_scale = 2.0;                // pixels: scale of the final robust loss (at least)
  bool sequential_test = true;            // SPRT pre-test of each RANSAC model before its exact MSAC score
  bool readmit_near_threshold = true;     // refit with the points within 1.5 thresholds where that lowers the cost
  bool adapt_to_noise = true;             // after the first final pass: the inlier threshold and the loss scale
                                          // grow to 3 sigma of the inliers' pixel noise (PnpResult::noise_px)
  std::size_t min_num_inliers = 6;        // fewer is NoConsensus (clamped to [4, N]); the bar is raised to
                                          // what random pixels could not reach (a contrario, 1% risk)
};

// PnP with a fixed final threshold, no re-admission and no SPRT: the planner's choice for predicted tracks and for
// the goal camera's matches. Their errors are not Gaussian: where the track model under-turns an object, the points
// that follow it are off in the same direction, and a threshold that widens with the measured noise (or takes back
// the points near it) admits them. The SPRT only saves time; it is off so that the plans stay those measured. Measured
// with the main job (t2a-eval, 10 episodes per task): with the library's defaults, 83/90 open loop and 84/90 with the
// residual policy on seeds 100..109 and 85/90 and 88/90 on 0..9, where these settings give 85/90, 85/90, 85/90 and
// 89/90 (box_move_turn's turn is what changes).
inline PnpRansacOptions strict_pnp_options() {
  PnpRansacOptions o;
  o.adapt_to_noise = false;
  o.readmit_near_threshold = false;
  o.sequential_test = false;
  return o;
}

// rigid_transforms_from_tracks (rigid_transforms.hpp).
struct RigidTransformOptions {
  double min_motion = 0.02;          // fraction of the image diagonal a moving track travels (max displacement)
  double group_threshold = 4.0;      // px: reprojection error that still counts as moving with a group
  double min_group_fraction = 0.05;  // a group needs this fraction of the moving points (and >= 6 points)
  int max_groups = 4;
  int num_seeds = 12;            // image neighbourhoods tried as seeds for each group
  bool whole_seed_retry = true;  // where no neighbourhood seeds a group, all the moving points seed one (once)
  DepthOptions depth;
  PnpRansacOptions pnp = strict_pnp_options();
};

// smooth_trajectory, smooth_rigid_transforms (trajectory_smoothing.hpp, Ceres).
struct SmoothingOptions {
  double reprojection_loss_scale = 2.0;  // px: Huber scale of the reprojection terms
  // Weight of the constant-velocity prior in px per unit of the tangent (m, rad), multiplied by
  // sqrt(points per step) so that it holds its strength whatever the number of tracks.
  double smoothness_weight = 20.0;
  double rotation_weight = 0.25;  // rotation (rad) counts this much relative to translation (m) in the prior
  int max_iterations = 50;
};

// fit_support_plane (support_plane.hpp).
struct SupportPlaneOptions {
  double inlier_distance = 0.005;  // m from the plane that still counts as on it
  int iterations = 300;            // RANSAC triples
  double max_tilt = 0.5;           // rad: the plane's normal within this of +z (about 29 degrees)
  int min_inliers = 20;            // fewer: no plane
  std::uint32_t seed = 1;
};

// remove_statistical_outliers (point_cloud.hpp, CGAL).
struct OutlierRemovalOptions {
  int neighbours = 8;      // k of the k-nearest-neighbour mean distance
  double std_ratio = 2.0;  // a point whose mean distance exceeds mean + std_ratio * std is an outlier
};

}  // namespace t2a::geometry
