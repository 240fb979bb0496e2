// Joint smoothing of a trajectory of object motions T_0..T_{H-1} (camera frame, X_t = T_t X_0) with
// Ceres 2.1 on the SE(3) manifold: robust reprojection terms for every inlier track at every step,
// a constant-velocity prior w * (log(T_{t+1} T_t^-1) - log(T_t T_{t-1}^-1)) and T_0 = identity (held).
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/tracks.hpp>
#include <track2act/geometry/camera.hpp>
#include <track2act/geometry/ceres_se3.hpp>
#include <track2act/geometry/options.hpp>
#include <track2act/geometry/rigid_transforms.hpp>
#include <track2act/geometry/se3.hpp>

#include <ceres/ceres.h>

#include <cmath>
#include <string>
#include <vector>

namespace t2a::geometry {

struct SmoothingResult {
  bool converged = false;
  std::string message;      // Ceres' brief report
  std::vector<Se3d> poses;  // H poses, poses[0] = identity
  double initial_cost = 0.0;
  double final_cost = 0.0;
};

namespace detail {

struct ReprojectionTerm {
  ReprojectionTerm(const Eigen::Vector3d& X, const Eigen::Vector2d& x, const PinholeCamera& K) : X(X), x(x), K(K) {}
  template <typename T>
  bool operator()(const T* pose, T* residual) const {
    const Se3<T> Tt = se3_from_block(pose);
    const Vector3<T> Xc = Tt * X.cast<T>();
    if (Xc.z() <= T(1e-6)) return false;  // behind the camera: reject the step
    residual[0] = T(K.fx) * Xc.x() / Xc.z() + T(K.cx) - T(x.x());
    residual[1] = T(K.fy) * Xc.y() / Xc.z() + T(K.cy) - T(x.y());
    return true;
  }
  Eigen::Vector3d X;
  Eigen::Vector2d x;
  PinholeCamera K;
};

struct ConstantVelocityTerm {
  ConstantVelocityTerm(double w_translation, double w_rotation) : wt(w_translation), wr(w_rotation) {}
  template <typename T>
  bool operator()(const T* prev, const T* curr, const T* next, T* residual) const {
    const Se3<T> a = se3_from_block(prev), b = se3_from_block(curr), c = se3_from_block(next);
    const Vector6<T> d = (c * b.inverse()).log() - (b * a.inverse()).log();
    for (int i = 0; i < 3; ++i) residual[i] = T(wt) * d[i];
    for (int i = 3; i < 6; ++i) residual[i] = T(wr) * d[i];
    return true;
  }
  double wt, wr;
};

}  // namespace detail

// `initial`: per-step poses (H, initial[0] is replaced by identity); `points`: the object's step-0
// points in the camera frame; `inliers[t]`: indices into `points` (and pixels[t]) usable at step t;
// `pixels[t][i]`: where point i is seen at step t.
inline SmoothingResult smooth_trajectory(const std::vector<Se3d>& initial, const std::vector<Eigen::Vector3d>& points,
                                         const std::vector<std::vector<Eigen::Vector2d>>& pixels,
                                         const std::vector<std::vector<int>>& inliers, const PinholeCamera& camera,
                                         const SmoothingOptions& options = {}) {
  const size_t H = initial.size();
  if (H == 0) throw InvalidArgument("smooth_trajectory: no poses");
  if (pixels.size() != H || inliers.size() != H) {
    throw ShapeError("smooth_trajectory: pixels and inliers need one entry per step (" + std::to_string(H) + ")");
  }
  for (size_t t = 0; t < H; ++t) {
    if (!initial[t].matrix().allFinite())
      throw InvalidArgument("smooth_trajectory: pose " + std::to_string(t) + " is not finite");
    for (int i : inliers[t]) {
      if (i < 0 || static_cast<size_t>(i) >= points.size() || static_cast<size_t>(i) >= pixels[t].size()) {
        throw InvalidArgument("smooth_trajectory: inlier index " + std::to_string(i) + " at step " + std::to_string(t) +
                              " is out of range");
      }
    }
  }
  SmoothingResult result;
  std::vector<double> blocks(H * kSe3BlockSize);
  for (size_t t = 0; t < H; ++t) se3_to_block(t == 0 ? Se3d() : initial[t], &blocks[t * kSe3BlockSize]);

  ceres::Problem problem;  // owns cost functions, losses and the manifold
  auto* manifold = new Se3Manifold;
  size_t total_points = 0;
  for (size_t t = 0; t < H; ++t) {
    double* block = &blocks[t * kSe3BlockSize];
    problem.AddParameterBlock(block, kSe3BlockSize, manifold);  // one manifold, shared (the problem owns it)
    if (t == 0) continue;
    total_points += inliers[t].size();
    for (int i : inliers[t]) {
      const Eigen::Vector2d& x = pixels[t][static_cast<size_t>(i)];
      if (!x.allFinite() || !points[static_cast<size_t>(i)].allFinite()) continue;
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<detail::ReprojectionTerm, 2, kSe3BlockSize>(
                                   new detail::ReprojectionTerm(points[static_cast<size_t>(i)], x, camera)),
                               new ceres::HuberLoss(options.reprojection_loss_scale), block);
    }
  }
  problem.SetParameterBlockConstant(&blocks[0]);  // T_0 = identity fixes the gauge
  const double per_step = H > 1 ? static_cast<double>(total_points) / static_cast<double>(H - 1) : 0.0;
  const double w = options.smoothness_weight * std::sqrt(std::max(per_step, 1.0));
  for (size_t t = 1; t + 1 < H; ++t) {
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<detail::ConstantVelocityTerm, 6, kSe3BlockSize, kSe3BlockSize, kSe3BlockSize>(
            new detail::ConstantVelocityTerm(w, w * options.rotation_weight)),
        nullptr, &blocks[(t - 1) * kSe3BlockSize], &blocks[t * kSe3BlockSize], &blocks[(t + 1) * kSe3BlockSize]);
  }
  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::DENSE_QR;  // 6 (H - 1) unknowns: tiny
  solver.max_num_iterations = options.max_iterations;
  solver.num_threads = 1;
  solver.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem, &summary);
  result.converged = summary.termination_type == ceres::CONVERGENCE;
  result.message = summary.BriefReport();
  result.initial_cost = summary.initial_cost;
  result.final_cost = summary.final_cost;
  for (size_t t = 0; t < H; ++t) {
    Se3d T = se3_from_block(&blocks[t * kSe3BlockSize]);
    T.normalize();
    result.poses.push_back(T.matrix().allFinite() ? T : initial[t]);
  }
  result.poses[0] = Se3d();
  return result;
}

// Smooths the output of rigid_transforms_from_tracks: the object's points, each step's inliers and
// their tracks. Fails (converged = false, poses = the input) when the result holds no object.
inline SmoothingResult smooth_rigid_transforms(const RigidTransforms& rigid, const Tracks& tracks,
                                               const PinholeCamera& camera, const SmoothingOptions& options = {}) {
  if (rigid.object_points.empty() || rigid.steps.size() != static_cast<size_t>(tracks.horizon())) {
    SmoothingResult r;
    r.poses = rigid.poses();
    r.message = "no object to smooth (" + std::string(to_string(rigid.status)) + ")";
    return r;
  }
  const size_t H = rigid.steps.size();
  std::vector<int> slot(static_cast<size_t>(tracks.num_points()), -1);  // track index -> object point index
  for (size_t k = 0; k < rigid.object_points.size(); ++k)
    slot[static_cast<size_t>(rigid.object_points[k])] = static_cast<int>(k);
  std::vector<std::vector<Eigen::Vector2d>> pixels(H);
  std::vector<std::vector<int>> inliers(H);
  for (size_t t = 0; t < H; ++t) {
    for (int p : rigid.object_points) pixels[t].push_back(tracks.point(p, static_cast<int>(t)).cast<double>());
    for (int p : rigid.steps[t].inliers)
      if (slot[static_cast<size_t>(p)] >= 0) inliers[t].push_back(slot[static_cast<size_t>(p)]);
  }
  return smooth_trajectory(rigid.poses(), rigid.object_points_3d, pixels, inliers, camera, options);
}

}  // namespace t2a::geometry
