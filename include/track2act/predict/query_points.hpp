// Where to ask for tracks. The reference queries the default 20x20 grid (core/tracks.hpp), which puts only a
// handful of points on a small object; Algorithm 1 then has too few to find the object's rigid motion. With a
// static camera the goal image differs from the start exactly where the object is and where it will be, so
// change_focused_queries puts a share of the points there and spreads the rest uniformly over the image, the
// layout the small models are trained on ("object quarter" samples of t2a-make-dataset).
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/image.hpp>
#include <track2act/core/tracks.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

namespace t2a::predict {

struct ChangeQueryOptions {
  int grid = 20;                   // P = grid * grid points, and the fallback grid
  double focused_fraction = 0.25;  // share of P drawn where the images differ
  int cell = 4;                    // px: a pixel counts as changed only inside a changed cell x cell block
  double min_change = 0.1;         // mean absolute difference per channel, 0..1, that marks a pixel / cell changed
  int min_changed_pixels = 16;     // fewer: nothing usable changed, the default grid is returned
  unsigned seed = 0;               // the same images and seed give the same points
};

struct QueryPoints {
  Points2f points;         // P x 2, pixels of the start image
  int focused = 0;         // points drawn in the changed region (0 when the grid was returned)
  int changed_pixels = 0;  // size of the changed region
  bool fell_back_to_grid = false;
};

namespace detail {

// Per pixel: the mean absolute difference over channels, 0..1.
inline std::vector<float> abs_difference(const io::Image& a, const io::Image& b) {
  std::vector<float> d(static_cast<size_t>(a.width) * static_cast<size_t>(a.height));
  const float scale = 1.0f / (255.0f * static_cast<float>(a.channels));
  for (size_t i = 0; i < d.size(); ++i) {
    int sum = 0;
    for (int c = 0; c < a.channels; ++c) {
      const size_t k = i * static_cast<size_t>(a.channels) + static_cast<size_t>(c);
      sum += std::abs(static_cast<int>(a.pixels[k]) - static_cast<int>(b.pixels[k]));
    }
    d[i] = static_cast<float>(sum) * scale;
  }
  return d;
}

// Pixels above the threshold whose cell (cell x cell block) is above it on average too: isolated noisy
// pixels do not count, the object's edges do.
inline std::vector<int> changed_pixels(const std::vector<float>& diff, int width, int height, int cell, double thr) {
  const auto at = [&](int x, int y) {
    return diff[static_cast<size_t>(y) * static_cast<size_t>(width) + static_cast<size_t>(x)];
  };
  std::vector<int> out;
  for (int cy = 0; cy < height; cy += cell) {
    for (int cx = 0; cx < width; cx += cell) {
      const int x1 = std::min(cx + cell, width), y1 = std::min(cy + cell, height);
      double sum = 0.0;
      for (int y = cy; y < y1; ++y) {
        for (int x = cx; x < x1; ++x) sum += at(x, y);
      }
      if (sum < thr * (x1 - cx) * (y1 - cy)) continue;
      for (int y = cy; y < y1; ++y) {
        for (int x = cx; x < x1; ++x) {
          if (at(x, y) >= thr) out.push_back(y * width + x);
        }
      }
    }
  }
  return out;
}

}  // namespace detail

// Query points for the start image given the goal image (same size and channels). Falls back to the default
// grid when fewer than min_changed_pixels differ (nothing to focus on).
inline QueryPoints change_focused_queries(const io::Image& start, const io::Image& goal,
                                          const ChangeQueryOptions& o = {}) {
  if (start.empty() || goal.empty()) throw InvalidArgument("change_focused_queries: empty start or goal image");
  if (start.width != goal.width || start.height != goal.height || start.channels != goal.channels) {
    throw InvalidArgument("change_focused_queries: start image is " + std::to_string(start.width) + "x" +
                          std::to_string(start.height) + "x" + std::to_string(start.channels) + ", goal image " +
                          std::to_string(goal.width) + "x" + std::to_string(goal.height) + "x" +
                          std::to_string(goal.channels) + " (they must match)");
  }
  if (o.grid < 2) throw InvalidArgument("change_focused_queries: grid must be >= 2, got " + std::to_string(o.grid));
  if (!(o.focused_fraction >= 0.0 && o.focused_fraction <= 1.0)) {
    throw InvalidArgument("change_focused_queries: focused_fraction must be in [0, 1], got " +
                          std::to_string(o.focused_fraction));
  }
  if (o.cell < 1) throw InvalidArgument("change_focused_queries: cell must be >= 1 px");
  if (!(o.min_change > 0.0 && o.min_change <= 1.0)) {
    throw InvalidArgument("change_focused_queries: min_change must be in (0, 1], got " + std::to_string(o.min_change));
  }
  const int W = start.width, H = start.height, P = o.grid * o.grid;
  const auto changed = detail::changed_pixels(detail::abs_difference(start, goal), W, H, o.cell, o.min_change);
  QueryPoints q;
  q.changed_pixels = static_cast<int>(changed.size());
  if (q.changed_pixels < std::max(o.min_changed_pixels, 1)) {
    q.points = default_query_grid(start.size(), o.grid);
    q.fell_back_to_grid = true;
    return q;
  }
  std::mt19937 rng(o.seed);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  std::uniform_int_distribution<size_t> pick(0, changed.size() - 1);
  q.focused = static_cast<int>(std::lround(o.focused_fraction * P));
  std::vector<Eigen::Vector2f> points;
  points.reserve(static_cast<size_t>(P));
  for (int i = 0; i < q.focused; ++i) {
    const int px = changed[pick(rng)];
    // y is drawn before x, in statements of their own: the order in which g++ evaluated the arguments of the
    // former one-call form (argument order is unspecified), so every compiler now draws the same points.
    const float dy = unit(rng), dx = unit(rng);
    points.emplace_back(static_cast<float>(px % W) + dx, static_cast<float>(px / W) + dy);
  }
  while (static_cast<int>(points.size()) < P) {
    const float fy = unit(rng), fx = unit(rng);  // y first, as above
    points.emplace_back(static_cast<float>(W) * fx, static_cast<float>(H) * fy);
  }
  std::shuffle(points.begin(), points.end(), rng);  // as in training: no index says which points are focused
  q.points.resize(P, 2);
  for (int p = 0; p < P; ++p) q.points.row(p) = points[static_cast<size_t>(p)].transpose();
  return q;
}

}  // namespace t2a::predict
