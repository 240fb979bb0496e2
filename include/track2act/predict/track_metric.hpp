// The paper's track metric Δ: δ^x_t is the fraction of points whose predicted position at step t lies within x
// pixels (Euclidean distance < x, as TAP-Vid's δ^x) of the ground truth; Δ is the mean of δ^x_t over
// x = 1..10 px and the predicted steps t = 1..H-1 (step 0 is the given query point). Range 0..1. Predictions in
// another image size are rescaled to the ground truth's before comparing.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/tracks.hpp>

#include <array>
#include <cmath>
#include <string>

namespace t2a::predict {

struct TrackMetric {
  double delta = 0.0;                // Δ
  std::array<double, 10> delta_x{};  // δ^x averaged over steps, x = 1..10
};

inline TrackMetric track_metric(const Tracks& predicted, const Tracks& ground_truth) {
  if (predicted.num_points() != ground_truth.num_points() || predicted.horizon() != ground_truth.horizon()) {
    throw ShapeError("track_metric: prediction has " + std::to_string(predicted.num_points()) + " points x " +
                     std::to_string(predicted.horizon()) + " steps, ground truth " +
                     std::to_string(ground_truth.num_points()) + " x " + std::to_string(ground_truth.horizon()));
  }
  const int P = ground_truth.num_points(), H = ground_truth.horizon();
  if (P < 1 || H < 2) throw InvalidArgument("track_metric: need at least one point and two steps");
  const Tracks pred =
      predicted.image_size() == ground_truth.image_size() ? predicted : rescaled(predicted, ground_truth.image_size());
  TrackMetric m;
  for (int t = 1; t < H; ++t) {
    for (int p = 0; p < P; ++p) {
      const double dx = static_cast<double>(pred.x(p, t)) - ground_truth.x(p, t);
      const double dy = static_cast<double>(pred.y(p, t)) - ground_truth.y(p, t);
      const double d = std::sqrt(dx * dx + dy * dy);  // NaN counts as a miss
      for (int x = 1; x <= 10; ++x) {
        if (d < x) m.delta_x[static_cast<std::size_t>(x - 1)] += 1.0;
      }
    }
  }
  const double n = static_cast<double>(P) * (H - 1);
  for (auto& v : m.delta_x) {
    v /= n;
    m.delta += v / 10.0;
  }
  return m;
}

}  // namespace t2a::predict
