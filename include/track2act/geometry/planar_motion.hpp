// Planar object motion: the motion of a rigid object that stays on a horizontal support (pushed or slid across a
// table, a drawer, a door), three degrees of freedom in the robot's base frame (z up): a turn by yaw about the
// vertical line through a pivot (the object's centre) and a horizontal shift. Fitting that to tracks instead of a
// full SE(3) motion removes what PnP constrains worst for a small object seen obliquely: its motion along the
// viewing ray, which a few pixels of track error turn into a dive into the table or a lift off it.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/pose.hpp>
#include <track2act/geometry/camera.hpp>
#include <track2act/geometry/se3.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include <cmath>
#include <string>
#include <vector>

namespace t2a::geometry {

// (yaw, x, y) in the base frame about `pivot`: p -> Rz(yaw) (p - pivot) + pivot + (x, y, 0).
struct PlanarMotion {
  double yaw = 0.0, x = 0.0, y = 0.0;

  Pose in_base(const Eigen::Vector3d& pivot_in_base) const {
    Pose m = Pose::Identity();
    m.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    m.translation() = pivot_in_base - m.linear() * pivot_in_base + Eigen::Vector3d(x, y, 0.0);
    return m;
  }
  Se3d in_camera(const Pose& camera_to_base, const Eigen::Vector3d& pivot_in_camera) const {
    return Se3d::from_isometry(camera_to_base.inverse() * in_base(camera_to_base * pivot_in_camera) * camera_to_base);
  }
};

// The planar part of a motion given in the camera frame: its rotation's closest turn about the vertical (yaw) and
// the pivot's horizontal displacement; the vertical displacement, roll and pitch are dropped.
inline PlanarMotion planar_part(const Se3d& motion_in_camera, const Pose& camera_to_base,
                                const Eigen::Vector3d& pivot_in_camera) {
  const Pose m = camera_to_base * motion_in_camera.isometry() * camera_to_base.inverse();
  const Eigen::Matrix3d& R = m.linear();
  const Eigen::Vector3d c = camera_to_base * pivot_in_camera;
  const Eigen::Vector3d moved = m * c;
  PlanarMotion out;
  out.yaw = std::atan2(R(1, 0) - R(0, 1), R(0, 0) + R(1, 1));  // argmin over Rz(yaw) of |R - Rz(yaw)|_F
  out.x = moved.x() - c.x();
  out.y = moved.y() - c.y();
  return out;
}

struct PlanarFitOptions {
  double huber_px = 2.0;  // reprojection errors beyond this count linearly
  int max_iterations = 30;
};

struct PlanarFit {
  PlanarMotion motion;
  double rms_px = 0.0;  // over the points, after the fit
  int iterations = 0;
  bool converged = false;
};

// Gauss-Newton (Huber-weighted) for the planar motion that moves `points` (camera frame, at the start) onto
// `pixels`, from `initial`. Points that fall behind the camera during the fit are skipped.
inline PlanarFit fit_planar_motion(const std::vector<Eigen::Vector3d>& points,
                                   const std::vector<Eigen::Vector2d>& pixels, const PinholeCamera& camera,
                                   const Pose& camera_to_base, const Eigen::Vector3d& pivot_in_camera,
                                   const PlanarMotion& initial, const PlanarFitOptions& options = {}) {
  if (points.size() != pixels.size()) throw InvalidArgument("fit_planar_motion: points and pixels differ in number");
  if (points.size() < 2) throw InvalidArgument("fit_planar_motion: needs at least 2 points");
  const Eigen::Vector3d pivot = camera_to_base * pivot_in_camera;
  const Eigen::Matrix3d base_to_camera_R = camera_to_base.linear().transpose();
  const Pose base_to_camera = camera_to_base.inverse();
  std::vector<Eigen::Vector3d> in_base(points.size());
  for (size_t i = 0; i < points.size(); ++i) in_base[i] = camera_to_base * points[i];

  PlanarFit fit;
  fit.motion = initial;
  auto cost = [&](const PlanarMotion& m, double* rms) {
    const Pose T = base_to_camera * m.in_base(pivot);
    double c = 0.0, sq = 0.0;
    int n = 0;
    for (size_t i = 0; i < in_base.size(); ++i) {
      const Eigen::Vector3d X = T * in_base[i];
      if (!(X.z() > 1e-6)) continue;
      const double r = (camera.project(X) - pixels[i]).norm();
      c += r <= options.huber_px ? 0.5 * r * r : options.huber_px * (r - 0.5 * options.huber_px);
      sq += r * r;
      ++n;
    }
    if (rms) *rms = n ? std::sqrt(sq / n) : INFINITY;
    return n ? c : INFINITY;
  };
  double current = cost(fit.motion, &fit.rms_px);
  double lambda = 1e-3;
  for (fit.iterations = 0; fit.iterations < options.max_iterations; ++fit.iterations) {
    Eigen::Matrix3d JtJ = Eigen::Matrix3d::Zero();
    Eigen::Vector3d Jtr = Eigen::Vector3d::Zero();
    const Pose Mb = fit.motion.in_base(pivot);
    const Pose T = base_to_camera * Mb;
    const double cy = std::cos(fit.motion.yaw), sy = std::sin(fit.motion.yaw);
    for (size_t i = 0; i < in_base.size(); ++i) {
      const Eigen::Vector3d X = T * in_base[i];
      if (!(X.z() > 1e-6)) continue;
      const Eigen::Vector2d r = camera.project(X) - pixels[i];
      const double norm = r.norm();
      const double w = norm <= options.huber_px ? 1.0 : options.huber_px / norm;
      // d(projection)/dX for u = fx X/Z + cx, v = fy Y/Z + cy.
      Eigen::Matrix<double, 2, 3> dp;
      dp << camera.fx / X.z(), 0.0, -camera.fx * X.x() / (X.z() * X.z()), 0.0, camera.fy / X.z(),
          -camera.fy * X.y() / (X.z() * X.z());
      // d(moved base point)/d(yaw, x, y).
      const Eigen::Vector3d q = in_base[i] - pivot;
      Eigen::Matrix3d dm;
      dm.col(0) = Eigen::Vector3d(-sy * q.x() - cy * q.y(), cy * q.x() - sy * q.y(), 0.0);
      dm.col(1) = Eigen::Vector3d::UnitX();
      dm.col(2) = Eigen::Vector3d::UnitY();
      const Eigen::Matrix<double, 2, 3> J = dp * base_to_camera_R * dm;
      JtJ += w * J.transpose() * J;
      Jtr += w * J.transpose() * r;
    }
    // Levenberg-Marquardt damping keeps the step sane where the points barely constrain the yaw.
    bool improved = false;
    for (int attempt = 0; attempt < 8 && !improved; ++attempt) {
      Eigen::Matrix3d A = JtJ;
      A.diagonal() += lambda * (JtJ.diagonal().array() + 1e-9).matrix();
      const Eigen::Vector3d step = -A.ldlt().solve(Jtr);
      if (!step.allFinite()) break;
      PlanarMotion next{fit.motion.yaw + step(0), fit.motion.x + step(1), fit.motion.y + step(2)};
      double rms = 0.0;
      const double c = cost(next, &rms);
      if (c < current) {
        const bool small = step.norm() < 1e-9 || current - c < 1e-12 * (1.0 + current);
        fit.motion = next, current = c, fit.rms_px = rms;
        lambda = std::max(lambda * 0.3, 1e-9);
        improved = true;
        if (small) {
          fit.converged = true;
          return fit;
        }
      } else {
        lambda *= 10.0;
      }
    }
    if (!improved) {
      fit.converged = true;  // no step lowers the cost: a minimum (within the damping's reach)
      return fit;
    }
  }
  return fit;
}

}  // namespace t2a::geometry
