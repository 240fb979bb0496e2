// Trajectories of rigid transforms: resampling to another horizon by piecewise geodesic (constant
// twist) interpolation on SE(3) between consecutive keyframes. Keyframes are evenly spaced in time.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/geometry/se3.hpp>

#include <cmath>
#include <string>
#include <vector>

namespace t2a::geometry {

// `count` poses evenly spaced over the same time span as `keyframes` (first and last are kept):
// pose k sits at s = k (H - 1) / (count - 1) keyframe intervals and is interpolated between keyframes
// floor(s) and floor(s) + 1 along the geodesic a exp(f log(a^-1 b)).
inline std::vector<Se3d> resample_trajectory(const std::vector<Se3d>& keyframes, int count) {
  if (keyframes.empty()) throw InvalidArgument("resample_trajectory: no keyframes");
  if (count < 1) throw InvalidArgument("resample_trajectory: count must be >= 1, got " + std::to_string(count));
  std::vector<Se3d> out;
  const int H = static_cast<int>(keyframes.size());
  if (H == 1 || count == 1) {
    out.assign(static_cast<size_t>(count), keyframes.front());
    if (count == 1) out.back() = keyframes.front();
    return out;
  }
  for (int k = 0; k < count; ++k) {
    const double s = static_cast<double>(k) * (H - 1) / (count - 1);
    const int i = std::min(static_cast<int>(std::floor(s)), H - 2);
    const double f = s - i;
    out.push_back(interpolate(keyframes[static_cast<size_t>(i)], keyframes[static_cast<size_t>(i + 1)], f));
  }
  return out;
}

}  // namespace t2a::geometry
