// Goal alignment: when the camera moved between the start and the goal image (a hand camera, a camera bumped or
// re-mounted), register the goal onto the start's view of the still scene before anything compares the two.
// The track model, the endpoint refinement, the change rules and the residual policy all assume one camera: with
// the goal taken 2 cm and 2 degrees away, every background point seems to move by 10-25 px.
//
// The camera's motion is measured, not assumed: grey patches of the start image on a grid are looked for in the
// goal (normalised cross-correlation, coarse to fine), lifted to 3D with the start's depth, and robust PnP
// (geometry/pnp.hpp) finds the one rigid motion that most of them agree on, which is the camera's because most of
// a scene stands still; the moved object's patches are its outliers. The goal is then resampled pixel by pixel
// through the start's depth (not a homography: a 2 cm shift at 0.6 m gives objects and the table 4 px of
// parallax), so that a still point has the same pixel in both images and the moved object stays where the goal
// shows it.
//
// The motion is applied only when it is supported (enough inliers, most of the matches, spread over the image) and
// moves the scene by at least min_shift_px; otherwise the goal is returned as it came (the same bytes) and the
// report says why. Pixel convention: pixel (x, y) covers [x, x + 1) x [y, y + 1), its centre at (x + 0.5, y + 0.5),
// as geometry::PinholeCamera with cx = width / 2 has it.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/image.hpp>
#include <track2act/geometry/camera.hpp>
#include <track2act/geometry/depth.hpp>
#include <track2act/geometry/pnp.hpp>
#include <track2act/geometry/se3.hpp>
#include <track2act/predict/endpoint_refinement.hpp>  // detail::median_of, detail::parabola_vertex

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

namespace t2a::predict {

struct GoalAlignmentOptions {
  // The coarse level: the images halved until their larger side is at most coarse_max_side; there, patches on a
  // grid of coarse_step px are looked for within search_radius_fraction of the image around their start (a camera
  // turned by 2 degrees and moved by 2 cm moves a 0.6 m scene by up to 25 px in a 256-px image at 40 degrees).
  int coarse_max_side = 160;
  int coarse_step = 4;
  int coarse_patch_radius = 3;
  double search_radius_fraction = 0.15;
  // The fine level (full resolution): patches on a grid of fine_step px, looked for within refine_radius px of where
  // the coarse motion puts them.
  int fine_step = 6;
  int fine_patch_radius = 4;
  int refine_radius = 3;
  double min_ncc = 0.9;              // of a match (grey, zero-mean, normalised: exposure changes cancel)
  double min_margin = 0.02;          // coarse level: the best must beat the best window farther than 2r away by this
  double min_patch_std = 4.0;        // grey levels: flat patches are not looked for
  double inlier_px = 1.0;            // PnP's threshold at full resolution (the coarse level: 2 coarse px)
  int min_inliers = 30;              // fewer: the motion is not measured
  double min_inlier_fraction = 0.5;  // of the fine matches: the still scene must be most of what matched
  int min_cells = 6;                 // of a 4 x 4 division of the image, cells holding 2 inliers or more (one object
                                     // that moved covers one or two: its motion is not the camera's)
  double min_shift_px = 0.5;         // the median inlier moves less: the camera stood still, the goal is left as it is
  int depth_search_radius = 8;       // px: a start pixel without depth takes the nearest within this, else the median
  double metres_per_unit = 1.0;      // of the depth image: 1 for float metres, 0.001 for uint16 millimetres
  // Where the goal was resampled, the pipeline plans twice: the object's track ends moved to where the start camera
  // would see them at the first plan's motion (moved_point_in_start_view), then the plan made again from them.
  bool correct_parallax = true;
};

struct GoalAlignmentReport {
  bool measured = false;         // a motion of the camera was found (it may be too small to apply)
  bool applied = false;          // the goal was resampled onto the start's view
  geometry::Se3d start_to_goal;  // camera motion: a point X in the start camera's frame is at R X + t in the goal's
  int coarse_matches = 0, matches = 0, inliers = 0;
  int cells = 0;                  // of the 4 x 4 division holding 2 inliers or more
  double rms_px = 0.0;            // PnP's, over the inliers
  double shift_px = 0.0;          // median image motion of the inliers
  double outside_fraction = 0.0;  // of the aligned goal's pixels that the goal did not see (they take the start's)
  std::string message;            // what was found, or why nothing was applied
};

namespace detail {

// The 2 x 2 pixels around a continuous position (u, v) of a width x height grid (pixel centres at + 0.5) and the
// weights of the far column and row.
struct BilinearCell {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  double fx = 0.0, fy = 0.0;
  template <class At>  // at(x, y): the value at a pixel
  auto blend(At at) const {
    return (1 - fx) * (1 - fy) * at(x0, y0) + fx * (1 - fy) * at(x1, y0) + (1 - fx) * fy * at(x0, y1) +
           fx * fy * at(x1, y1);
  }
};

// False outside the hull of the pixel centres.
inline bool bilinear_cell(double u, double v, int width, int height, BilinearCell& c) {
  const double x = u - 0.5, y = v - 0.5;
  if (!(x >= 0.0 && y >= 0.0 && x <= width - 1 && y <= height - 1)) return false;
  c.x0 = std::min(static_cast<int>(x), std::max(width - 2, 0));
  c.y0 = std::min(static_cast<int>(y), std::max(height - 2, 0));
  c.x1 = std::min(c.x0 + 1, width - 1), c.y1 = std::min(c.y0 + 1, height - 1);
  c.fx = x - c.x0, c.fy = y - c.y0;
  return true;
}

}  // namespace detail

// Where each pixel of the aligned goal was taken from in the goal image: the start pixel lifted with the start's
// depth and seen from the goal camera. The start's depth is the scene's at the start, so a point of the moved object
// that the aligned goal shows at p is at goal_pixel(p) in the goal but, where the object now stands higher or lower
// than what stood there at the start, not at p in the start camera's view (moved_point_in_start_view).
struct AlignmentMap {
  int width = 0, height = 0;
  std::vector<Eigen::Vector2f> goal_pixels;  // width x height, row-major; NaN where the goal camera does not see it

  bool empty() const { return goal_pixels.empty(); }
  // Bilinear in the map at a continuous position of the aligned goal (pixel centres at + 0.5; within the image's
  // outer half pixel, the border's value); NaN outside the image or next to a pixel the goal camera does not see.
  Eigen::Vector2d goal_pixel(const Eigen::Vector2d& p) const {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    detail::BilinearCell c;
    if (empty() || !(p.x() >= 0.0 && p.y() >= 0.0 && p.x() <= width && p.y() <= height) ||
        !detail::bilinear_cell(std::clamp(p.x(), 0.5, width - 0.5), std::clamp(p.y(), 0.5, height - 0.5), width, height,
                               c)) {
      return {nan, nan};
    }
    auto at = [&](int u, int v) { return goal_pixels[static_cast<size_t>(v) * width + u].cast<double>(); };
    return c.blend(at);
  }
};

struct GoalAlignment {
  io::Image goal;  // the goal as the start camera would have seen it (the input itself when nothing was applied)
  GoalAlignmentReport report;
  AlignmentMap map;  // where `applied`: where each pixel of `goal` came from in the input goal
};

// Where the start camera would see a point of the moved object that the aligned goal shows at `aligned`: on the goal
// camera's ray through the goal pixel it came from (`alignment.map`), at the depth that `at_goal` (the point's
// position at the goal, in the start camera's frame: the object's motion applied to its start position) has in the
// goal camera. The aligned goal placed it with the depth of what stood at `aligned` at the start, which for a 15 cm
// jug on a table seen from 0.6 m, the camera moved by 2 cm, is up to 4 px off. NaN where the map has no value or
// the point is behind either camera.
inline Eigen::Vector2d moved_point_in_start_view(const GoalAlignment& alignment, const geometry::PinholeCamera& camera,
                                                 const Eigen::Vector2d& aligned, const Eigen::Vector3d& at_goal) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const Eigen::Vector2d u = alignment.map.goal_pixel(aligned);
  const geometry::Se3d& to_goal = alignment.report.start_to_goal;
  const double z = (to_goal * at_goal).z();
  if (!u.allFinite() || !(z > 0.0)) return {nan, nan};
  const Eigen::Vector2d xn = camera.normalize(u);
  const Eigen::Vector3d X = to_goal.inverse() * Eigen::Vector3d(xn.x() * z, xn.y() * z, z);
  if (!(X.z() > 0.0)) return {nan, nan};
  return camera.project(X);
}

namespace detail {

// One grey level of the pyramid (the mean of the colour channels) and the integral images of it and its square.
struct GreyLevel {
  int width = 0, height = 0, scale = 1;  // scale: full-resolution pixels per pixel of this level
  std::vector<float> v;
  std::vector<double> sum, sq;  // (width + 1) x (height + 1)

  float at(int x, int y) const { return v[static_cast<size_t>(y) * width + x]; }
  double box(const std::vector<double>& I, int x, int y, int r) const {
    const size_t W = static_cast<size_t>(width) + 1;
    const size_t x0 = static_cast<size_t>(x - r), x1 = static_cast<size_t>(x + r + 1);
    const size_t y0 = static_cast<size_t>(y - r) * W, y1 = static_cast<size_t>(y + r + 1) * W;
    return I[y1 + x1] - I[y0 + x1] - I[y1 + x0] + I[y0 + x0];
  }
  void integrate() {
    const size_t W = static_cast<size_t>(width) + 1;
    sum.assign(W * static_cast<size_t>(height + 1), 0.0);
    sq.assign(sum.size(), 0.0);
    for (int y = 0; y < height; ++y) {
      for (int x = 0; x < width; ++x) {
        const double q = at(x, y);
        const size_t i = static_cast<size_t>(y + 1) * W + static_cast<size_t>(x + 1);
        sum[i] = q + sum[i - 1] + sum[i - W] - sum[i - W - 1];
        sq[i] = q * q + sq[i - 1] + sq[i - W] - sq[i - W - 1];
      }
    }
  }
};

inline GreyLevel grey_of(const io::Image& image) {
  GreyLevel g;
  g.width = image.width, g.height = image.height;
  g.v.resize(static_cast<size_t>(g.width) * g.height);
  const int C = std::min(image.channels, 3);
  for (int y = 0; y < g.height; ++y) {
    for (int x = 0; x < g.width; ++x) {
      float s = 0.0f;
      for (int c = 0; c < C; ++c) s += image.at(x, y, c);
      g.v[static_cast<size_t>(y) * g.width + x] = s / static_cast<float>(C);
    }
  }
  return g;
}

// `fine` halved (2 x 2 means; an odd last row or column dropped) until its larger side is at most max_side.
inline GreyLevel coarse_of(const GreyLevel& fine, int max_side) {
  GreyLevel g = fine;
  while (std::max(g.width, g.height) > max_side && std::min(g.width, g.height) >= 32) {
    GreyLevel h;
    h.width = g.width / 2, h.height = g.height / 2, h.scale = g.scale * 2;
    h.v.resize(static_cast<size_t>(h.width) * h.height);
    for (int y = 0; y < h.height; ++y)
      for (int x = 0; x < h.width; ++x)
        h.v[static_cast<size_t>(y) * h.width + x] =
            0.25f * (g.at(2 * x, 2 * y) + g.at(2 * x + 1, 2 * y) + g.at(2 * x, 2 * y + 1) + g.at(2 * x + 1, 2 * y + 1));
    g = std::move(h);
  }
  return g;
}

// The zero-mean (2r + 1)^2 patch of `s` at (x, y) and its norm; false when it does not fit.
inline bool grey_patch(const GreyLevel& s, int x, int y, int r, std::vector<float>& out, double& norm) {
  if (x - r < 0 || y - r < 0 || x + r >= s.width || y + r >= s.height) return false;
  out.clear();
  double mean = 0.0;
  for (int dy = -r; dy <= r; ++dy)
    for (int dx = -r; dx <= r; ++dx) out.push_back(s.at(x + dx, y + dy)), mean += out.back();
  mean /= static_cast<double>(out.size());
  double sq = 0.0;
  for (float& q : out) q = static_cast<float>(q - mean), sq += static_cast<double>(q) * q;
  norm = std::sqrt(sq);
  return true;
}

struct GreyMatch {
  bool found = false;
  double x = 0.0, y = 0.0;  // the best window's centre, sub-pixel, in pixels of the level
};

// The window of `g` within `radius` of (cx, cy) whose NCC with the patch `a` (norm `an`) is best; found when it
// reaches min_ncc and, with a margin, beats every window farther than 2r from it by min_margin. `scores` is scratch.
inline GreyMatch best_window(const GreyLevel& g, const std::vector<float>& a, double an, int r, int cx, int cy,
                             int radius, double min_ncc, double min_margin, bool check_margin,
                             std::vector<float>& scores) {
  GreyMatch out;
  const int x_lo = std::max(r, cx - radius), x_hi = std::min(g.width - 1 - r, cx + radius);
  const int y_lo = std::max(r, cy - radius), y_hi = std::min(g.height - 1 - r, cy + radius);
  if (x_lo > x_hi || y_lo > y_hi || !(an > 0.0)) return out;
  const int w = x_hi - x_lo + 1, side = 2 * r + 1;
  const double n = static_cast<double>(side) * side;
  scores.assign(static_cast<size_t>(w) * static_cast<size_t>(y_hi - y_lo + 1), -2.0f);
  double best = -2.0;
  int bx = 0, by = 0;
  for (int y = y_lo; y <= y_hi; ++y) {
    for (int x = x_lo; x <= x_hi; ++x) {
      const double s1 = g.box(g.sum, x, y, r), var = g.box(g.sq, x, y, r) - s1 * s1 / n;
      if (!(var > 1e-6)) continue;
      double dot = 0.0;  // a is zero-mean: a . (g - mean) = a . g
      const float* ap = a.data();
      for (int dy = -r; dy <= r; ++dy, ap += side) {
        const float* gp = g.v.data() + static_cast<size_t>(y + dy) * g.width + static_cast<size_t>(x - r);
        float acc = 0.0f;
        for (int i = 0; i < side; ++i) acc += ap[i] * gp[i];
        dot += acc;
      }
      const double ncc = dot / (an * std::sqrt(var));
      scores[static_cast<size_t>(y - y_lo) * w + (x - x_lo)] = static_cast<float>(ncc);
      if (ncc > best) best = ncc, bx = x, by = y;
    }
  }
  if (best < min_ncc) return out;
  auto at = [&](int x, int y) { return static_cast<double>(scores[static_cast<size_t>(y - y_lo) * w + (x - x_lo)]); };
  if (check_margin) {
    double second = -2.0;
    for (int y = y_lo; y <= y_hi; ++y)
      for (int x = x_lo; x <= x_hi; ++x)
        if (std::abs(x - bx) > 2 * r || std::abs(y - by) > 2 * r) second = std::max(second, at(x, y));
    if (best - second < min_margin) return out;
  }
  // A window on the search's edge may be the slope of a better one outside it: no match.
  if (bx == x_lo || bx == x_hi || by == y_lo || by == y_hi) return out;
  out.found = true;
  out.x = bx + parabola_vertex(at(bx - 1, by), best, at(bx + 1, by));
  out.y = by + parabola_vertex(at(bx, by - 1), best, at(bx, by + 1));
  return out;
}

// Start pixels (centres, full resolution) with their 3D points in the start camera's frame, and where each was found
// in the goal (full-resolution pixels).
struct ViewMatches {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> start, goal;
  void add(const Eigen::Vector3d& X, const Eigen::Vector2d& s, const Eigen::Vector2d& g) {
    points.push_back(X), start.push_back(s), goal.push_back(g);
  }
};

template <class T>
bool lift(const io::BasicImage<T>& depth, const geometry::PinholeCamera& camera, const geometry::DepthOptions& units,
          const Eigen::Vector2d& pixel, Eigen::Vector3d& X) {
  const geometry::BackProjection b = geometry::back_project(depth, camera, pixel, units);
  if (b.status != geometry::DepthStatus::kValid) return false;  // only the pixel's own, consistent depth
  X = b.point;
  return true;
}

// Cells of a 4 x 4 division of the image that hold two inliers or more.
inline int inlier_cells(const ViewMatches& m, const std::vector<char>& inliers, int width, int height) {
  int count[16] = {};
  for (size_t i = 0; i < inliers.size(); ++i) {
    if (!inliers[i]) continue;
    const int cx = std::clamp(static_cast<int>(4.0 * m.start[i].x() / width), 0, 3);
    const int cy = std::clamp(static_cast<int>(4.0 * m.start[i].y() / height), 0, 3);
    ++count[cy * 4 + cx];
  }
  return static_cast<int>(std::count_if(count, count + 16, [](int c) { return c >= 2; }));
}

// Bilinear sample of `image` channel c at the continuous position (u, v) (pixel centres at + 0.5); false outside.
inline bool sample_bilinear(const io::Image& image, double u, double v, int c, double& out) {
  BilinearCell cell;
  if (!bilinear_cell(u, v, image.width, image.height, cell)) return false;
  out = cell.blend([&](int x, int y) { return static_cast<double>(image.at(x, y, c)); });
  return true;
}

}  // namespace detail

// The camera's motion from `start` (with its `depth`, same size, in metres or in units of options.metres_per_unit, and
// `camera`) to `goal`, and the goal as the start's camera would have seen it. Throws InvalidArgument on images of
// different sizes or an invalid camera; a motion it cannot measure is no error (the goal comes back as it is, the
// report says why).
template <class T>
GoalAlignment align_goal_to_start(const io::Image& start, const io::BasicImage<T>& depth,
                                  const geometry::PinholeCamera& camera, const io::Image& goal,
                                  const GoalAlignmentOptions& options = {}) {
  if (start.empty() || start.size() != goal.size() || start.channels != goal.channels) {
    throw InvalidArgument("align_goal_to_start: the start and goal images must be non-empty and of the same size");
  }
  if (depth.size() != start.size() || depth.channels < 1) {
    throw InvalidArgument("align_goal_to_start: the depth image must have the colour images' size");
  }
  if (!camera.is_valid()) throw InvalidArgument("align_goal_to_start: invalid camera intrinsics");
  auto require = [](bool ok, const char* what) {
    if (!ok) throw InvalidArgument(std::string("align_goal_to_start: GoalAlignmentOptions needs ") + what);
  };
  const GoalAlignmentOptions& o = options;
  require(o.coarse_step >= 1 && o.fine_step >= 1, "coarse_step and fine_step >= 1");
  require(o.coarse_patch_radius >= 1 && o.fine_patch_radius >= 1 && o.refine_radius >= 1,
          "coarse_patch_radius, fine_patch_radius and refine_radius >= 1");
  require(o.coarse_max_side >= 32, "coarse_max_side >= 32");
  require(o.search_radius_fraction > 0.0 && o.search_radius_fraction <= 0.5, "search_radius_fraction in (0, 0.5]");
  require(o.inlier_px > 0.0 && o.inlier_px < 100.0, "inlier_px in (0, 100)");
  require(o.min_inliers >= 6, "min_inliers >= 6");
  require(o.min_inlier_fraction >= 0.0 && o.min_inlier_fraction <= 1.0, "min_inlier_fraction in [0, 1]");
  require(o.min_cells >= 0 && o.min_cells <= 16, "min_cells in 0..16");
  require(o.min_shift_px >= 0.0, "min_shift_px >= 0");
  require(o.depth_search_radius >= 0, "depth_search_radius >= 0");
  require(o.metres_per_unit > 0.0 && o.metres_per_unit < 1e3, "metres_per_unit in (0, 1000)");
  require(o.min_ncc >= -1.0 && o.min_ncc <= 1.0 && o.min_margin >= 0.0 && o.min_patch_std >= 0.0,
          "min_ncc in [-1, 1], min_margin >= 0 and min_patch_std >= 0");
  geometry::DepthOptions units;  // the depth's own checks (range, flying pixels), in its units
  units.metres_per_unit = options.metres_per_unit;
  GoalAlignment out;
  out.goal = goal;
  GoalAlignmentReport& report = out.report;
  const detail::GreyLevel start_fine = detail::grey_of(start);
  detail::GreyLevel goal_fine = detail::grey_of(goal);
  detail::GreyLevel start_coarse = detail::coarse_of(start_fine, options.coarse_max_side);
  detail::GreyLevel goal_coarse = detail::coarse_of(goal_fine, options.coarse_max_side);
  goal_fine.integrate();  // after the halving, which would copy the integral images for nothing
  goal_coarse.integrate();
  const int s = start_coarse.scale;
  std::vector<float> patch, scores;
  double norm = 0.0;
  auto textured = [&](double patch_norm, int r) {
    return patch_norm / (2 * r + 1) >= options.min_patch_std;  // the patch's standard deviation
  };

  // Coarse: every grid patch, searched widely, gives a rough motion.
  detail::ViewMatches coarse;
  const int rc = options.coarse_patch_radius;
  const int search = std::max(2, static_cast<int>(std::lround(options.search_radius_fraction *
                                                              std::max(start_coarse.width, start_coarse.height))));
  for (int y = rc; y < start_coarse.height - rc; y += options.coarse_step) {
    for (int x = rc; x < start_coarse.width - rc; x += options.coarse_step) {
      if (!detail::grey_patch(start_coarse, x, y, rc, patch, norm) || !textured(norm, rc)) continue;
      const detail::GreyMatch m = detail::best_window(goal_coarse, patch, norm, rc, x, y, search, options.min_ncc,
                                                      options.min_margin, true, scores);
      Eigen::Vector3d X;
      const Eigen::Vector2d at_start(s * (x + 0.5), s * (y + 0.5));
      if (m.found && detail::lift(depth, camera, units, at_start, X)) {
        coarse.add(X, at_start, Eigen::Vector2d(s * (m.x + 0.5), s * (m.y + 0.5)));
      }
    }
  }
  report.coarse_matches = static_cast<int>(coarse.points.size());
  auto fail = [&](const std::string& why) {
    report.message = why + "; the goal is used as it is";
    return out;
  };
  if (report.coarse_matches < options.min_inliers) {
    return fail("too few textured matches to measure the camera's motion (" + std::to_string(report.coarse_matches) +
                " coarse)");
  }
  geometry::PnpRansacOptions pnp = geometry::strict_pnp_options();  // as the planner's (geometry/options.hpp)
  pnp.max_reprojection_error = 2.0 * s;
  pnp.min_num_inliers = static_cast<std::size_t>(options.min_inliers);
  const geometry::PnpResult rough = geometry::solve_pnp_ransac(coarse.points, coarse.goal, camera, pnp);
  if (!rough.ok()) return fail(std::string("no camera motion fits the coarse matches (") + rough.message + ")");

  // Fine: every grid patch looked for where the rough motion puts it.
  detail::ViewMatches fine;
  const int rf = options.fine_patch_radius;
  for (int y = rf; y < start_fine.height - rf; y += options.fine_step) {
    for (int x = rf; x < start_fine.width - rf; x += options.fine_step) {
      if (!detail::grey_patch(start_fine, x, y, rf, patch, norm) || !textured(norm, rf)) continue;
      Eigen::Vector3d X;
      const Eigen::Vector2d at_start(x + 0.5, y + 0.5);
      if (!detail::lift(depth, camera, units, at_start, X)) continue;
      const Eigen::Vector3d Xg = rough.pose * X;
      if (!(Xg.z() > 0.0)) continue;
      const Eigen::Vector2d guess = camera.project(Xg);
      if (!guess.allFinite() || std::abs(guess.x()) > 1e6 || std::abs(guess.y()) > 1e6) continue;
      const int gx = static_cast<int>(std::floor(guess.x())), gy = static_cast<int>(std::floor(guess.y()));
      const detail::GreyMatch m = detail::best_window(goal_fine, patch, norm, rf, gx, gy, options.refine_radius,
                                                      options.min_ncc, options.min_margin, false, scores);
      if (m.found) fine.add(X, at_start, Eigen::Vector2d(m.x + 0.5, m.y + 0.5));
    }
  }
  report.matches = static_cast<int>(fine.points.size());
  if (report.matches < options.min_inliers) {
    return fail("too few fine matches to measure the camera's motion (" + std::to_string(report.matches) + ")");
  }
  pnp.max_reprojection_error = options.inlier_px;
  pnp.loss_scale = options.inlier_px;
  const geometry::PnpResult motion = geometry::solve_pnp_ransac(fine.points, fine.goal, camera, pnp);
  if (!motion.ok()) return fail(std::string("no camera motion fits the fine matches (") + motion.message + ")");
  report.inliers = static_cast<int>(motion.num_inliers);
  report.rms_px = motion.rms_error;
  report.cells = detail::inlier_cells(fine, motion.inliers, start.width, start.height);
  if (report.inliers < options.min_inlier_fraction * report.matches || report.cells < options.min_cells) {
    return fail("the matches agree on no motion of the whole view (" + std::to_string(report.inliers) + " of " +
                std::to_string(report.matches) + " inliers in " + std::to_string(report.cells) +
                " of 16 cells): it may be an object's");
  }
  std::vector<double> shifts;
  for (size_t i = 0; i < fine.points.size(); ++i) {
    if (motion.inliers[i])
      shifts.push_back((camera.project(Eigen::Vector3d(motion.pose * fine.points[i])) - fine.start[i]).norm());
  }
  report.shift_px = detail::median_of(shifts);
  report.measured = true;
  report.start_to_goal = motion.pose;
  char what[160];
  std::snprintf(what, sizeof what, "camera moved: %.1f px median shift, %d of %d matches, %.2f px rms", report.shift_px,
                report.inliers, report.matches, report.rms_px);
  if (report.shift_px < options.min_shift_px) {
    char below[96];
    std::snprintf(below, sizeof below, "; below the %.2f px that is applied, the goal is used as it is",
                  options.min_shift_px);
    report.message = std::string(what) + below;
    return out;
  }

  // Every start pixel, lifted with its depth (a hole: the nearest within the radius, else the median of the
  // inliers'), seen from the goal camera.
  std::vector<double> depths;
  for (size_t i = 0; i < fine.points.size(); ++i)
    if (motion.inliers[i]) depths.push_back(fine.points[i].z());
  const double typical_depth = detail::median_of(depths);
  geometry::DepthOptions lookup = units;
  lookup.search_radius = options.depth_search_radius;
  lookup.neighbourhood = 0;  // an edge pixel's depth is the near or the far side's: either serves
  const geometry::Se3d& to_goal = motion.pose;
  long outside = 0;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  out.map.width = start.width, out.map.height = start.height;
  out.map.goal_pixels.assign(static_cast<size_t>(start.width) * start.height, Eigen::Vector2f(nan, nan));
  for (int y = 0; y < start.height; ++y) {
    for (int x = 0; x < start.width; ++x) {
      const Eigen::Vector2d p(x + 0.5, y + 0.5);
      const geometry::BackProjection b = geometry::back_project(depth, camera, p, lookup);
      const Eigen::Vector2d xn = camera.normalize(p);
      const Eigen::Vector3d X = geometry::usable(b.status)
                                    ? b.point
                                    : Eigen::Vector3d(xn.x() * typical_depth, xn.y() * typical_depth, typical_depth);
      const Eigen::Vector3d Xg = to_goal * X;
      bool seen = Xg.z() > 0.0;
      Eigen::Vector2d u = Eigen::Vector2d::Zero();
      if (seen) u = camera.project(Xg);
      double v = 0.0;
      for (int c = 0; c < start.channels && seen; ++c) {
        seen = detail::sample_bilinear(goal, u.x(), u.y(), c, v);
        if (seen) out.goal.at(x, y, c) = static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
      }
      if (seen) {
        out.map.goal_pixels[static_cast<size_t>(y) * start.width + x] = u.cast<float>();
      } else {
        ++outside;
        for (int c = 0; c < start.channels; ++c) out.goal.at(x, y, c) = start.at(x, y, c);
      }
    }
  }
  report.outside_fraction = static_cast<double>(outside) / (static_cast<double>(start.width) * start.height);
  report.applied = true;
  report.message = what;
  return out;
}

}  // namespace t2a::predict
