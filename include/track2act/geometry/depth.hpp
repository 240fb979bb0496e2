// Back-projection of pixels with a depth image: X = d * K^-1 [u, v, 1] in the camera frame (x right,
// y down, z forward), d the depth along the optical axis in metres. Depth is float metres or integer
// units with a scale (uint16 millimetres: scale 0.001). Holes (0, NaN, out of range) take the nearest
// valid depth within a radius; flying pixels at object edges (a depth between foreground and background
// that almost no neighbour shares) are dropped, since no depth for them is trustworthy. Each lookup
// says which of these happened.
// Pixel (u, v) reads the depth sample at column floor(u), row floor(v).
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/image.hpp>
#include <track2act/geometry/camera.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace t2a::geometry {

enum class DepthStatus {
  kValid,    // the pixel's own depth, consistent with its neighbourhood
  kFilled,   // a hole, filled from the nearest valid depth within the search radius
  kFlying,   // an edge (flying) pixel, whose depth almost no neighbour shares: dropped
  kHole,     // no valid depth within the radius: dropped
  kOutside,  // the pixel is outside the image (or not finite): dropped
};

inline const char* to_string(DepthStatus s) {
  switch (s) {
    case DepthStatus::kValid: return "valid";
    case DepthStatus::kFilled: return "filled";
    case DepthStatus::kFlying: return "flying";
    case DepthStatus::kHole: return "hole";
    case DepthStatus::kOutside: return "outside";
  }
  return "?";
}

inline bool usable(DepthStatus s) { return s == DepthStatus::kValid || s == DepthStatus::kFilled; }

struct DepthOptions {
  double metres_per_unit = 1.0;    // 1 for float metres, 0.001 for uint16 millimetres
  double min_depth = 0.05;         // m; closer readings are holes
  double max_depth = 20.0;         // m; farther readings are holes
  int search_radius = 4;           // px, for filling holes
  int neighbourhood = 1;           // px: the (2n+1)^2 window that judges flying pixels (0: no check)
  double flying_tolerance = 0.02;  // m + 2% of the depth: neighbours this close share the depth
  int min_agreeing = 2;            // fewer agreeing neighbours (of at least 3 valid ones) is flying
};

struct BackProjection {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  // camera frame, metres (zero when dropped)
  double depth = 0.0;
  DepthStatus status = DepthStatus::kHole;
};

namespace detail {

template <class T>
double depth_sample(const io::BasicImage<T>& depth, int x, int y, const DepthOptions& o) {
  const double d = static_cast<double>(depth.at(x, y, 0)) * o.metres_per_unit;
  return std::isfinite(d) && d >= o.min_depth && d <= o.max_depth ? d : 0.0;  // 0 = no reading
}

}  // namespace detail

// The depth for pixel (u, v) with hole filling and flying-pixel rejection; see DepthStatus.
template <class T>
BackProjection back_project(const io::BasicImage<T>& depth, const PinholeCamera& camera, const Eigen::Vector2d& pixel,
                            const DepthOptions& options = {}) {
  BackProjection out;
  if (depth.empty() || depth.channels < 1) throw InvalidArgument("back_project: empty depth image");
  if (!(options.metres_per_unit > 0.0)) throw InvalidArgument("back_project: metres_per_unit must be positive");
  if (!pixel.allFinite() || pixel.x() < 0 || pixel.y() < 0 || pixel.x() >= depth.width || pixel.y() >= depth.height) {
    out.status = DepthStatus::kOutside;
    return out;
  }
  const int px = static_cast<int>(pixel.x()), py = static_cast<int>(pixel.y());
  double d = detail::depth_sample(depth, px, py, options);
  out.status = DepthStatus::kValid;
  if (d == 0.0) {  // a hole: the nearest valid sample within the radius (Chebyshev rings outwards)
    out.status = DepthStatus::kHole;
    for (int r = 1; r <= options.search_radius && d == 0.0; ++r) {
      double best = INFINITY;
      for (int y = py - r; y <= py + r; ++y) {
        for (int x = px - r; x <= px + r; ++x) {
          if (std::max(std::abs(x - px), std::abs(y - py)) != r || x < 0 || y < 0 || x >= depth.width ||
              y >= depth.height)
            continue;
          const double s = detail::depth_sample(depth, x, y, options);
          const double dist2 = static_cast<double>((x - px) * (x - px) + (y - py) * (y - py));
          if (s > 0.0 && dist2 < best) best = dist2, d = s;
        }
      }
    }
    if (d == 0.0) return out;
    out.status = DepthStatus::kFilled;
  } else if (options.neighbourhood > 0) {  // a flying pixel: valid neighbours, but few share its depth
    int valid = 0, agreeing = 0;
    const double tolerance = options.flying_tolerance + 0.02 * d;
    for (int y = py - options.neighbourhood; y <= py + options.neighbourhood; ++y)
      for (int x = px - options.neighbourhood; x <= px + options.neighbourhood; ++x) {
        if ((x == px && y == py) || x < 0 || y < 0 || x >= depth.width || y >= depth.height) continue;
        const double s = detail::depth_sample(depth, x, y, options);
        if (s <= 0.0) continue;
        ++valid;
        agreeing += std::abs(s - d) <= tolerance;
      }
    if (valid >= 3 && agreeing < options.min_agreeing) {
      out.status = DepthStatus::kFlying;
      return out;
    }
  }
  out.depth = d;
  const Eigen::Vector2d xn = camera.normalize(pixel);
  out.point = Eigen::Vector3d(xn.x() * d, xn.y() * d, d);
  return out;
}

}  // namespace t2a::geometry
