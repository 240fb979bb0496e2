// predict::median_tracks: several sampled Tracks of the same query points -> one Tracks whose every coordinate
// (point p, step t, x or y) is the median of that coordinate over the samples (for an even count, the mean of the
// two middle values); a point is visible at a step when more than half of the samples say so. It pulls the points
// of a large object together; where the samples disagree in direction (small objects) the median moves less than
// any sample (docs/design.md §3, "samples"; docs/results.md has both measured).
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/tracks.hpp>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace t2a::predict {

inline Tracks median_tracks(const std::vector<Tracks>& samples) {
  if (samples.empty()) throw InvalidArgument("median_tracks: no samples");
  const Tracks& first = samples.front();
  for (std::size_t k = 1; k < samples.size(); ++k) {
    const Tracks& s = samples[k];
    if (s.num_points() != first.num_points() || s.horizon() != first.horizon() ||
        s.image_size() != first.image_size()) {
      throw ShapeError("median_tracks: sample " + std::to_string(k) + " has " + std::to_string(s.num_points()) +
                       " points x " + std::to_string(s.horizon()) + " steps, sample 0 " +
                       std::to_string(first.num_points()) + " x " + std::to_string(first.horizon()) +
                       " (or another image size)");
    }
  }
  if (samples.size() == 1) return first;

  const std::size_t K = samples.size(), n = first.data().size();
  Tracks out(first.num_points(), first.horizon(), first.image_size());
  std::vector<float> values(K);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t k = 0; k < K; ++k) values[k] = samples[k].data()[i];
    const std::size_t mid = K / 2;
    std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(mid), values.end());
    float median = values[mid];
    if (K % 2 == 0) {
      const float below = *std::max_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(mid));
      median = 0.5f * (below + median);
    }
    out.data()[i] = median;
  }

  const bool any_visibility =
      std::any_of(samples.begin(), samples.end(), [](const Tracks& s) { return s.has_visibility(); });
  if (any_visibility) {
    std::vector<std::uint8_t> visible(static_cast<std::size_t>(first.num_points()) *
                                      static_cast<std::size_t>(first.horizon()));
    for (int p = 0; p < first.num_points(); ++p) {
      for (int t = 0; t < first.horizon(); ++t) {
        std::size_t votes = 0;
        for (const Tracks& s : samples) votes += s.visible(p, t) ? 1 : 0;
        visible[static_cast<std::size_t>(p) * static_cast<std::size_t>(first.horizon()) + static_cast<std::size_t>(t)] =
            2 * votes > K ? 1 : 0;
      }
    }
    out.set_visibility(std::move(visible));
  }
  return out;
}

}  // namespace t2a::predict
