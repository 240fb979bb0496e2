// Rigid object motion from point tracks and depth (the paper's Algorithm 1):
//  1. keep the tracks that move more than a fraction of the image size;
//  2. back-project their step-0 pixels with the depth image (camera frame at step 0);
//  3. split the moving points into groups that each move rigidly (sequential robust PnP over all
//     steps); the largest group is the manipulated object, the others (a hand, a second object,
//     camera motion) are reported;
//  4. per step t, T_t = argmin sum_i ||pi(K T_t X_i) - x_t^i|| by robust PnP (warm-started from T_{t-1}),
//     then refined by robust LM over the object's points.
// T_t maps the object's step-0 points to step t in the camera frame: X_t = T_t X_0 (T_0 = identity).
#pragma once

#include <track2act/core/tracks.hpp>
#include <track2act/geometry/depth.hpp>
#include <track2act/geometry/options.hpp>
#include <track2act/geometry/pnp.hpp>
#include <track2act/geometry/se3.hpp>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>
#include <vector>

namespace t2a::geometry {

enum class RigidTransformStatus {
  kSuccess,
  kInvalidInput,        // NaN tracks, tracks and depth of different images, bad camera
  kNoMotion,            // no track moves: the goal equals the start
  kTooFewMovingPoints,  // fewer than 4 moving points with depth
  kNoDepth,             // the moving points have no usable depth
  kNoRigidGroup,        // no group of points moves rigidly
  kPartial,             // the object was found but PnP failed at some steps (see each step's status)
};

inline const char* to_string(RigidTransformStatus s) {
  switch (s) {
    case RigidTransformStatus::kSuccess: return "success";
    case RigidTransformStatus::kInvalidInput: return "invalid input";
    case RigidTransformStatus::kNoMotion: return "no motion";
    case RigidTransformStatus::kTooFewMovingPoints: return "too few moving points";
    case RigidTransformStatus::kNoDepth: return "no depth";
    case RigidTransformStatus::kNoRigidGroup: return "no rigid group";
    case RigidTransformStatus::kPartial: return "partial";
  }
  return "?";
}

struct StepTransform {
  Se3d T;                    // object motion from step 0 to this step, camera frame
  std::vector<int> inliers;  // track indices supporting T
  double rms_error = 0.0;    // px over the inliers
  PnpStatus status = PnpStatus::kSuccess;
  std::string message;
};

struct RigidTransforms {
  RigidTransformStatus status = RigidTransformStatus::kInvalidInput;
  std::string message;
  std::vector<StepTransform> steps;               // H entries, steps[0].T = identity; identities on failure
  std::vector<int> object_points;                 // track indices of the object (largest rigid group)
  std::vector<Eigen::Vector3d> object_points_3d;  // their step-0 points, camera frame (same order)
  std::vector<std::vector<int>> other_groups;     // further rigid groups, largest first
  std::vector<int> moving;                        // every track that moved
  std::vector<DepthStatus> depth_status;          // per track (kHole etc. for dropped ones; kValid if not moving)
  bool whole_seed = false;  // no neighbourhood seeded a group: the groups were seeded by all the moving points

  bool ok() const { return status == RigidTransformStatus::kSuccess; }
  std::vector<Se3d> poses() const {
    std::vector<Se3d> out;
    for (const auto& s : steps) out.push_back(s.T);
    return out;
  }
};

namespace detail {

// Pose at every step t >= 1 for the given points, or false when a step fails. Warm start: each step's
// RANSAC result competes with an LM refinement started from the previous step's pose.
inline bool fit_group_steps(const Tracks& tracks, const std::vector<int>& ids, const std::vector<Eigen::Vector3d>& X,
                            const PinholeCamera& camera, const PnpRansacOptions& pnp,
                            std::vector<StepTransform>* steps) {
  steps->assign(static_cast<size_t>(tracks.horizon()), StepTransform{});
  for (int i : ids) (*steps)[0].inliers.push_back(i);
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> pixels;
  for (size_t k = 0; k < ids.size(); ++k) points.push_back(X[k]);
  bool all_ok = true;
  for (int t = 1; t < tracks.horizon(); ++t) {
    pixels.clear();
    for (int i : ids) pixels.push_back(tracks.point(i, t).cast<double>());
    PnpResult r = solve_pnp_ransac(points, pixels, camera, pnp);
    // Warm start from the previous step; keep whichever explains more points (then the lower error).
    Se3d warm = (*steps)[static_cast<size_t>(t - 1)].T;
    refine_pnp(points, pixels, camera, &warm, CauchyLoss(pnp.loss_scale));
    std::vector<int> warm_inliers;
    double warm_sq = 0.0;
    const double thr2 = pnp.max_reprojection_error * pnp.max_reprojection_error;
    for (size_t k = 0; k < ids.size(); ++k) {
      const Eigen::Vector3d Xc = warm * points[k];
      if (Xc.z() <= 0) continue;
      const double e2 = (camera.project(Xc) - pixels[k]).squaredNorm();
      if (e2 <= thr2) warm_inliers.push_back(static_cast<int>(k)), warm_sq += e2;
    }
    StepTransform& step = (*steps)[static_cast<size_t>(t)];
    if (r.ok() && r.num_inliers >= warm_inliers.size()) {
      step.T = r.pose;
      step.rms_error = r.rms_error;
      for (size_t k = 0; k < ids.size(); ++k)
        if (r.inliers[k]) step.inliers.push_back(ids[k]);
    } else if (warm_inliers.size() >= 6) {
      step.T = warm;
      step.rms_error = std::sqrt(warm_sq / static_cast<double>(warm_inliers.size()));
      for (int k : warm_inliers) step.inliers.push_back(ids[static_cast<size_t>(k)]);
      step.message = "warm start from the previous step";
    } else {
      step.T = (*steps)[static_cast<size_t>(t - 1)].T;  // hold the last pose, never NaN
      step.status = r.status;
      step.message = std::string("PnP failed: ") + r.message;
      all_ok = false;
    }
  }
  return all_ok;
}

// Tracks among `ids` that follow `steps` within `threshold` px at every step.
inline std::vector<int> consistent_points(const Tracks& tracks, const std::vector<int>& ids,
                                          const std::vector<Eigen::Vector3d>& X,
                                          const std::vector<StepTransform>& steps, const PinholeCamera& camera,
                                          double threshold) {
  std::vector<int> keep;
  for (size_t k = 0; k < ids.size(); ++k) {
    bool ok = true;
    for (int t = 1; t < tracks.horizon() && ok; ++t) {
      const Eigen::Vector3d Xc = steps[static_cast<size_t>(t)].T * X[k];
      ok = Xc.z() > 0 && (camera.project(Xc) - tracks.point(ids[k], t).cast<double>()).norm() <= threshold;
    }
    if (ok) keep.push_back(static_cast<int>(k));
  }
  return keep;
}

// Refines every step's pose (t >= 1) by robust LM from its current value over the given points, and
// recomputes each step's inliers and RMS error. False when a step keeps fewer than 6 inliers.
inline bool refine_group_steps(const Tracks& tracks, const std::vector<int>& ids, const std::vector<Eigen::Vector3d>& X,
                               const PinholeCamera& camera, const PnpRansacOptions& pnp,
                               std::vector<StepTransform>* steps) {
  bool all_ok = true;
  std::vector<Eigen::Vector2d> pixels;
  const double thr2 = pnp.max_reprojection_error * pnp.max_reprojection_error;
  (*steps)[0].inliers = ids;
  for (int t = 1; t < tracks.horizon(); ++t) {
    pixels.clear();
    for (int i : ids) pixels.push_back(tracks.point(i, t).cast<double>());
    StepTransform& step = (*steps)[static_cast<size_t>(t)];
    Se3d pose = step.T;
    refine_pnp(X, pixels, camera, &pose, CauchyLoss(pnp.loss_scale));
    std::vector<int> inliers;
    double sq = 0.0;
    for (size_t k = 0; k < ids.size(); ++k) {
      const Eigen::Vector3d Xc = pose * X[k];
      if (Xc.z() <= 0) continue;
      const double e2 = (camera.project(Xc) - pixels[k]).squaredNorm();
      if (e2 <= thr2) inliers.push_back(ids[k]), sq += e2;
    }
    if (inliers.size() < 6 || !pose.matrix().allFinite()) {
      all_ok = false;
      continue;
    }
    step.T = pose;
    step.inliers = std::move(inliers);
    step.rms_error = std::sqrt(sq / static_cast<double>(step.inliers.size()));
  }
  return all_ok;
}

// Indices (into ids) of the `k` tracks nearest to ids[centre] in the step-0 image, itself included.
inline std::vector<size_t> nearest_in_image(const Tracks& tracks, const std::vector<int>& ids, size_t centre,
                                            size_t k) {
  std::vector<std::pair<float, size_t>> by_distance;
  const Eigen::Vector2f c = tracks.point(ids[centre], 0);
  for (size_t i = 0; i < ids.size(); ++i) by_distance.emplace_back((tracks.point(ids[i], 0) - c).squaredNorm(), i);
  k = std::min(k, by_distance.size());
  std::partial_sort(by_distance.begin(), by_distance.begin() + static_cast<std::ptrdiff_t>(k), by_distance.end());
  std::vector<size_t> out;
  for (size_t i = 0; i < k; ++i) out.push_back(by_distance[i].second);
  return out;
}

// The rigid groups among the points `ids` (step-0 points X), in the order found (the caller sorts them by size): a
// group is the points whose tracks a rigid motion explains within group_threshold px at every step. Each group is
// seeded by image neighbourhoods of the points not yet in one, or (whole_seed) by all of them at once.
struct RigidGroups {
  std::vector<std::vector<int>> groups;
  std::vector<std::vector<Eigen::Vector3d>> points;
  std::vector<std::vector<StepTransform>> steps;
};

inline RigidGroups rigid_groups(const Tracks& tracks, const std::vector<int>& ids,
                                const std::vector<Eigen::Vector3d>& X, const PinholeCamera& camera,
                                const RigidTransformOptions& options, bool whole_seed) {
  const size_t min_group = std::max<size_t>(6, static_cast<size_t>(options.min_group_fraction * ids.size()));
  RigidGroups found;
  std::vector<int> rest_ids = ids;
  std::vector<Eigen::Vector3d> rest_X = X;
  while (static_cast<int>(found.groups.size()) < options.max_groups && rest_ids.size() >= min_group) {
    // Seeds are image neighbourhoods (a rigid part is spatially coherent, and a sample drawn from two
    // groups can fit both within noise when they move alike). Each seed's pose at the last step, where
    // tracks moved most, is scored by the remaining points it explains there; the best seed's
    // supporters are fitted over all steps, then the group grows by LM refits over the points
    // consistent at every step.
    const int num_seeds = whole_seed ? 1 : std::min<int>(options.num_seeds, static_cast<int>(rest_ids.size()));
    // Neighbourhoods of a fifth of the moving points: small enough to stay inside one part, large
    // enough for a well-conditioned pose.
    const size_t seed_size = whole_seed ? rest_ids.size() : std::max(min_group + 4, ids.size() / 5);
    const int last = tracks.horizon() - 1;
    std::vector<Eigen::Vector2d> last_pixels;
    for (int p : rest_ids) last_pixels.push_back(tracks.point(p, last).cast<double>());
    const double thr2 = options.group_threshold * options.group_threshold;
    std::vector<int> seed_ids;
    std::vector<Eigen::Vector3d> seed_X;
    for (int s = 0; s < num_seeds; ++s) {
      const size_t centre = static_cast<size_t>(s) * rest_ids.size() / static_cast<size_t>(num_seeds);
      const std::vector<size_t> local = nearest_in_image(tracks, rest_ids, centre, seed_size);
      std::vector<Eigen::Vector3d> local_X;
      std::vector<Eigen::Vector2d> local_px;
      for (size_t k : local) local_X.push_back(rest_X[k]), local_px.push_back(last_pixels[k]);
      const PnpResult r = solve_pnp_ransac(local_X, local_px, camera, options.pnp);
      if (!r.ok()) continue;
      std::vector<int> support_ids;
      std::vector<Eigen::Vector3d> support_X;
      for (size_t k = 0; k < rest_ids.size(); ++k) {
        const Eigen::Vector3d Xc = r.pose * rest_X[k];
        if (Xc.z() > 0 && (camera.project(Xc) - last_pixels[k]).squaredNorm() <= thr2) {
          support_ids.push_back(rest_ids[k]), support_X.push_back(rest_X[k]);
        }
      }
      if (support_ids.size() > seed_ids.size()) seed_ids.swap(support_ids), seed_X.swap(support_X);
    }
    std::vector<int> members;
    std::vector<StepTransform> steps;
    if (seed_ids.size() >= min_group && fit_group_steps(tracks, seed_ids, seed_X, camera, options.pnp, &steps)) {
      members = consistent_points(tracks, rest_ids, rest_X, steps, camera, options.group_threshold);
    }
    for (int round = 0; round < 3 && members.size() >= min_group; ++round) {  // grow by refitting
      std::vector<int> member_ids;
      std::vector<Eigen::Vector3d> member_X;
      for (int k : members)
        member_ids.push_back(rest_ids[static_cast<size_t>(k)]), member_X.push_back(rest_X[static_cast<size_t>(k)]);
      std::vector<StepTransform> refit = steps;
      if (!refine_group_steps(tracks, member_ids, member_X, camera, options.pnp, &refit)) break;
      std::vector<int> again = consistent_points(tracks, rest_ids, rest_X, refit, camera, options.group_threshold);
      if (again.size() < members.size()) break;
      const bool grew = again.size() > members.size();
      members.swap(again);
      steps.swap(refit);
      if (!grew) break;
    }
    if (members.size() < min_group) break;
    std::vector<int> g;
    std::vector<Eigen::Vector3d> gX;
    std::vector<char> taken(rest_ids.size(), 0);
    for (int k : members)
      g.push_back(rest_ids[static_cast<size_t>(k)]), gX.push_back(rest_X[static_cast<size_t>(k)]),
          taken[static_cast<size_t>(k)] = 1;
    std::vector<int> next_ids;
    std::vector<Eigen::Vector3d> next_X;
    for (size_t k = 0; k < rest_ids.size(); ++k)
      if (!taken[k]) next_ids.push_back(rest_ids[k]), next_X.push_back(rest_X[k]);
    rest_ids.swap(next_ids);
    rest_X.swap(next_X);
    found.groups.push_back(std::move(g));
    found.points.push_back(std::move(gX));
    found.steps.push_back(std::move(steps));
  }
  return found;
}

}  // namespace detail

// Algorithm 1. `tracks` must refer to the depth image's pixels (rescale them first otherwise);
// `depth` holds metres, or integer units with options.depth.metres_per_unit.
template <class DepthT>
RigidTransforms rigid_transforms_from_tracks(const Tracks& tracks, const io::BasicImage<DepthT>& depth,
                                             const PinholeCamera& camera, const RigidTransformOptions& options = {}) {
  RigidTransforms out;
  out.steps.assign(static_cast<size_t>(std::max(tracks.horizon(), 1)), StepTransform{});
  out.depth_status.assign(static_cast<size_t>(tracks.num_points()), DepthStatus::kValid);
  auto fail = [&](RigidTransformStatus s, const std::string& why) {
    out.status = s;
    out.message = why;
    return out;
  };
  if (!camera.is_valid()) return fail(RigidTransformStatus::kInvalidInput, "invalid camera intrinsics");
  if (depth.empty()) return fail(RigidTransformStatus::kInvalidInput, "empty depth image");
  if (tracks.image_size() != depth.size()) {
    return fail(RigidTransformStatus::kInvalidInput, "tracks refer to a " + std::to_string(tracks.image_size().width) +
                                                         "x" + std::to_string(tracks.image_size().height) +
                                                         " image, the depth is " + std::to_string(depth.width) + "x" +
                                                         std::to_string(depth.height) + ": rescale the tracks first");
  }
  if (!tracks.all_finite()) return fail(RigidTransformStatus::kInvalidInput, "tracks hold NaN or Inf coordinates");
  if (tracks.horizon() < 2) return fail(RigidTransformStatus::kInvalidInput, "tracks need at least 2 steps");

  // 1. Moving tracks.
  const double diagonal = std::hypot(depth.width, depth.height);
  const Eigen::VectorXf moved = max_displacement(tracks);
  for (int p = 0; p < tracks.num_points(); ++p)
    if (moved[p] > options.min_motion * diagonal) out.moving.push_back(p);
  if (out.moving.empty()) return fail(RigidTransformStatus::kNoMotion, "no track moves more than the threshold");

  // 2. Back-projection of their query points.
  std::vector<int> ids;
  std::vector<Eigen::Vector3d> X;
  for (int p : out.moving) {
    const BackProjection b = back_project(depth, camera, tracks.point(p, 0).cast<double>(), options.depth);
    out.depth_status[static_cast<size_t>(p)] = b.status;
    if (usable(b.status)) ids.push_back(p), X.push_back(b.point);
  }
  if (ids.empty()) return fail(RigidTransformStatus::kNoDepth, "none of the moving points has usable depth");
  if (ids.size() < 4) {
    return fail(RigidTransformStatus::kTooFewMovingPoints,
                std::to_string(ids.size()) + " moving points with depth; PnP needs 4");
  }

  // 3. Rigid groups, largest first: fit the remaining points, keep those consistent at every step. Where no image
  // neighbourhood seeds one, once more seeded by all the moving points at once: on a small object a neighbourhood
  // is most of its points in a small box, where PnP's chance test asks for nearly all of them (8 of 10), and a track
  // model's few stray points then leave no plan at all.
  detail::RigidGroups found = detail::rigid_groups(tracks, ids, X, camera, options, false);
  const bool whole = found.groups.empty() && options.whole_seed_retry;
  if (whole) found = detail::rigid_groups(tracks, ids, X, camera, options, true);
  const std::vector<std::vector<int>>& groups = found.groups;
  const std::vector<std::vector<Eigen::Vector3d>>& group_points = found.points;
  const std::vector<std::vector<StepTransform>>& group_steps = found.steps;
  if (groups.empty()) return fail(RigidTransformStatus::kNoRigidGroup, "no group of moving points moves rigidly");
  out.whole_seed = whole;
  std::vector<size_t> order(groups.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return groups[a].size() > groups[b].size(); });
  const size_t best = order[0];
  for (size_t i = 1; i < order.size(); ++i) out.other_groups.push_back(groups[order[i]]);

  // 4. The object's transforms, refitted on its own points.
  out.object_points = groups[best];
  out.object_points_3d = group_points[best];
  out.steps = group_steps[best];
  const bool all_steps =
      detail::refine_group_steps(tracks, out.object_points, out.object_points_3d, camera, options.pnp, &out.steps);
  out.status = all_steps ? RigidTransformStatus::kSuccess : RigidTransformStatus::kPartial;
  out.message = std::to_string(out.moving.size()) + " moving tracks, " + std::to_string(ids.size()) +
                " with depth, object group of " + std::to_string(out.object_points.size()) + ", " +
                std::to_string(out.other_groups.size()) + " other group(s)" +
                (out.whole_seed ? " (seeded by all the moving points: no neighbourhood of them seeded a group)" : "");
  return out;
}

}  // namespace t2a::geometry
