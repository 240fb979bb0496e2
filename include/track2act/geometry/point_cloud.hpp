// Object point clouds, for the grasp heuristic (CGAL 5.5; include only where CGAL is wanted):
// statistical outlier removal over k nearest neighbours, centroid, and the oriented bounding box.
// Points are Eigen::Vector3d in any metric frame (the camera frame in the pipeline).
#pragma once

#ifndef CGAL_EIGEN3_ENABLED
#define CGAL_EIGEN3_ENABLED 1  // the oriented bounding box uses CGAL's Eigen traits
#endif

#include <track2act/core/error.hpp>
#include <track2act/geometry/options.hpp>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Orthogonal_k_neighbor_search.h>
#include <CGAL/Search_traits_3.h>
#include <CGAL/optimal_bounding_box.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cmath>
#include <numeric>
#include <string>
#include <vector>

namespace t2a::geometry {

struct OutlierRemovalResult {
  std::vector<Eigen::Vector3d> inliers;
  std::vector<int> kept;     // indices of the inliers in the input
  std::vector<int> removed;  // indices of outliers and of non-finite points
};

// Removes points far from their neighbours (the usual "statistical outlier removal"): for every point
// the mean distance to its k nearest neighbours; outliers lie beyond mean + std_ratio * std of those.
// Non-finite points are removed first. With fewer than k + 1 finite points nothing else is removed.
inline OutlierRemovalResult remove_statistical_outliers(const std::vector<Eigen::Vector3d>& points,
                                                        const OutlierRemovalOptions& options = {}) {
  if (options.neighbours < 1 || !(options.std_ratio > 0.0)) {
    throw InvalidArgument("remove_statistical_outliers: need neighbours >= 1 and std_ratio > 0");
  }
  using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
  using Traits = CGAL::Search_traits_3<Kernel>;
  using Search = CGAL::Orthogonal_k_neighbor_search<Traits>;

  OutlierRemovalResult result;
  std::vector<Kernel::Point_3> finite;
  std::vector<int> finite_index;
  for (int i = 0; i < static_cast<int>(points.size()); ++i) {
    const auto& p = points[static_cast<size_t>(i)];
    if (p.allFinite()) {
      finite.emplace_back(p.x(), p.y(), p.z());
      finite_index.push_back(i);
    } else {
      result.removed.push_back(i);
    }
  }
  const size_t k = static_cast<size_t>(options.neighbours);
  std::vector<double> mean_distance(finite.size(), 0.0);
  if (finite.size() > k) {
    const Search::Tree tree(finite.begin(), finite.end());
    for (size_t i = 0; i < finite.size(); ++i) {
      const Search search(tree, finite[i], static_cast<unsigned int>(k + 1));  // the point itself comes first
      double sum = 0.0;
      for (const auto& [neighbour, squared] : search) {
        (void)neighbour;
        sum += std::sqrt(squared);
      }
      mean_distance[i] = sum / static_cast<double>(k);
    }
  }
  const double n = static_cast<double>(std::max<size_t>(finite.size(), 1));
  const double mean = std::accumulate(mean_distance.begin(), mean_distance.end(), 0.0) / n;
  double var = 0.0;
  for (double d : mean_distance) var += (d - mean) * (d - mean);
  const double limit = mean + options.std_ratio * std::sqrt(var / n);
  for (size_t i = 0; i < finite.size(); ++i) {
    const int index = finite_index[i];
    if (finite.size() > k && mean_distance[i] > limit) {
      result.removed.push_back(index);
    } else {
      result.kept.push_back(index);
      result.inliers.push_back(points[static_cast<size_t>(index)]);
    }
  }
  std::sort(result.removed.begin(), result.removed.end());
  return result;
}

inline Eigen::Vector3d centroid(const std::vector<Eigen::Vector3d>& points) {
  if (points.empty()) throw InvalidArgument("centroid: no points");
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const auto& p : points) {
    if (!p.allFinite()) throw InvalidArgument("centroid: a point is not finite");
    sum += p;
  }
  return sum / static_cast<double>(points.size());
}

// A box with its own frame: `pose` maps box coordinates (centred, axes along the edges) to the points'
// frame; the box spans [-half_extents, half_extents] in its frame.
struct OrientedBox {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  Eigen::Vector3d half_extents = Eigen::Vector3d::Zero();

  Eigen::Vector3d center() const { return pose.translation(); }
  bool contains(const Eigen::Vector3d& p, double margin = 1e-9) const {
    return ((pose.inverse() * p).cwiseAbs() - half_extents).maxCoeff() <= margin;
  }
  std::array<Eigen::Vector3d, 8> corners() const {
    std::array<Eigen::Vector3d, 8> c;
    for (int i = 0; i < 8; ++i) {
      const Eigen::Vector3d s((i & 1) ? 1 : -1, (i & 2) ? 1 : -1, (i & 4) ? 1 : -1);
      c[static_cast<size_t>(i)] = pose * s.cwiseProduct(half_extents);
    }
    return c;
  }
};

// The (approximately) smallest-volume box around the points (CGAL's optimal bounding box, seeded so
// that the same points give the same box). Needs at least 4 finite points.
inline OrientedBox oriented_bounding_box(const std::vector<Eigen::Vector3d>& points, unsigned int seed = 0) {
  using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
  std::vector<Kernel::Point_3> cgal_points;
  for (const auto& p : points) {
    if (!p.allFinite()) throw InvalidArgument("oriented_bounding_box: a point is not finite");
    cgal_points.emplace_back(p.x(), p.y(), p.z());
  }
  if (cgal_points.size() < 4) {
    throw InvalidArgument("oriented_bounding_box: need at least 4 points, got " + std::to_string(points.size()));
  }
  Kernel::Aff_transformation_3 to_box;  // rotates the points so that their axis-aligned box is smallest
  CGAL::oriented_bounding_box(cgal_points, to_box, CGAL::parameters::random_seed(seed));
  Eigen::Matrix3d R;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R(r, c) = CGAL::to_double(to_box.m(r, c));
  const Eigen::Vector3d shift(CGAL::to_double(to_box.m(0, 3)), CGAL::to_double(to_box.m(1, 3)),
                              CGAL::to_double(to_box.m(2, 3)));
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = Eigen::Vector3d::Constant(-INFINITY);
  for (const auto& p : points) {
    const Eigen::Vector3d q = R * p + shift;
    lo = lo.cwiseMin(q);
    hi = hi.cwiseMax(q);
  }
  // Re-orthonormalise (the transformation is a rotation up to rounding) and express the box frame.
  const Eigen::Quaterniond rotation(R);
  const Eigen::Matrix3d Rn = rotation.normalized().toRotationMatrix();
  OrientedBox box;
  box.half_extents = 0.5 * (hi - lo);
  box.pose.linear() = Rn.transpose();
  box.pose.translation() = Rn.transpose() * (0.5 * (lo + hi) - shift);
  return box;
}

}  // namespace t2a::geometry
