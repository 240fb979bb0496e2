// The support plane: the table (or floor) the objects stand on, found as the near-horizontal plane that most of a
// point cloud lies on (RANSAC over point triples, then a least-squares refit to its inliers). The planner uses it to
// tell an object's points from the table's: a track model that moves the table around an object with it puts
// table points into the object's rigid group (a pushed object and the table beside it move alike, as far as PnP
// can tell), and their centroid, the grasp point, then lies beside the object.
// Points and the plane are in a frame whose +z points up (the robot's base frame). Deterministic: a fixed seed.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/geometry/options.hpp>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>

#include <cmath>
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
  // Least squares over the inliers: through their centroid, normal along their covariance's smallest axis.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  std::vector<const Eigen::Vector3d*> in;
  for (const auto& p : points)
    if (std::abs(best.height(p)) <= o.inlier_distance) in.push_back(&p), mean += p;
  mean /= static_cast<double>(in.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto* p : in) cov += (*p - mean) * (*p - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  Eigen::Vector3d n = eig.eigenvectors().col(0);
  if (n.z() < 0) n = -n;
  if (eig.info() == Eigen::Success && n.allFinite() && n.z() >= min_normal_z) {
    const double d = -n.dot(mean);
    const int k = count(n, d);  // the refit is kept where it keeps at least the triple's support
    if (k >= best.inliers) best.normal = n, best.offset = d, best.inliers = k;
  }
  best.found = true;
  return best;
}

}  // namespace t2a::geometry
