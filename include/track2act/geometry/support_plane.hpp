// The support plane: the table (or floor) the objects stand on, found as the near-horizontal plane that most of a
// point cloud lies on (RANSAC over point triples, then a reweighted least-squares refit to its inliers). The planner
// uses it to tell an object's points from the table's: a track model that moves the table around an object with it puts
// table points into the object's rigid group (a pushed object and the table beside it move alike, as far as PnP
// can tell), and their centroid, the grasp point, then lies beside the object.
// Points and the plane are in a frame whose +z points up (the robot's base frame). Deterministic: a fixed seed.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/geometry/options.hpp>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <random>
#include <vector>

namespace t2a::geometry {

struct SupportPlane {
  bool found = false;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // unit, upwards (normal.z() > 0)
  double offset = 0.0;                                // the plane: normal . X + offset = 0
  int inliers = 0;

  // Signed distance above the plane (m).
  double height(const Eigen::Vector3d& X) const { return normal.dot(X) + offset; }
};

namespace detail {

struct WeightedPlane {
  bool ok = false;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // upwards
  double offset = 0.0;
};

// Iteratively reweighted least squares from the plane (normal, offset) over the points within `band` of it: Tukey's
// biweight at 4.685 robust sigmas of the residuals (1.4826 times their median absolute deviation, at least 1 % of
// the band), the plane through the weighted centroid along the weighted covariance's smallest axis.
inline WeightedPlane refit_plane(const std::vector<Eigen::Vector3d>& points, Eigen::Vector3d normal, double offset,
                                 double band, int iterations = 5) {
  WeightedPlane out;
  std::vector<const Eigen::Vector3d*> in;
  for (const auto& p : points)
    if (std::abs(normal.dot(p) + offset) <= band) in.push_back(&p);
  if (in.size() < 3) return out;
  std::vector<double> residual(in.size()), absolute(in.size()), weight(in.size());
  for (int it = 0; it < iterations; ++it) {
    for (size_t i = 0; i < in.size(); ++i) {
      residual[i] = normal.dot(*in[i]) + offset;
      absolute[i] = std::abs(residual[i]);
    }
    const auto middle = absolute.begin() + static_cast<std::ptrdiff_t>(absolute.size() / 2);
    std::nth_element(absolute.begin(), middle, absolute.end());
    const double c = 4.685 * std::max(1.4826 * *middle, 0.01 * band);
    double total = 0.0;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < in.size(); ++i) {
      const double u = residual[i] / c;
      weight[i] = std::abs(u) < 1.0 ? (1.0 - u * u) * (1.0 - u * u) : 0.0;
      total += weight[i];
      mean += weight[i] * *in[i];
    }
    if (!(total > 0.0)) return out;
    mean /= total;
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (size_t i = 0; i < in.size(); ++i) cov += weight[i] * (*in[i] - mean) * (*in[i] - mean).transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
    Eigen::Vector3d n = eig.eigenvectors().col(0);
    if (eig.info() != Eigen::Success || !n.allFinite()) return out;
    if (n.z() < 0) n = -n;
    normal = n;
    offset = -n.dot(mean);
  }
  out.ok = true;
  out.normal = normal;
  out.offset = offset;
  return out;
}

}  // namespace detail

// The near-horizontal plane with the most points within inlier_distance. Not found when fewer than min_inliers
// points (or fewer than 3) support any such plane.
inline SupportPlane fit_support_plane(const std::vector<Eigen::Vector3d>& points, const SupportPlaneOptions& o = {}) {
  if (!(o.inlier_distance > 0.0) || o.iterations < 1 || !(o.max_tilt >= 0.0 && o.max_tilt < 1.5707963267948966) ||
      o.min_inliers < 3) {
    throw InvalidArgument(
        "fit_support_plane: inlier_distance must be positive, iterations at least 1, max_tilt in [0, pi/2), "
        "min_inliers at least 3");
  }
  for (const auto& p : points)
    if (!p.allFinite()) throw InvalidArgument("fit_support_plane: a point is not finite");
  SupportPlane best;
  if (static_cast<int>(points.size()) < o.min_inliers) return best;
  const double min_normal_z = std::cos(o.max_tilt);
  const auto count = [&](const Eigen::Vector3d& n, double d) {
    int k = 0;
    for (const auto& p : points) k += std::abs(n.dot(p) + d) <= o.inlier_distance;
    return k;
  };
  std::mt19937 rng(o.seed);
  std::uniform_int_distribution<size_t> pick(0, points.size() - 1);
  for (int it = 0; it < o.iterations; ++it) {
    const size_t a = pick(rng), b = pick(rng), c = pick(rng);
    Eigen::Vector3d n = (points[b] - points[a]).cross(points[c] - points[a]);
    if (!(n.norm() > 1e-12)) continue;  // a repeated or collinear triple
    n.normalize();
    if (n.z() < 0) n = -n;
    if (n.z() < min_normal_z) continue;
    const double d = -n.dot(points[a]);
    const int k = count(n, d);
    if (k > best.inliers) best.normal = n, best.offset = d, best.inliers = k;
  }
  if (best.inliers < o.min_inliers) return SupportPlane{};
  // Least squares over the triple's inliers, reweighted: points of other surfaces that pass within inlier_distance
  // of the plane (a wall's foot, far from the table's centre) would pull a plain fit by half a degree.
  const detail::WeightedPlane refit = detail::refit_plane(points, best.normal, best.offset, o.inlier_distance);
  if (refit.ok && refit.normal.z() >= min_normal_z) {
    const int k = count(refit.normal, refit.offset);
    if (k >= o.min_inliers) best.normal = refit.normal, best.offset = refit.offset, best.inliers = k;
  }
  best.found = true;
  return best;
}

}  // namespace t2a::geometry
