// Goal-image endpoint refinement: where the track model says a point moves, look for that point's patch of the
// start image in the goal image and, where the match is unambiguous, move the track's end there (and its earlier
// steps in proportion). The model decides which points move and roughly how; the start and goal images say
// precisely where to, as a point tracker's correlation does. A small object covers a handful of grid points whose
// predicted endpoints can be tens of pixels off, which no rigid fit of them can repair.
//
// Two opt-in extensions for objects that turn and for textures that match only in places:
// - turned templates (turn_steps): where the patch as it is finds no match, it is also tried turned by
//   +-k * turn_step_deg, so that a box that turns by 30 degrees still matches; a window scores its best turn;
// - group propagation (propagate_groups): the matched points' moves are explained by image affine maps (RANSAC over
//   triples, one map per object, largest group first); every point the model moves within a group's extent then
//   gets its end from the group's map, including those whose own patch is flat, ambiguous or matched elsewhere.
// And one for the model's mistakes about which points move, which a still camera shows directly: a point whose
// place looks the same in the goal image stayed, and one whose place changed is looked for even where the model
// keeps it still (still_max_difference, changed_min_difference).
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/image.hpp>
#include <track2act/core/tracks.hpp>
#include <track2act/predict/region_refinement.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <optional>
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
  // Turned templates: 0 tries the patch as it is; k also tries it turned by +-1..k steps of turn_step_deg.
  int turn_steps = 0;
  double turn_step_deg = 15.0;
  // Group propagation: affine maps fitted to at least min_group_matches matched points within group_inlier_px;
  // a group reaches the moving points within group_margin_px of one of its matched points (the default grid's
  // spacing is 13 px in a 256-px image). Matches that did not move lend no motion.
  bool propagate_groups = false;
  int min_group_matches = 4;
  double group_inlier_px = 3.0;
  double group_margin_px = 16.0;
  double group_outlier_px = 6.0;  // a point's end takes its group's map only when farther from it than this
  int max_groups = 3;
  // The goal image's changes, measured as the mean absolute difference of the start and goal images over the
  // point's patch at its start (grey levels, every channel); 0 turns each rule off.
  // - still_max_difference: a point the model moves whose place the goal shows unchanged did not move (nothing
  //   left that place): its track is made still and takes no group's map;
  // - changed_min_difference: a point the model keeps still whose place the goal shows changed by at least this
  //   much is looked for in the goal as a moving point is (a small object's points that the model left behind); it
  //   takes its own match only, not a group's map, and only where the goal has changed as much there too.
  double still_max_difference = 0.0;
  double changed_min_difference = 0.0;
  // The still rule needs the goal to tell the two answers apart: a point is held still only where the goal at the
  // model's end does not show the start patch as well (a plain object that moved by less than its size still covers
  // its points' places, and shows the same there as at the model's ends). Where both look unchanged the rule cannot
  // decide, and the model's track stays (counted as undecided).
  bool still_needs_contrast = false;
  // The change rules measured against the images, not the renderer: the goal's gain per channel against the start
  // (exposure and white balance: the median ratio over the image, whose most pixels are the still scene) is divided
  // out before the differences are taken, and both thresholds grow by still_noise_factor and changed_noise_factor
  // times the images' difference noise (1.4826 x the median absolute difference after the gain: the still scene's
  // read noise and compression, two images' worth). A noise-free pair with equal exposure (the clean simulator) has a
  // gain of 1 and a noise of 0, and so the thresholds as written.
  bool adapt_to_images = false;
  // The model's end as the match's prior: where the whole search finds the best match weak or ambiguous (a
  // repeated texture, a look-alike), the decision is taken again among the windows within prior_radius_fraction of
  // the image's larger side of the model's end alone (a repeated copy farther away is not where the model put the
  // point). 0 turns it off.
  double prior_radius_fraction = 0.0;
  double still_noise_factor = 1.0;    // a still patch's mean absolute difference is 0.8 sigma (Gaussian noise)
  double changed_noise_factor = 3.0;  // a change must stand 3 sigma above the noise to count
  // The region stage (predict/region_refinement.hpp): the points whose place changed and that no patch placed grow
  // regions of the start by colour, and the motion that explains the goal's changes over a region places its points
  // (an object with no texture). Needs changed_min_difference > 0.
  bool refine_regions = false;
  RegionRefinementOptions region;

  // Patches also turned by up to 45 degrees, a search radius of 0.4 of the image (a box that moves 80 px and more in
  // a 256-px image) and group propagation (the programs' --refine groups).
  static EndpointRefinementOptions with_groups() {
    EndpointRefinementOptions r;
    r.turn_steps = 3;
    r.search_radius_fraction = 0.4;
    r.propagate_groups = true;
    return r;
  }

  // with_groups(), and the goal image's changes decide which points move where the model is wrong about it: the
  // points whose place it shows unchanged stay, and those whose place it shows changed are looked for too, by patch
  // and, where no patch placed them (an object without texture), by region. The main job's setting
  // (pipeline::PipelineConfig::recommended(), the programs' default --refine changes).
  static EndpointRefinementOptions with_changes() {
    EndpointRefinementOptions r = with_groups();
    r.still_max_difference = 2.0;
    r.changed_min_difference = 20.0;
    r.still_needs_contrast = true;
    r.adapt_to_images = true;
    r.refine_regions = true;
    return r;
  }

  // The setting a command line names: "endpoints" (these defaults), "groups" (with_groups()) or "changes"
  // (with_changes()); the flags --refine endpoints, --refine groups and --refine changes.
  static EndpointRefinementOptions preset(const std::string& name) {
    if (name == "endpoints") return EndpointRefinementOptions{};
    if (name == "groups") return with_groups();
    if (name == "changes") return with_changes();
    throw InvalidArgument("unknown endpoint refinement '" + name + "' (expected endpoints, groups or changes)");
  }
};

struct EndpointRefinementReport {
  int considered = 0;  // points the model moves, and those whose place changed (changed_min_difference)
  int refined = 0;     // of those, moved to their match
  int groups = 0;      // propagate_groups: affine groups found
  int propagated = 0;  // points whose end was farther than group_outlier_px from its group's map and went there
  int held_still = 0;  // still_max_difference: points the model moves whose place the goal shows unchanged, made still
  int changed = 0;     // changed_min_difference: points the model keeps still whose place changed, looked for
  int undecided = 0;   // still_needs_contrast: places unchanged, but the goal shows the patch at the model's end too
  // adapt_to_images: what the images showed, and the thresholds used (grey levels).
  double gain[3] = {1.0, 1.0, 1.0};  // goal / start, per channel
  double noise = 0.0;                // sigma of the difference of the two images where the scene is still
  double still_threshold = 0.0, changed_threshold = 0.0;
  std::vector<RegionMotion> regions;  // refine_regions: what the region stage found, region by region
  std::vector<StillRegion>
      still_regions;  // refine_regions with region.hold_still_regions: the undecided points' regions
};

namespace detail {

// The patch of `image` around (x, y), turned by `angle` (radians; bilinear where it is not 0), every channel, made
// zero-mean, and its norm: window offset d of the goal is compared with the start at (x, y) + R(-angle) d, which
// is where that goal pixel was if the object turned by `angle` in the image. False when it does not fit.
inline bool zero_mean_patch(const io::Image& image, int x, int y, int r, double angle, std::vector<float>& out,
                            float& norm) {
  const double c = std::cos(angle), s = std::sin(angle);
  const double reach = angle == 0.0 ? r : r * (std::abs(c) + std::abs(s)) + 1.0;
  if (x - reach < 0 || y - reach < 0 || x + reach >= image.width || y + reach >= image.height) return false;
  out.clear();
  double sum = 0.0;
  for (int dy = -r; dy <= r; ++dy) {
    for (int dx = -r; dx <= r; ++dx) {
      // (x, y) + R(-angle) (dx, dy); at angle 0 whole pixels, read without weights
      const double sx = x + c * dx + s * dy, sy = y - s * dx + c * dy;
      const int ix = static_cast<int>(std::floor(sx)), iy = static_cast<int>(std::floor(sy));
      const double fx = sx - ix, fy = sy - iy;
      for (int ch = 0; ch < image.channels; ++ch) {
        const double v = fx == 0.0 && fy == 0.0
                             ? image.at(ix, iy, ch)
                             : (1 - fx) * (1 - fy) * image.at(ix, iy, ch) + fx * (1 - fy) * image.at(ix + 1, iy, ch) +
                                   (1 - fx) * fy * image.at(ix, iy + 1, ch) + fx * fy * image.at(ix + 1, iy + 1, ch);
        out.push_back(static_cast<float>(v));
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

// The mean absolute difference of `a`'s (2r + 1)^2 window at (ax, ay) and `b`'s at (bx, by), every channel, over
// the window offsets that lie inside both images, `a`'s channel c scaled by gain[c] (null: 1); infinity where none
// does.
inline double window_difference(const io::Image& a, int ax, int ay, const io::Image& b, int bx, int by, int r,
                                const double* gain = nullptr) {
  const int dx0 = std::max({-r, -ax, -bx}), dx1 = std::min({r, a.width - 1 - ax, b.width - 1 - bx});
  const int dy0 = std::max({-r, -ay, -by}), dy1 = std::min({r, a.height - 1 - ay, b.height - 1 - by});
  double total = 0.0;
  long count = 0;
  for (int dy = dy0; dy <= dy1; ++dy) {
    for (int dx = dx0; dx <= dx1; ++dx) {
      for (int c = 0; c < a.channels; ++c) {
        const double g = gain != nullptr && c < 3 ? gain[c] : 1.0;
        total += std::abs(g * static_cast<double>(a.at(ax + dx, ay + dy, c)) -
                          static_cast<double>(b.at(bx + dx, by + dy, c)));
        ++count;
      }
    }
  }
  return count > 0 ? total / static_cast<double>(count) : INFINITY;
}

// Whether the (2r + 1)^2 window at (x, y) lies wholly inside `image`.
inline bool window_inside(const io::Image& image, int x, int y, int r) {
  return x - r >= 0 && y - r >= 0 && x + r < image.width && y + r < image.height;
}

// The median of `v` (reordered); 0 when empty.
inline double median_of(std::vector<double>& v) {
  if (v.empty()) return 0.0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// The sub-pixel offset of a peak: the vertex of the parabola through the scores left of it (m), at it (c) and right
// of it (p), within half a pixel; 0 where the three make no peak.
inline double parabola_vertex(double m, double c, double p) {
  const double d = m - 2.0 * c + p;
  return d < 0.0 ? std::clamp(0.5 * (m - p) / d, -0.5, 0.5) : 0.0;
}

// adapt_to_images: the goal's gain per channel against the start (the median of goal / start over the pixels bright
// enough in both, 16 grey levels and more) and the difference noise after it (1.4826 x the median absolute
// difference, a Gaussian's sigma where most of the scene is still).
inline void measure_images(const io::Image& start, const io::Image& goal, EndpointRefinementReport& report) {
  const int C = std::min(start.channels, 3);
  std::vector<double> values;
  values.reserve(static_cast<size_t>(start.width) * start.height);
  for (int c = 0; c < C; ++c) {
    values.clear();
    for (int y = 0; y < start.height; ++y) {
      for (int x = 0; x < start.width; ++x) {
        const double a = start.at(x, y, c), b = goal.at(x, y, c);
        if (a >= 16.0 && b >= 16.0) values.push_back(b / a);
      }
    }
    report.gain[c] = values.size() * 4 >= static_cast<size_t>(start.width) * start.height ? median_of(values) : 1.0;
  }
  values.clear();
  for (int y = 0; y < start.height; ++y) {
    for (int x = 0; x < start.width; ++x) {
      for (int c = 0; c < C; ++c) values.push_back(std::abs(report.gain[c] * start.at(x, y, c) - goal.at(x, y, c)));
    }
  }
  report.noise = 1.4826 * median_of(values);
}

// An image affine map x -> A x + b (row-major A), fitted exactly to three correspondences or in least squares.
struct Affine2 {
  double a[4] = {1, 0, 0, 1}, b[2] = {0, 0};
  void apply(double x, double y, double& u, double& v) const {
    u = a[0] * x + a[1] * y + b[0];
    v = a[2] * x + a[3] * y + b[1];
  }
  // Objects neither flip nor change their image size more than twice between the two views.
  bool plausible() const {
    const double det = a[0] * a[3] - a[1] * a[2];
    return det > 0.25 && det < 4.0 && std::abs(a[0]) + std::abs(a[1]) < 3.0 && std::abs(a[2]) + std::abs(a[3]) < 3.0;
  }
};

struct Match {
  int point;
  double sx, sy, ex, ey;  // start, matched end (pixels)
};

// Least squares over `ids` (>= 3, not collinear); false when degenerate. Solves the 3x3 normal equations for
// each output coordinate.
inline bool fit_affine(const std::vector<Match>& m, const std::vector<int>& ids, Affine2& out) {
  double S[3][3] = {}, U[3] = {}, V[3] = {};
  for (int i : ids) {
    const double row[3] = {m[i].sx, m[i].sy, 1.0};
    for (int j = 0; j < 3; ++j) {
      for (int k = 0; k < 3; ++k) S[j][k] += row[j] * row[k];
      U[j] += row[j] * m[i].ex;
      V[j] += row[j] * m[i].ey;
    }
  }
  const double det = S[0][0] * (S[1][1] * S[2][2] - S[1][2] * S[2][1]) -
                     S[0][1] * (S[1][0] * S[2][2] - S[1][2] * S[2][0]) +
                     S[0][2] * (S[1][0] * S[2][1] - S[1][1] * S[2][0]);
  if (!(std::abs(det) > 1e-9)) return false;
  auto solve = [&](const double* rhs, double* x) {  // Cramer's rule
    for (int col = 0; col < 3; ++col) {
      double M[3][3];
      for (int j = 0; j < 3; ++j)
        for (int k = 0; k < 3; ++k) M[j][k] = k == col ? rhs[j] : S[j][k];
      x[col] = (M[0][0] * (M[1][1] * M[2][2] - M[1][2] * M[2][1]) - M[0][1] * (M[1][0] * M[2][2] - M[1][2] * M[2][0]) +
                M[0][2] * (M[1][0] * M[2][1] - M[1][1] * M[2][0])) /
               det;
    }
  };
  double u[3], v[3];
  solve(U, u);
  solve(V, v);
  out.a[0] = u[0], out.a[1] = u[1], out.b[0] = u[2];
  out.a[2] = v[0], out.a[3] = v[1], out.b[1] = v[2];
  return true;
}

inline void affine_inliers(const std::vector<Match>& m, const std::vector<int>& pool, const Affine2& f,
                           double tolerance, std::vector<int>& in) {
  in.clear();
  for (int i : pool) {
    double u, v;
    f.apply(m[i].sx, m[i].sy, u, v);
    if (std::hypot(u - m[i].ex, v - m[i].ey) <= tolerance) in.push_back(i);
  }
}

// The largest set of matches in `pool` that one plausible affine map explains: every triple whose starts span a
// triangle (up to 3000 of them, in a fixed order, so that the result is deterministic), refitted on its inliers.
inline std::vector<int> largest_affine_group(const std::vector<Match>& m, const std::vector<int>& pool,
                                             double tolerance, Affine2& best_map) {
  std::vector<int> best, triple(3), in, again;  // buffers reused by every triple
  const int n = static_cast<int>(pool.size());
  int tried = 0;
  for (int i = 0; i < n && tried < 3000; ++i) {
    for (int j = i + 1; j < n && tried < 3000; ++j) {
      for (int k = j + 1; k < n && tried < 3000; ++k) {
        const Match &p = m[pool[i]], &q = m[pool[j]], &o = m[pool[k]];
        const double area2 = (q.sx - p.sx) * (o.sy - p.sy) - (q.sy - p.sy) * (o.sx - p.sx);
        if (std::abs(area2) < 20.0) continue;  // nearly collinear starts pin no affine map
        ++tried;
        Affine2 f;
        triple = {pool[i], pool[j], pool[k]};
        if (!fit_affine(m, triple, f) || !f.plausible()) continue;
        affine_inliers(m, pool, f, tolerance, in);
        if (in.size() <= best.size()) continue;
        Affine2 refit;
        if (!fit_affine(m, in, refit) || !refit.plausible()) continue;
        affine_inliers(m, pool, refit, tolerance, again);
        if (again.size() < in.size()) {
          best.swap(in), best_map = f;
        } else {
          best.swap(again), best_map = refit;
        }
      }
    }
  }
  return best;
}

// Group propagation (EndpointRefinementOptions::propagate_groups): the largest affine group of the matches, then
// the next among the rest, up to max_groups; every moving point within a group's extent takes the group's map.
inline void propagate_groups(Tracks& tracks, const std::vector<Match>& matches, const std::vector<int>& moving,
                             const EndpointRefinementOptions& options, EndpointRefinementReport& report,
                             std::vector<bool>& placed) {
  // Matches that stay where they started are points the model moved by mistake: they confirm that nothing moves
  // there and lend no motion.
  std::vector<int> pool;
  for (size_t i = 0; i < matches.size(); ++i) {
    const Match& m = matches[i];
    if (std::hypot(m.ex - m.sx, m.ey - m.sy) >= options.min_motion) pool.push_back(static_cast<int>(i));
  }
  std::vector<bool> done(static_cast<size_t>(tracks.num_points()), false);
  for (int group = 0; group < options.max_groups; ++group) {
    if (static_cast<int>(pool.size()) < options.min_group_matches) break;
    Affine2 map;
    const std::vector<int> in = largest_affine_group(matches, pool, options.group_inlier_px, map);
    if (static_cast<int>(in.size()) < options.min_group_matches) break;
    ++report.groups;
    for (int p : moving) {  // the group's extent: within group_margin_px of one of its matched points
      if (done[p]) continue;
      bool near = false;
      for (int i : in)
        near = near ||
               std::hypot(tracks.x(p, 0) - matches[i].sx, tracks.y(p, 0) - matches[i].sy) <= options.group_margin_px;
      if (!near) continue;
      double u, v;
      map.apply(tracks.x(p, 0), tracks.y(p, 0), u, v);
      done[p] = true;
      placed[static_cast<size_t>(p)] = true;
      // Ends that already agree with the map keep their own (exact tracks stay exact; the map is an affine
      // approximation of a rigid motion seen in perspective).
      if (std::hypot(u - tracks.x(p, tracks.horizon() - 1), v - tracks.y(p, tracks.horizon() - 1)) <=
          options.group_outlier_px) {
        continue;
      }
      move_track_end(tracks, p, u, v);
      ++report.propagated;
    }
    std::vector<int> rest;
    for (int i : pool) {
      if (!done[matches[i].point]) rest.push_back(i);
    }
    pool.swap(rest);
  }
}

// Refuses images, tracks and options that refine_endpoints cannot use, by name.
inline void validate_refinement(const io::Image& start, const io::Image& goal, const Tracks& tracks,
                                const EndpointRefinementOptions& options) {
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
  if (!(options.prior_radius_fraction >= 0.0 && options.prior_radius_fraction <= 1.0)) {
    throw InvalidArgument("refine_endpoints: prior_radius_fraction must be in [0, 1], not " +
                          std::to_string(options.prior_radius_fraction));
  }
  if (options.turn_steps < 0 || options.turn_steps > 12 || !(options.turn_step_deg > 0.0) ||
      options.min_group_matches < 3 || !(options.group_inlier_px > 0.0) || !(options.group_margin_px >= 0.0) ||
      !(options.group_outlier_px >= 0.0) || options.max_groups < 1) {
    throw InvalidArgument(
        "refine_endpoints: need 0 <= turn_steps <= 12, turn_step_deg > 0, min_group_matches >= 3, "
        "group_inlier_px > 0, group_margin_px >= 0, group_outlier_px >= 0 and max_groups >= 1");
  }
  if (!(options.still_max_difference >= 0.0 && options.still_max_difference < 256.0) ||
      !(options.changed_min_difference >= 0.0 && options.changed_min_difference < 256.0)) {
    throw InvalidArgument(
        "refine_endpoints: still_max_difference and changed_min_difference must be grey levels in [0, 256)");
  }
  if (!(options.still_noise_factor >= 0.0 && options.still_noise_factor <= 100.0) ||
      !(options.changed_noise_factor >= 0.0 && options.changed_noise_factor <= 100.0)) {
    throw InvalidArgument("refine_endpoints: still_noise_factor and changed_noise_factor must lie in [0, 100]");
  }
  if (options.refine_regions) validate_region_options(options.region);
}

// The change rules as they apply to one pair of images: the thresholds (grey levels; 0: the rule is off) grown by
// the images' difference noise, and the goal's gain, where adapt_to_images measures them (into the report).
struct ChangeRules {
  bool on = false;               // either rule
  const double* gain = nullptr;  // per channel, start -> goal; null: 1
  double still_max = 0.0, changed_min = 0.0;

  ChangeRules(const io::Image& start, const io::Image& goal, const EndpointRefinementOptions& options,
              EndpointRefinementReport& report) {
    on = options.still_max_difference > 0.0 || options.changed_min_difference > 0.0;
    if (on && options.adapt_to_images) {
      measure_images(start, goal, report);
      gain = report.gain;
    }
    // A rule that is off (0) stays off.
    if (options.still_max_difference > 0.0) {
      still_max = options.still_max_difference + options.still_noise_factor * report.noise;
    }
    if (options.changed_min_difference > 0.0) {
      changed_min = options.changed_min_difference + options.changed_noise_factor * report.noise;
    }
    report.still_threshold = still_max, report.changed_threshold = changed_min;
  }
  // The goal's change over the patch of radius r at (x, y).
  double change(const io::Image& start, const io::Image& goal, int x, int y, int r) const {
    return window_difference(start, x, y, goal, x, y, r, gain);
  }
  // The still rule's verdict on a point the model moves from (x, y) to (ex, ey) and whose place looks unchanged:
  // true (hold it still) unless still_needs_contrast finds the start patch at the model's end as well.
  bool decides_still(const io::Image& start, const io::Image& goal, int x, int y, double ex, double ey, int r,
                     bool needs_contrast) const {
    if (!needs_contrast) return true;
    const int bx = static_cast<int>(std::lround(ex)), by = static_cast<int>(std::lround(ey));
    // Only whole windows compare the two answers: a clipped one at the border decides nothing either way.
    if (!window_inside(start, x, y, r) || !window_inside(goal, bx, by, r)) return true;
    return !(window_difference(start, x, y, goal, bx, by, r, gain) <= still_max);
  }
};

// The search of one start patch in the goal by normalised cross-correlation: the goal as floats and the integral
// images of its channel sums and squares, so that every window's mean and norm cost O(1) and a window one dot
// product. The buffers are the searcher's, reused by every point.
class PatchSearch {
 public:
  // Where a patch's best unambiguous window lies, to sub-pixel precision, and its whole-pixel centre.
  struct Found {
    double x = 0.0, y = 0.0;
    int bx = 0, by = 0;
  };

  PatchSearch(const io::Image& goal, const EndpointRefinementOptions& options)
      : options_(options),
        r_(options.patch_radius),
        W_(goal.width),
        H_(goal.height),
        C_(goal.channels),
        row_((2 * options.patch_radius + 1) * goal.channels),
        n_(static_cast<size_t>(2 * options.patch_radius + 1) * static_cast<size_t>(row_)),
        search_(static_cast<int>(std::lround(options.search_radius_fraction * std::max(goal.width, goal.height)))),
        prior_radius_(static_cast<int>(std::lround(options.prior_radius_fraction * std::max(goal.width, goal.height)))),
        g_(goal.pixels.begin(), goal.pixels.end()),
        sum_(static_cast<size_t>(W_ + 1) * (H_ + 1), 0.0),
        sq_(sum_.size(), 0.0) {
    for (int y = 0; y < H_; ++y) {
      for (int x = 0; x < W_; ++x) {
        double v = 0.0, v2 = 0.0;
        for (int c = 0; c < C_; ++c) {
          const double q = goal.at(x, y, c);
          v += q, v2 += q * q;
        }
        const size_t i = static_cast<size_t>(y + 1) * (W_ + 1) + (x + 1);
        sum_[i] = v + sum_[i - 1] + sum_[i - (W_ + 1)] - sum_[i - (W_ + 1) - 1];
        sq_[i] = v2 + sq_[i - 1] + sq_[i - (W_ + 1)] - sq_[i - (W_ + 1) - 1];
      }
    }
    a_.reserve(n_);
  }

  // The patch of `start` at (qx, qy) found in the goal within the search radius: upright first, turned by up to
  // turn_steps x turn_step_deg only where the upright one finds no match. Empty where the patch does not fit the
  // image, is too flat (min_patch_std), or its best match is weak (min_ncc) or ambiguous (min_margin over the best
  // window farther than 2r from it).
  std::optional<Found> find(const io::Image& start, int qx, int qy, const std::optional<Eigen::Vector2d>& prior = {}) {
    const int r = r_;
    float an = 0.0f;
    if (!zero_mean_patch(start, qx, qy, r, 0.0, a_, an)) return std::nullopt;
    if (an / std::sqrt(static_cast<float>(n_)) < options_.min_patch_std) return std::nullopt;
    x_lo_ = std::max(r, qx - search_), x_hi_ = std::min(W_ - 1 - r, qx + search_);
    y_lo_ = std::max(r, qy - search_), y_hi_ = std::min(H_ - 1 - r, qy + search_);
    if (x_lo_ > x_hi_ || y_lo_ > y_hi_) return std::nullopt;
    w_ = x_hi_ - x_lo_ + 1;
    scores_.assign(static_cast<size_t>(w_) * static_cast<size_t>(y_hi_ - y_lo_ + 1), -2.0f);
    best_ = -2.0;
    scan(an);  // the upright patch, made for the texture check above
    bool found = unambiguous();
    // More templates also match more of the surroundings and so narrow the margin: the turned ones only here.
    const double kPi = 3.14159265358979323846;
    for (int k = 1; !found && k <= options_.turn_steps; ++k) {
      for (const double sign : {1.0, -1.0}) {
        if (zero_mean_patch(start, qx, qy, r, sign * k * options_.turn_step_deg * kPi / 180.0, a_, an)) scan(an);
      }
      if (k == options_.turn_steps) found = unambiguous();
    }
    if (!found && prior && prior_radius_ > 0) found = unambiguous_near(prior->x(), prior->y());
    if (!found) return std::nullopt;
    // Sub-pixel: a parabola through the best score and its neighbours, along x and along y.
    const int bx = bx_, by = by_;
    const double sx = bx > x_lo_ && bx < x_hi_ ? parabola_vertex(at(bx - 1, by), best_, at(bx + 1, by)) : 0.0;
    const double sy = by > y_lo_ && by < y_hi_ ? parabola_vertex(at(bx, by - 1), best_, at(bx, by + 1)) : 0.0;
    return Found{bx + sx, by + sy, bx, by};
  }

 private:
  // Every window's score (its best over the templates tried) for the template in a_ (norm an), and the best.
  void scan(float an) {
    if (!(an > 0.0f)) return;
    const int r = r_;
    for (int y = y_lo_; y <= y_hi_; ++y) {
      for (int x = x_lo_; x <= x_hi_; ++x) {
        const double s1 = box(sum_, x, y), var = box(sq_, x, y) - s1 * s1 / static_cast<double>(n_);
        if (!(var > 1e-6)) continue;
        // a is zero-mean, so a . (g - mean) = a . g.
        double dot = 0.0;
        const float* ap = a_.data();
        for (int dy = -r; dy <= r; ++dy, ap += row_) {
          const float* gp = g_.data() + (static_cast<size_t>(y + dy) * W_ + static_cast<size_t>(x - r)) * C_;
          float acc = 0.0f;
          for (int i = 0; i < row_; ++i) acc += ap[i] * gp[i];
          dot += acc;
        }
        const double ncc = dot / (static_cast<double>(an) * std::sqrt(var));
        float& cell = scores_[static_cast<size_t>(y - y_lo_) * w_ + (x - x_lo_)];
        cell = std::max(cell, static_cast<float>(ncc));
        if (ncc > best_) best_ = ncc, bx_ = x, by_ = y;
      }
    }
  }
  // The best beats min_ncc, and the best window farther than 2r from it by min_margin (else a repeated texture).
  bool unambiguous() const {
    return unambiguous_in(x_lo_, x_hi_, y_lo_, y_hi_, [](int, int) { return true; });
  }
  // unambiguous() among the windows within prior_radius_ of (cx, cy) alone; the best becomes the best there.
  bool unambiguous_near(double cx, double cy) {
    const double r2 = static_cast<double>(prior_radius_) * prior_radius_;
    auto near = [&](int x, int y) { return (x - cx) * (x - cx) + (y - cy) * (y - cy) <= r2; };
    // The disc's box, within the search.
    const int x0 = std::max(x_lo_, static_cast<int>(std::floor(cx)) - prior_radius_);
    const int x1 = std::min(x_hi_, static_cast<int>(std::ceil(cx)) + prior_radius_);
    const int y0 = std::max(y_lo_, static_cast<int>(std::floor(cy)) - prior_radius_);
    const int y1 = std::min(y_hi_, static_cast<int>(std::ceil(cy)) + prior_radius_);
    best_ = best_in(x0, x1, y0, y1, near, &bx_, &by_);  // find() drops the search when this fails
    return unambiguous_in(x0, x1, y0, y1, near);
  }
  // unambiguous() over the windows of [x0, x1] x [y0, y1] that `keep` keeps.
  template <class Keep>
  bool unambiguous_in(int x0, int x1, int y0, int y1, Keep keep) const {
    const double second = best_in(x0, x1, y0, y1, [&](int x, int y) { return keep(x, y) && !close_to_best(x, y); });
    return best_ >= options_.min_ncc && best_ - second >= options_.min_margin;
  }
  // The best score over the windows of [x0, x1] x [y0, y1] that `keep` keeps (-2 where none), and where it is.
  template <class Keep>
  double best_in(int x0, int x1, int y0, int y1, Keep keep, int* bx = nullptr, int* by = nullptr) const {
    double best = -2.0;
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        if (!keep(x, y) || !(at(x, y) > best)) continue;
        best = at(x, y);
        if (bx != nullptr) *bx = x, *by = y;
      }
    }
    return best;
  }
  // Within 2r of the best window on both axes: the same match, not a second one.
  bool close_to_best(int x, int y) const { return std::abs(x - bx_) <= 2 * r_ && std::abs(y - by_) <= 2 * r_; }
  double at(int x, int y) const {
    return static_cast<double>(scores_[static_cast<size_t>(y - y_lo_) * w_ + (x - x_lo_)]);
  }
  // The sum of an integral image over the window centred at (x, y).
  double box(const std::vector<double>& I, int x, int y) const {
    const size_t x0 = static_cast<size_t>(x - r_), x1 = static_cast<size_t>(x + r_ + 1);
    const size_t y0 = static_cast<size_t>(y - r_) * (W_ + 1), y1 = static_cast<size_t>(y + r_ + 1) * (W_ + 1);
    return I[y1 + x1] - I[y0 + x1] - I[y1 + x0] + I[y0 + x0];
  }

  const EndpointRefinementOptions& options_;
  int r_, W_, H_, C_, row_;
  size_t n_;
  int search_, prior_radius_;
  std::vector<float> g_;
  std::vector<double> sum_, sq_;
  std::vector<float> a_, scores_;
  int x_lo_ = 0, x_hi_ = 0, y_lo_ = 0, y_hi_ = 0, w_ = 0;
  double best_ = -2.0;
  int bx_ = 0, by_ = 0;
};

}  // namespace detail

// Refines `tracks` (pixels of `start`) in place against `goal` (same size). Returns how many points it moved.
inline EndpointRefinementReport refine_endpoints(const io::Image& start, const io::Image& goal, Tracks& tracks,
                                                 const EndpointRefinementOptions& options = {}) {
  detail::validate_refinement(start, goal, tracks, options);
  const int r = options.patch_radius, last = tracks.horizon() - 1;
  EndpointRefinementReport report;
  const detail::ChangeRules rules(start, goal, options, report);
  detail::PatchSearch search(goal, options);
  std::vector<detail::Match> matches;
  std::vector<int> moving;  // points the model moves, and those whose place changed that matched
  std::vector<bool> placed(static_cast<size_t>(tracks.num_points()), false);  // ends set by a match or a group
  std::vector<int> unplaced;   // points the model moves whose place changed and whose patch found no match
  std::vector<int> undecided;  // points the model moves whose place is unchanged, the still rule could not decide
  for (int p = 0; p < tracks.num_points() && last > 0; ++p) {
    const double x0 = tracks.x(p, 0), y0 = tracks.y(p, 0);
    const double ex = tracks.x(p, last), ey = tracks.y(p, last);
    const int qx = static_cast<int>(std::lround(x0)), qy = static_cast<int>(std::lround(y0));
    const bool model_moves = std::hypot(ex - x0, ey - y0) >= options.min_motion;
    const double change = rules.on ? rules.change(start, goal, qx, qy, r) : 0.0;
    if (!model_moves) {
      if (!(rules.changed_min > 0.0 && change >= rules.changed_min)) continue;
      ++report.changed;
    }
    ++report.considered;
    if (rules.still_max > 0.0 && change <= rules.still_max) {
      if (rules.decides_still(start, goal, qx, qy, ex, ey, r, options.still_needs_contrast)) {
        make_track_still(tracks, p);
        ++report.held_still;
        continue;
      }
      ++report.undecided;  // the model's track stays; a textured patch is still looked for below
      undecided.push_back(p);
    }
    // A point the model keeps still joins the moving ones (and so can take a group's map) only once its own patch
    // has matched: a place can change because something arrived there (a background point that the object now
    // covers), and a group's map would carry such a point along with the object.
    if (model_moves) moving.push_back(p);
    // The model's end is a prior only where the model moves the point (a changed place it keeps still says nothing).
    const std::optional<Eigen::Vector2d> prior =
        model_moves ? std::optional<Eigen::Vector2d>(Eigen::Vector2d(ex, ey)) : std::nullopt;
    const std::optional<detail::PatchSearch::Found> found = search.find(start, qx, qy, prior);
    if (!found) {
      if (rules.changed_min > 0.0 && change >= rules.changed_min) unplaced.push_back(p);
      continue;
    }
    // Where a point the model keeps still went, the goal must have changed as well (the object arrived there): a
    // match in an unchanged place is the background matching itself.
    if (!model_moves && !(rules.change(start, goal, found->bx, found->by, r) >= rules.changed_min)) {
      unplaced.push_back(p);
      continue;
    }
    // The patch is centred on the query's nearest pixel (qx, qy): the query's own fraction goes along with it.
    const double ux = found->x + (x0 - qx), uy = found->y + (y0 - qy);
    move_track_end(tracks, p, ux, uy);
    matches.push_back({p, x0, y0, ux, uy});
    placed[static_cast<size_t>(p)] = true;
    if (!model_moves) moving.push_back(p);
    ++report.refined;
  }
  if (options.propagate_groups) detail::propagate_groups(tracks, matches, moving, options, report, placed);
  if (options.refine_regions) {
    std::vector<int> seeds;
    for (int p : unplaced) {
      if (!placed[static_cast<size_t>(p)]) seeds.push_back(p);
    }
    const double reach = options.search_radius_fraction * std::max(start.width, start.height);
    report.regions =
        refine_regions(start, goal, tracks, seeds, placed, rules.gain, rules.changed_min, reach, options.region);
    if (options.region.hold_still_regions) {
      report.still_regions =
          hold_still_regions(start, goal, tracks, undecided, placed, rules.gain, rules.changed_min, options.region);
    }
  }
  return report;
}

}  // namespace t2a::predict
