// t2a::Tracks: P point tracks over H steps in pixel coordinates (step 0 = the query points), and the
// conversions to the reference model's layout (2H, P) with channel c = 2*t + k (k: 0 = x, 1 = y).
// See docs/design.md §3 for the conventions (normalisation range, default query grid).
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/types.hpp>

#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace t2a {

class Tracks {
 public:
  Tracks() = default;
  // P tracks of H steps, all coordinates zero, every point visible, referring to an image of `size`.
  Tracks(int num_points, int horizon, ImageSize size) : num_points_(num_points), horizon_(horizon), size_(size) {
    if (num_points < 0 || horizon < 1) {
      throw InvalidArgument("Tracks: need num_points >= 0 and horizon >= 1, got num_points = " +
                            std::to_string(num_points) + ", horizon = " + std::to_string(horizon));
    }
    if (size.width <= 0 || size.height <= 0) {
      throw InvalidArgument("Tracks: image size must be positive, got " + std::to_string(size.width) + "x" +
                            std::to_string(size.height));
    }
    xy_.assign(static_cast<size_t>(num_points) * static_cast<size_t>(horizon) * 2, 0.0f);
  }

  int num_points() const { return num_points_; }
  int horizon() const { return horizon_; }
  ImageSize image_size() const { return size_; }

  float& x(int p, int t) { return xy_[index(p, t)]; }
  float& y(int p, int t) { return xy_[index(p, t) + 1]; }
  float x(int p, int t) const { return xy_[index(p, t)]; }
  float y(int p, int t) const { return xy_[index(p, t) + 1]; }
  Eigen::Vector2f point(int p, int t) const { return {x(p, t), y(p, t)}; }
  void set_point(int p, int t, const Eigen::Vector2f& xy) {
    x(p, t) = xy.x();
    y(p, t) = xy.y();
  }

  // The query points (step 0), one per row.
  Points2f query_points() const {
    Points2f q(num_points_, 2);
    for (int p = 0; p < num_points_; ++p) q.row(p) = point(p, 0).transpose();
    return q;
  }

  // Coordinates in memory order (P, H, 2): point-major, then step, then x/y.
  const std::vector<float>& data() const { return xy_; }
  std::vector<float>& data() { return xy_; }

  // Optional visibility per point and step, (P, H) in memory order; empty means all visible.
  bool has_visibility() const { return !visible_.empty(); }
  bool visible(int p, int t) const { return visible_.empty() || visible_[flat(p, t)] != 0; }
  void set_visible(int p, int t, bool v) {
    if (visible_.empty()) visible_.assign(static_cast<size_t>(num_points_) * static_cast<size_t>(horizon_), 1);
    visible_[flat(p, t)] = v ? 1 : 0;
  }
  const std::vector<std::uint8_t>& visibility() const { return visible_; }
  // Replaces the visibility; `v` must hold P*H entries, or be empty (all visible).
  void set_visibility(std::vector<std::uint8_t> v) {
    if (!v.empty() && v.size() != static_cast<size_t>(num_points_) * static_cast<size_t>(horizon_)) {
      throw ShapeError("Tracks::set_visibility: expected " + std::to_string(num_points_ * horizon_) +
                       " entries (P*H), got " + std::to_string(v.size()));
    }
    visible_ = std::move(v);
  }

  // True when every coordinate is finite.
  bool all_finite() const {
    for (float v : xy_)
      if (!std::isfinite(v)) return false;
    return true;
  }

 private:
  size_t flat(int p, int t) const {
    if (p < 0 || p >= num_points_ || t < 0 || t >= horizon_) {
      throw InvalidArgument("Tracks: index (point " + std::to_string(p) + ", step " + std::to_string(t) + ") outside " +
                            std::to_string(num_points_) + " points x " + std::to_string(horizon_) + " steps");
    }
    return static_cast<size_t>(p) * static_cast<size_t>(horizon_) + static_cast<size_t>(t);
  }
  size_t index(int p, int t) const { return 2 * flat(p, t); }

  int num_points_ = 0;
  int horizon_ = 1;
  ImageSize size_{};
  std::vector<float> xy_;              // (P, H, 2)
  std::vector<std::uint8_t> visible_;  // (P, H) or empty
};

// ---- The reference model's layout -------------------------------------------------------------

// Tracks as the model's (2H, P) tensor, in the tracks' own pixel units: row c = 2*t + k holds
// coordinate k (0 = x, 1 = y) of step t for every point, so rows 0 and 1 are the query points.
inline MatrixRowF to_model_layout(const Tracks& tracks) {
  const int P = tracks.num_points(), H = tracks.horizon();
  MatrixRowF out(2 * H, P);
  for (int p = 0; p < P; ++p) {
    for (int t = 0; t < H; ++t) {
      out(2 * t, p) = tracks.x(p, t);
      out(2 * t + 1, p) = tracks.y(p, t);
    }
  }
  return out;
}

// Inverse of to_model_layout: a (2H, P) tensor in pixel units of an image of `size`.
inline Tracks tracks_from_model_layout(const MatrixRowF& channels, ImageSize size) {
  if (channels.rows() < 2 || channels.rows() % 2 != 0) {
    throw ShapeError("tracks_from_model_layout: expected (2H, P) with an even number of rows >= 2, got (" +
                     std::to_string(channels.rows()) + ", " + std::to_string(channels.cols()) + ")");
  }
  const int H = static_cast<int>(channels.rows() / 2), P = static_cast<int>(channels.cols());
  Tracks tracks(P, H, size);
  for (int p = 0; p < P; ++p) {
    for (int t = 0; t < H; ++t) {
      tracks.x(p, t) = channels(2 * t, p);
      tracks.y(p, t) = channels(2 * t + 1, p);
    }
  }
  return tracks;
}

// Affine map of pixel coordinates to [-1, 1]: n = 2 (u - lo) / (hi - lo) - 1. The reference uses
// lo = 0, hi = 96 for coordinates in the 128x128 model image (so the image spans [-1, 1.67]).
struct CoordinateNormalization {
  float lo = 0.0f;
  float hi = 96.0f;

  float normalize(float u) const { return 2.0f * (u - lo) / (hi - lo) - 1.0f; }
  float denormalize(float n) const { return (n + 1.0f) * 0.5f * (hi - lo) + lo; }

  void validate() const {
    if (!(std::isfinite(lo) && std::isfinite(hi) && hi > lo)) {
      throw InvalidArgument("CoordinateNormalization: need finite lo < hi, got lo = " + std::to_string(lo) +
                            ", hi = " + std::to_string(hi));
    }
  }
};

// Applies normalize / denormalize to every entry of a matrix, in place.
inline void normalize_coordinates(MatrixRowF& m, const CoordinateNormalization& n) {
  n.validate();
  m = m.unaryExpr([&](float u) { return n.normalize(u); });
}
inline void denormalize_coordinates(MatrixRowF& m, const CoordinateNormalization& n) {
  n.validate();
  m = m.unaryExpr([&](float v) { return n.denormalize(v); });
}

// ---- Resolutions, query grid, displacement ----------------------------------------------------

// Pixel coordinates in an image of size `from` mapped to one of size `to` (x by W'/W, y by H'/H).
inline Points2f rescale_points(const Points2f& points, ImageSize from, ImageSize to) {
  if (from.width <= 0 || from.height <= 0 || to.width <= 0 || to.height <= 0) {
    throw InvalidArgument("rescale_points: image sizes must be positive");
  }
  Points2f out = points;
  out.col(0) *= static_cast<float>(to.width) / static_cast<float>(from.width);
  out.col(1) *= static_cast<float>(to.height) / static_cast<float>(from.height);
  return out;
}

// The same tracks expressed in an image of size `to`; visibility is kept.
inline Tracks rescaled(const Tracks& tracks, ImageSize to) {
  if (to.width <= 0 || to.height <= 0) {
    throw InvalidArgument("rescaled: target image size must be positive, got " + std::to_string(to.width) + "x" +
                          std::to_string(to.height));
  }
  const float sx = static_cast<float>(to.width) / static_cast<float>(tracks.image_size().width);
  const float sy = static_cast<float>(to.height) / static_cast<float>(tracks.image_size().height);
  Tracks out(tracks.num_points(), tracks.horizon(), to);
  for (int p = 0; p < tracks.num_points(); ++p) {
    for (int t = 0; t < tracks.horizon(); ++t) {
      out.x(p, t) = tracks.x(p, t) * sx;
      out.y(p, t) = tracks.y(p, t) * sy;
    }
  }
  out.set_visibility(tracks.visibility());
  return out;
}

// Moves track p's end to (x, y) and its steps after the query in proportion to their index (the query stays).
inline void move_track_end(Tracks& tracks, int p, double x, double y) {
  const int last = tracks.horizon() - 1;
  const double dx = x - tracks.x(p, last), dy = y - tracks.y(p, last);
  for (int t = 1; t <= last; ++t) {
    const double s = static_cast<double>(t) / last;
    tracks.x(p, t) = static_cast<float>(tracks.x(p, t) + s * dx);
    tracks.y(p, t) = static_cast<float>(tracks.y(p, t) + s * dy);
  }
}

// Track p made still: every step at its start.
inline void make_track_still(Tracks& tracks, int p) {
  for (int t = 1; t < tracks.horizon(); ++t) tracks.x(p, t) = tracks.x(p, 0), tracks.y(p, t) = tracks.y(p, 0);
}

// The reference's default query points: a g x g grid with a margin s = width / 64 on every side,
// x_i = s + i/(g-1) (W - 2s), y_j = s + j/(g-1) (H - 2s); point index j*g + i (x varies fastest).
inline Points2f default_query_grid(ImageSize size, int grid = 20) {
  if (size.width <= 0 || size.height <= 0) {
    throw InvalidArgument("default_query_grid: image size must be positive");
  }
  if (grid < 2) throw InvalidArgument("default_query_grid: grid must be >= 2, got " + std::to_string(grid));
  const double W = size.width, H = size.height, s = W / 64.0;
  Points2f points(grid * grid, 2);
  for (int j = 0; j < grid; ++j) {
    for (int i = 0; i < grid; ++i) {
      points(j * grid + i, 0) = static_cast<float>(s + static_cast<double>(i) / (grid - 1) * (W - 2 * s));
      points(j * grid + i, 1) = static_cast<float>(s + static_cast<double>(j) / (grid - 1) * (H - 2 * s));
    }
  }
  return points;
}

// Per point: the largest distance from its query point over all steps, in pixels.
inline Eigen::VectorXf max_displacement(const Tracks& tracks) {
  Eigen::VectorXf d = Eigen::VectorXf::Zero(tracks.num_points());
  for (int p = 0; p < tracks.num_points(); ++p) {
    for (int t = 1; t < tracks.horizon(); ++t) d[p] = std::max(d[p], (tracks.point(p, t) - tracks.point(p, 0)).norm());
  }
  return d;
}

// Per point: the distance between its last and its first position, in pixels.
inline Eigen::VectorXf final_displacement(const Tracks& tracks) {
  Eigen::VectorXf d(tracks.num_points());
  const int last = tracks.horizon() - 1;
  for (int p = 0; p < tracks.num_points(); ++p) d[p] = (tracks.point(p, last) - tracks.point(p, 0)).norm();
  return d;
}

}  // namespace t2a
