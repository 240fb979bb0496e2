// Goal-image endpoint refinement: where the track model says a point moves, look for that point's patch of the
// start image in the goal image and, where the match is unambiguous, move the track's end there (and its earlier
// steps in proportion). The model decides which points move and roughly how; the start and goal images say
// precisely where to, as a point tracker's correlation does. A small object covers a handful of grid points whose
// predicted endpoints can be tens of pixels off, which no rigid fit of them can repair.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/image.hpp>
#include <track2act/core/tracks.hpp>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace t2a::predict {

struct EndpointRefinementOptions {
  int patch_radius = 4;                 // px: (2r + 1)^2 patches, every colour channel
  double search_radius_fraction = 0.3;  // of the image's larger side, around the point's start
  double min_motion = 2.0;              // px: points the model moves less than this are left alone
  double min_ncc = 0.9;                 // zero-mean normalised cross-correlation of the best match
  double min_margin = 0.02;             // the best match must beat the best one farther than 2r away by this
  double min_patch_std = 4.0;           // grey levels: flat patches (no texture) are left alone
};

struct EndpointRefinementReport {
  int considered = 0;  // points the model moves
  int refined = 0;     // of those, moved to their match
};

namespace detail {

// Zero-mean patch of `image` around (x, y) (every channel) and its norm; false when it does not fit.
inline bool zero_mean_patch(const io::Image& image, int x, int y, int r, std::vector<float>& out, float& norm) {
  if (x - r < 0 || y - r < 0 || x + r >= image.width || y + r >= image.height) return false;
  out.clear();
  double sum = 0.0;
  for (int dy = -r; dy <= r; ++dy) {
    for (int dx = -r; dx <= r; ++dx) {
      for (int c = 0; c < image.channels; ++c) {
        out.push_back(static_cast<float>(image.at(x + dx, y + dy, c)));
        sum += out.back();
      }
    }
  }
  const float mean = static_cast<float>(sum / static_cast<double>(out.size()));
  double sq = 0.0;
  for (float& v : out) {
    v -= mean;
    sq += static_cast<double>(v) * v;
  }
  norm = static_cast<float>(std::sqrt(sq));
  return true;
}

}  // namespace detail

// Refines `tracks` (pixels of `start`) in place against `goal` (same size). Returns how many points it moved.
inline EndpointRefinementReport refine_endpoints(const io::Image& start, const io::Image& goal, Tracks& tracks,
                                                 const EndpointRefinementOptions& options = {}) {
  if (start.empty() || start.size() != goal.size() || start.channels != goal.channels) {
    throw InvalidArgument("refine_endpoints: the start and goal images must be non-empty and of the same size");
  }
  if (tracks.image_size() != start.size()) {
    throw InvalidArgument("refine_endpoints: the tracks are in pixels of a " +
                          std::to_string(tracks.image_size().width) + "x" + std::to_string(tracks.image_size().height) +
                          " image, the images are " + std::to_string(start.width) + "x" + std::to_string(start.height));
  }
  if (options.patch_radius < 1 || !(options.search_radius_fraction > 0.0)) {
    throw InvalidArgument("refine_endpoints: patch_radius must be >= 1 and search_radius_fraction positive");
  }
  const int r = options.patch_radius, H = tracks.horizon(), last = H - 1;
  const int search =
      static_cast<int>(std::lround(options.search_radius_fraction * std::max(start.width, start.height)));
  const int side = 2 * r + 1;
  const int C = goal.channels, W = goal.width, row = side * C;
  const size_t n = static_cast<size_t>(side) * static_cast<size_t>(row);
  // The goal as floats and the integral images of its channel sums and squares: every window's mean and norm in
  // O(1), so that a window costs one dot product with the start patch.
  std::vector<float> g(goal.pixels.begin(), goal.pixels.end());
  std::vector<double> sum(static_cast<size_t>(W + 1) * (goal.height + 1), 0.0), sq(sum.size(), 0.0);
  for (int y = 0; y < goal.height; ++y) {
    for (int x = 0; x < W; ++x) {
      double v = 0.0, v2 = 0.0;
      for (int c = 0; c < C; ++c) {
        const double q = goal.at(x, y, c);
        v += q, v2 += q * q;
      }
      const size_t i = static_cast<size_t>(y + 1) * (W + 1) + (x + 1);
      sum[i] = v + sum[i - 1] + sum[i - (W + 1)] - sum[i - (W + 1) - 1];
      sq[i] = v2 + sq[i - 1] + sq[i - (W + 1)] - sq[i - (W + 1) - 1];
    }
  }
  auto box = [&](const std::vector<double>& I, int x, int y) {  // over the window centred at (x, y)
    const size_t x0 = static_cast<size_t>(x - r), x1 = static_cast<size_t>(x + r + 1);
    const size_t y0 = static_cast<size_t>(y - r) * (W + 1), y1 = static_cast<size_t>(y + r + 1) * (W + 1);
    return I[y1 + x1] - I[y0 + x1] - I[y1 + x0] + I[y0 + x0];
  };
  EndpointRefinementReport report;
  std::vector<float> a, scores;  // buffers reused by every point
  a.reserve(n);
  for (int p = 0; p < tracks.num_points() && last > 0; ++p) {
    const double x0 = tracks.x(p, 0), y0 = tracks.y(p, 0);
    const double ex = tracks.x(p, last), ey = tracks.y(p, last);
    if (!(std::hypot(ex - x0, ey - y0) >= options.min_motion)) continue;
    ++report.considered;
    const int qx = static_cast<int>(std::lround(x0)), qy = static_cast<int>(std::lround(y0));
    float an = 0.0f;
    if (!detail::zero_mean_patch(start, qx, qy, r, a, an)) continue;
    if (an / std::sqrt(static_cast<float>(n)) < options.min_patch_std) continue;
    // Every window's score, then the best and the best farther than 2r from it (a repeated texture: ambiguous).
    const int x_lo = std::max(r, qx - search), x_hi = std::min(W - 1 - r, qx + search);
    const int y_lo = std::max(r, qy - search), y_hi = std::min(goal.height - 1 - r, qy + search);
    if (x_lo > x_hi || y_lo > y_hi) continue;
    const int w = x_hi - x_lo + 1;
    scores.assign(static_cast<size_t>(w) * static_cast<size_t>(y_hi - y_lo + 1), -2.0f);
    double best = -2.0;
    int bx = 0, by = 0;
    for (int y = y_lo; y <= y_hi; ++y) {
      for (int x = x_lo; x <= x_hi; ++x) {
        const double s1 = box(sum, x, y), var = box(sq, x, y) - s1 * s1 / static_cast<double>(n);
        if (!(var > 1e-6)) continue;
        // a is zero-mean, so a . (g - mean) = a . g.
        double dot = 0.0;
        const float* ap = a.data();
        for (int dy = -r; dy <= r; ++dy, ap += row) {
          const float* gp = g.data() + (static_cast<size_t>(y + dy) * W + static_cast<size_t>(x - r)) * C;
          float acc = 0.0f;
          for (int i = 0; i < row; ++i) acc += ap[i] * gp[i];
          dot += acc;
        }
        const double ncc = dot / (static_cast<double>(an) * std::sqrt(var));
        scores[static_cast<size_t>(y - y_lo) * w + (x - x_lo)] = static_cast<float>(ncc);
        if (ncc > best) best = ncc, bx = x, by = y;
      }
    }
    double second = -2.0;
    for (int y = y_lo; y <= y_hi; ++y) {
      for (int x = x_lo; x <= x_hi; ++x) {
        if (std::abs(x - bx) <= 2 * r && std::abs(y - by) <= 2 * r) continue;
        second = std::max(second, static_cast<double>(scores[static_cast<size_t>(y - y_lo) * w + (x - x_lo)]));
      }
    }
    if (best < options.min_ncc || best - second < options.min_margin) continue;
    // Sub-pixel: a parabola through the best score and its neighbours, along x and along y.
    auto at = [&](int x, int y) { return static_cast<double>(scores[static_cast<size_t>(y - y_lo) * w + (x - x_lo)]); };
    auto vertex = [](double m, double c, double p) {
      const double d = m - 2.0 * c + p;
      return d < 0.0 ? std::clamp(0.5 * (m - p) / d, -0.5, 0.5) : 0.0;
    };
    const double sx = bx > x_lo && bx < x_hi ? vertex(at(bx - 1, by), best, at(bx + 1, by)) : 0.0;
    const double sy = by > y_lo && by < y_hi ? vertex(at(bx, by - 1), best, at(bx, by + 1)) : 0.0;
    const double dx = bx + sx - ex, dy = by + sy - ey;
    for (int t = 1; t <= last; ++t) {
      const double s = static_cast<double>(t) / last;
      tracks.x(p, t) = static_cast<float>(tracks.x(p, t) + s * dx);
      tracks.y(p, t) = static_cast<float>(tracks.y(p, t) + s * dy);
    }
    ++report.refined;
  }
  return report;
}

}  // namespace t2a::predict
