// Region-level refinement: where an object's surface has no texture (a plain or smoothly shaded box), no patch of it
// matches anywhere, yet the goal image still shows where the object went: its outline and colours arrived in a place
// that changed, and left a place that changed too. The points whose place changed and that the patch-level stage
// could not place grow regions of the start by colour (an object's face, or the table around it), and each region is
// searched for the image motion (a shift, a scale, and a turn on the table seen at a slant, about its centre) under
// which
// - the region's colours are what the goal shows at its new place,
// - every new place that it covers, outside its old place, changed (an object arrives: a look-alike that was there
//   already did not change),
// - every old place it leaves changed too (the object is gone from there),
// - and its edge is where the motion puts it (the goal just outside it does not show its colour).
// The search covers every shift within the patch search's radius, coarse then fine; a motion is taken only where it
// explains the region well and far better than no motion (the table's regions never are: standing still explains
// them), and clearly better than any motion elsewhere (a region that looks like its neighbours, one square of a
// checker, stays undecided). The unplaced points that start in a taken region end where its motion sends them.
//
// A still test for the points that the patch stage could not decide (hold_still_regions): the model moves them, their
// place is unchanged, and the goal shows their colour at the model's end too (a plain wall or door that the model
// moves along itself). Their regions, of any size, are compared standing still against the model's shift of them;
// where standing still explains one clearly better, its points stay at their start.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/core/image.hpp>
#include <track2act/core/tracks.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

namespace t2a::predict {

struct RegionRefinementOptions {
  int min_seeds = 2;               // unplaced changed points in a region: fewer, it is not searched
  int min_pixels = 250;            // a smaller region pins no motion (a sliver of an edge)
  double max_turn_deg = 45.0;      // the turns searched, +-
  double max_scale_change = 0.45;  // the scales searched, 1 +- this, every 0.05
  // The table's foreshortening (its image's height over its width; 1: seen from above) searched from this to 1 by
  // 0.1: a turn on the table is a turn of the image only seen from above (1 turns the search off).
  double min_squash = 0.4;
  double step_tolerance = 12.0;      // grey levels (max over channels) between neighbouring pixels of a region
  double colour_tolerance = 48.0;    // ... and from its seed's colour
  double region_margin_px = 16.0;    // a region grows at most this far beyond the seeds' bounding box
  double max_region_fraction = 0.1;  // of the image: a larger region (the table) is not an object's
  double max_cost = 0.35;            // the best motion's mean cost, as a fraction of the change threshold
  double max_cost_vs_still = 0.7;    // ... and at most this fraction of no motion's cost
  double turn_cost_per_deg = 0.002;  // of the threshold, per degree: ties (a round or square outline) turn least
  // A motion is taken only where every rival (a motion a region's radius away) costs more by at least this fraction
  // of what the motion gains over no motion: else the region could not be told from its look-alikes.
  double min_rival_margin = 0.25;
  // Undecided points (their place unchanged, the goal's colour at the model's end the same: a plain surface) grow
  // regions of the whole start, of any size (the wall, the table); where standing still explains a region well (at
  // most max_cost) and clearly better than the model's motion of its points (at most max_cost_vs_still of that
  // motion's cost), its undecided points are held at their start. The model moves a plain wall or door along itself
  // where it confuses a new background with an object; such points would be taken for the object.
  bool hold_still_regions = true;
  int max_still_samples = 2000;  // pixels read of a region for that test (every k-th on both axes)
};

// What the still test found for one region of undecided points (held true: they were made still).
struct StillRegion {
  int seeds = 0, pixels = 0;                  // the undecided points in it, its start pixels
  double cx = 0.0, cy = 0.0;                  // px: its centre in the start
  double model_dx = 0.0, model_dy = 0.0;      // px: the median of the model's motions of its undecided points
  double still_cost = 0.0, model_cost = 0.0;  // mean per pixel, as fractions of the change threshold
  bool held = false;
};

// What the region stage found for one region (found false: no motion explained it).
struct RegionMotion {
  bool found = false;
  int seeds = 0, pixels = 0;            // the unplaced points in it, its start pixels
  double cx = 0.0, cy = 0.0;            // px: its centre in the start
  double dx = 0.0, dy = 0.0;            // px: the centre's shift
  double turn_deg = 0.0, scale = 1.0;   // about the centre
  double squash = 1.0;                  // the foreshortening under which the turn is on the table
  double cost = 0.0, still_cost = 0.0;  // mean per pixel, as fractions of the change threshold
  // The best motion whose shift lies farther than the region's radius from this one's (INFINITY: none was found):
  // a region that looks like its neighbours (one square of a checker) is explained almost as well elsewhere.
  double rival_cost = INFINITY, rival_dx = 0.0, rival_dy = 0.0;
  int points = 0;  // track ends moved to the motion
};

namespace detail {

// Refuses region settings that the search cannot use, by name.
inline void validate_region_options(const RegionRefinementOptions& o) {
  auto in = [](double v, double lo, double hi) { return v >= lo && v <= hi; };  // false for NaN
  if (o.min_seeds < 1 || o.min_pixels < 1 || !in(o.max_turn_deg, 0.0, 90.0) || !in(o.max_scale_change, 0.0, 0.5) ||
      !in(o.min_squash, 0.1, 1.0) || !in(o.step_tolerance, 0.0, 255.0) || !in(o.colour_tolerance, 0.0, 255.0) ||
      !in(o.region_margin_px, 0.0, 1e4) || !in(o.max_region_fraction, 1e-6, 1.0) || !in(o.max_cost, 0.0, 10.0) ||
      !in(o.max_cost_vs_still, 0.0, 1.0) || !in(o.turn_cost_per_deg, 0.0, 1.0) || !in(o.min_rival_margin, 0.0, 1.0) ||
      o.max_still_samples < 1) {
    throw InvalidArgument(
        "refine_endpoints: region settings need min_seeds >= 1, min_pixels >= 1, max_turn_deg in [0, 90], "
        "max_scale_change in [0, 0.5], min_squash in [0.1, 1], step_tolerance and colour_tolerance in [0, 255], "
        "region_margin_px >= 0, "
        "max_region_fraction in (0, 1], max_cost in [0, 10], max_cost_vs_still in [0, 1], turn_cost_per_deg in "
        "[0, 1], min_rival_margin in [0, 1] and max_still_samples >= 1");
  }
}

// The image motion of the search: p -> centre + shift + scale S R(turn) S^-1 (p - centre), S = diag(1, squash):
// a turn in a plane whose image is squashed vertically by `squash` (the table seen at a slant by an upright camera).
struct RegionTransform {
  double cx = 0.0, cy = 0.0, dx = 0.0, dy = 0.0, turn = 0.0, scale = 1.0, squash = 1.0;
  void apply(double x, double y, double& u, double& v) const {
    const double c = scale * std::cos(turn), s = scale * std::sin(turn);
    u = cx + dx + c * (x - cx) - s / squash * (y - cy);
    v = cy + dy + squash * s * (x - cx) + c * (y - cy);
  }
  void invert(double u, double v, double& x, double& y) const {
    const double c = std::cos(turn) / scale, s = std::sin(turn) / scale;
    const double a = u - cx - dx, b = v - cy - dy;
    x = cx + c * a + s / squash * b;
    y = cy - squash * s * a + c * b;
  }
};

// The start and goal compared pixel by pixel, with what the region search reads from them: the goal's gain per
// channel applied to the start, and which pixels changed (their 3 x 3 mean absolute difference at least the
// threshold).
class RegionScene {
 public:
  RegionScene(const io::Image& start, const io::Image& goal, const double* gain, double threshold)
      : start_(start),
        goal_(goal),
        threshold_(threshold),
        W_(start.width),
        H_(start.height),
        C_(std::min(start.channels, 3)),
        changed_(static_cast<size_t>(W_) * H_, 0) {
    for (int c = 0; c < 3; ++c) gain_[c] = gain != nullptr ? gain[c] : 1.0;
    for (int y = 0; y < H_; ++y) {
      for (int x = 0; x < W_; ++x) {
        double total = 0.0;
        int n = 0;
        for (int v = std::max(0, y - 1); v <= std::min(H_ - 1, y + 1); ++v) {
          for (int u = std::max(0, x - 1); u <= std::min(W_ - 1, x + 1); ++u) {
            for (int c = 0; c < C_; ++c, ++n) total += std::abs(gain_[c] * start.at(u, v, c) - goal.at(u, v, c));
          }
        }
        changed_[index(x, y)] = total >= threshold_ * n ? 1 : 0;
      }
    }
  }
  int width() const { return W_; }
  int height() const { return H_; }
  double threshold() const { return threshold_; }
  size_t index(int x, int y) const { return static_cast<size_t>(y) * W_ + x; }
  bool inside(int x, int y) const { return x >= 0 && y >= 0 && x < W_ && y < H_; }
  bool changed(int x, int y) const { return changed_[index(x, y)] != 0; }
  // The start's colour at (x, y) under the goal's gain.
  std::array<double, 3> start_colour(int x, int y) const {
    std::array<double, 3> c{0.0, 0.0, 0.0};
    for (int k = 0; k < C_; ++k) c[k] = gain_[k] * start_.at(x, y, k);
    return c;
  }
  // The mean absolute difference over the channels of the goal at (x, y) and a colour.
  double goal_difference(int x, int y, const std::array<double, 3>& colour) const {
    double total = 0.0;
    for (int k = 0; k < C_; ++k) total += std::abs(goal_.at(x, y, k) - colour[k]);
    return total / C_;
  }

 private:
  const io::Image& start_;
  const io::Image& goal_;
  double gain_[3] = {1.0, 1.0, 1.0};
  double threshold_;
  int W_, H_, C_;
  std::vector<std::uint8_t> changed_;
};

// A box of pixels, inclusive.
struct PixelBox {
  int x0, x1, y0, y1;
  bool contains(int x, int y) const { return x >= x0 && x <= x1 && y >= y0 && y <= y1; }
};

// The region of `seed`: the pixels of `box` 4-connected to it through neighbours at most step_tolerance apart, each
// within colour_tolerance of the seed's colour (grey levels, max over channels), labelled `label` in `labels` (0:
// none yet). Returns its size, or -1 when it grew past max_pixels (its pixels then stay labelled, so that no seed
// inside it grows it again).
inline int grow_region(const RegionScene& scene, std::array<int, 2> seed, const PixelBox& box, int max_pixels,
                       const RegionRefinementOptions& options, std::uint16_t label, std::vector<std::uint16_t>& labels,
                       std::vector<std::array<int, 2>>& stack) {
  auto apart = [](const std::array<double, 3>& a, const std::array<double, 3>& b) {
    return std::max({std::abs(a[0] - b[0]), std::abs(a[1] - b[1]), std::abs(a[2] - b[2])});
  };
  const std::array<double, 3> colour = scene.start_colour(seed[0], seed[1]);
  stack.assign(1, seed);
  labels[scene.index(seed[0], seed[1])] = label;
  int size = 1;
  while (!stack.empty()) {
    const auto [x, y] = stack.back();
    stack.pop_back();
    const std::array<double, 3> here = scene.start_colour(x, y);
    const int next[4][2] = {{x + 1, y}, {x - 1, y}, {x, y + 1}, {x, y - 1}};
    for (const auto& n : next) {
      if (!box.contains(n[0], n[1]) || labels[scene.index(n[0], n[1])] != 0) continue;
      const std::array<double, 3> there = scene.start_colour(n[0], n[1]);
      if (apart(here, there) > options.step_tolerance || apart(colour, there) > options.colour_tolerance) continue;
      labels[scene.index(n[0], n[1])] = label;
      stack.push_back({n[0], n[1]});
      ++size;
    }
  }
  return size <= max_pixels ? size : -1;
}

// How well a motion explains the goal over the region's sampled pixels, each cost at most the threshold:
// - a region pixel: the goal's difference from its colour at its new place; plus the threshold where that new place
//   (outside the old region) did not change, or where the old place that no pixel covers any more did not change;
// - a pixel just outside the region (its ring): the threshold less the goal's difference, at its new place, from the
//   colour of the region pixel beside it (the object's edge must be where the motion puts it: a region shrunk or
//   shifted inside the object's new place matches its colours everywhere but here);
// the region's mean and the ring's weighed 1 - edge_weight and edge_weight, as a fraction of the threshold.
class RegionCost {
 public:
  RegionCost(const RegionScene& scene, const std::vector<std::uint16_t>& labels, std::uint16_t label,
             std::vector<std::array<int, 2>> pixels, std::vector<std::array<int, 4>> ring, double edge_weight = 0.5)
      : scene_(scene),
        labels_(labels),
        label_(label),
        pixels_(std::move(pixels)),
        ring_(std::move(ring)),
        edge_weight_(edge_weight) {
    colours_.reserve(pixels_.size());
    for (const auto& p : pixels_) colours_.push_back(scene.start_colour(p[0], p[1]));
    for (const auto& r : ring_) ring_colours_.push_back(scene.start_colour(r[2], r[3]));
  }
  double operator()(const RegionTransform& T) const {
    const double tau = scene_.threshold();
    double total = 0.0;
    for (size_t i = 0; i < pixels_.size(); ++i) {
      const int x = pixels_[i][0], y = pixels_[i][1];
      int qx, qy;
      if (!moved(T, x, y, qx, qy)) {
        total += 2.0 * tau;
        continue;
      }
      total += std::min(scene_.goal_difference(qx, qy, colours_[i]), tau);
      if (!in_region(qx, qy) && !scene_.changed(qx, qy)) total += tau;  // arrived where nothing changed
      double sx, sy;
      T.invert(x, y, sx, sy);
      const int bx = static_cast<int>(std::lround(sx)), by = static_cast<int>(std::lround(sy));
      if (!in_region(bx, by) && !scene_.changed(x, y)) total += tau;  // left a place that shows no change
    }
    double edge = 0.0;
    for (size_t i = 0; i < ring_.size(); ++i) {
      int qx, qy;
      if (moved(T, ring_[i][0], ring_[i][1], qx, qy)) {
        edge += tau - std::min(scene_.goal_difference(qx, qy, ring_colours_[i]), tau);
      }
    }
    return (1.0 - edge_weight_) * total / (tau * static_cast<double>(std::max<size_t>(pixels_.size(), 1))) +
           edge_weight_ * edge / (tau * static_cast<double>(std::max<size_t>(ring_.size(), 1)));
  }

 private:
  bool moved(const RegionTransform& T, int x, int y, int& qx, int& qy) const {
    double u, v;
    T.apply(x, y, u, v);
    qx = static_cast<int>(std::lround(u)), qy = static_cast<int>(std::lround(v));
    return scene_.inside(qx, qy);
  }
  bool in_region(int x, int y) const { return scene_.inside(x, y) && labels_[scene_.index(x, y)] == label_; }
  const RegionScene& scene_;
  const std::vector<std::uint16_t>& labels_;
  std::uint16_t label_;
  std::vector<std::array<int, 2>> pixels_;
  std::vector<std::array<int, 4>> ring_;  // x, y outside the region; x, y of the region pixel beside it
  std::vector<std::array<double, 3>> colours_, ring_colours_;
  double edge_weight_;
};

// The pixels just outside the region labelled `label` (4-neighbours of one of its pixels, in the image), each with
// that pixel; every stride-th of them.
inline std::vector<std::array<int, 4>> region_ring(const RegionScene& scene, const std::vector<std::uint16_t>& labels,
                                                   std::uint16_t label, const PixelBox& box, int stride) {
  std::vector<std::array<int, 4>> out;
  int count = 0;
  for (int y = box.y0; y <= box.y1; ++y) {
    for (int x = box.x0; x <= box.x1; ++x) {
      if (labels[scene.index(x, y)] != label) continue;
      const int next[4][2] = {{x + 1, y}, {x - 1, y}, {x, y + 1}, {x, y - 1}};
      for (const auto& n : next) {
        if (scene.inside(n[0], n[1]) && labels[scene.index(n[0], n[1])] != label) {
          if (count++ % stride == 0) out.push_back({n[0], n[1], x, y});
          break;
        }
      }
    }
  }
  return out;
}

// The pixels of `box` labelled `label`, every stride-th on both axes.
inline std::vector<std::array<int, 2>> region_pixels(const RegionScene& scene, const std::vector<std::uint16_t>& labels,
                                                     std::uint16_t label, const PixelBox& box, int stride) {
  std::vector<std::array<int, 2>> out;
  for (int y = box.y0; y <= box.y1; y += stride) {
    for (int x = box.x0; x <= box.x1; x += stride) {
      if (labels[scene.index(x, y)] == label) out.push_back({x, y});
    }
  }
  return out;
}

// A grid of motions: shifts dx0 +- reach by step (both axes), turns turn0 +- turn_reach by turn_step, the scales
// and the squashes.
struct RegionGrid {
  double dx0, dy0, reach, step, turn0, turn_reach, turn_step;
  std::vector<double> scales, squashes;
};

struct ScoredMotion {
  RegionTransform T;
  double cost = INFINITY;  // with the turn's penalty
};

// The `keep` lowest-cost motions of the grid, each farther than `apart` px (shift) from the others kept, best first.
inline std::vector<ScoredMotion> best_region_motions(const RegionCost& cost, RegionTransform T, const RegionGrid& g,
                                                     double turn_cost_per_rad, size_t keep, double apart) {
  std::vector<ScoredMotion> best;
  const int n = static_cast<int>(std::lround(g.reach / g.step));
  const int nt = g.turn_step > 0.0 ? static_cast<int>(std::lround(g.turn_reach / g.turn_step)) : 0;
  for (int k = -nt; k <= nt; ++k) {
    T.turn = g.turn0 + k * g.turn_step;
    for (size_t q = 0; q < g.scales.size() * g.squashes.size(); ++q) {
      T.scale = g.scales[q % g.scales.size()], T.squash = g.squashes[q / g.scales.size()];
      for (int j = -n; j <= n; ++j) {
        for (int i = -n; i <= n; ++i) {
          T.dx = g.dx0 + i * g.step, T.dy = g.dy0 + j * g.step;
          const double c = cost(T) + turn_cost_per_rad * std::abs(T.turn);
          if (best.size() == keep && !(c < best.back().cost)) continue;
          // A motion near one kept replaces it when better, else is dropped.
          auto near = std::find_if(best.begin(), best.end(), [&](const ScoredMotion& m) {
            return std::hypot(m.T.dx - T.dx, m.T.dy - T.dy) <= apart;
          });
          if (near != best.end()) {
            if (!(c < near->cost)) continue;
            best.erase(near);
          } else if (best.size() == keep) {
            best.pop_back();
          }
          best.insert(
              std::upper_bound(best.begin(), best.end(), c, [](double v, const ScoredMotion& m) { return v < m.cost; }),
              ScoredMotion{T, c});
        }
      }
    }
  }
  return best;
}

// One region's motion: a coarse search over every shift within `reach` and every turn, its three best refined.
inline RegionMotion search_region_motion(const RegionScene& scene, const std::vector<std::uint16_t>& labels,
                                         std::uint16_t label, const PixelBox& box, double reach,
                                         const RegionRefinementOptions& options) {
  RegionMotion result;
  const std::vector<std::array<int, 2>> all = region_pixels(scene, labels, label, box, 1);
  result.pixels = static_cast<int>(all.size());
  for (const auto& p : all) result.cx += p[0], result.cy += p[1];
  result.cx /= std::max(result.pixels, 1), result.cy /= std::max(result.pixels, 1);
  const int stride = std::max(1, static_cast<int>(std::ceil(std::sqrt(result.pixels / 150.0))));
  // The edge weighs as much as the inside (RegionCost's default): it is what tells a region's size and turn apart.
  const RegionCost coarse(scene, labels, label, region_pixels(scene, labels, label, box, stride),
                          region_ring(scene, labels, label, box, stride));
  // The refinement's first stages read at least about 300 pixels (a large region every other pixel or fewer), its
  // last every pixel: fewer miss a small region's turn.
  const int medium_stride = std::max(1, static_cast<int>(std::floor(std::sqrt(result.pixels / 300.0))));
  const RegionCost medium(scene, labels, label, region_pixels(scene, labels, label, box, medium_stride),
                          region_ring(scene, labels, label, box, medium_stride));
  const RegionCost fine(scene, labels, label, all, region_ring(scene, labels, label, box, 1));
  const double kDeg = 3.14159265358979323846 / 180.0, turn_cost = options.turn_cost_per_deg / kDeg;
  RegionTransform T;
  T.cx = result.cx, T.cy = result.cy;
  const double turns = options.max_turn_deg * kDeg;
  const double radius = std::sqrt(result.pixels / 3.14159265358979323846);
  // Coarse: about 150 pixels, shifts every 4 px, turns every 15 degrees, two scales (an object that crosses the table
  // changes its size in the image by a third and more); the candidates kept lie a radius apart, so that a rival
  // explanation elsewhere is among them.
  std::vector<ScoredMotion> candidates =
      best_region_motions(coarse, T, {0.0, 0.0, reach, 4.0, 0.0, turns, 15.0 * kDeg, {0.75, 1.0}, {1.0}}, turn_cost, 3,
                          std::max(8.0, radius));
  const int ns = static_cast<int>(std::floor(options.max_scale_change / 0.05 + 1e-9));
  std::vector<double> scales, squashes;
  for (int k = -ns; k <= ns; ++k) scales.push_back(1.0 + 0.05 * k);
  for (double q = 1.0; q >= options.min_squash - 1e-9; q -= 0.1) squashes.push_back(q);
  const double coarse_still = coarse(T);
  std::vector<ScoredMotion> refined;
  for (const ScoredMotion& c : candidates) {
    if (!(c.cost < coarse_still)) continue;  // no better than no motion: not refined
    // One or two parameters at a time: shifts and turns near the candidate; the scale; every turn under every
    // squash; the scale again; then all of them finely, on every pixel.
    auto search = [&](const RegionTransform& from, const RegionGrid& grid) {
      return best_region_motions(medium, from, grid, turn_cost, 1, 0.0)[0].T;
    };
    RegionTransform m = search(c.T, {c.T.dx, c.T.dy, 4.0, 1.0, c.T.turn, 15.0 * kDeg, 5.0 * kDeg, {c.T.scale}, {1.0}});
    m = search(m, {m.dx, m.dy, 1.0, 1.0, m.turn, 0.0, 0.0, scales, {1.0}});
    m = search(m, {m.dx, m.dy, 1.0, 1.0, 0.0, turns, 5.0 * kDeg, {m.scale}, squashes});
    m = search(m, {m.dx, m.dy, 1.0, 1.0, m.turn, 0.0, 0.0, scales, {m.squash}});
    const ScoredMotion finest =
        best_region_motions(fine, m,
                            {m.dx,
                             m.dy,
                             1.0,
                             0.5,
                             m.turn,
                             2.0 * kDeg,
                             1.0 * kDeg,
                             {m.scale - 0.025, m.scale, m.scale + 0.025},
                             {std::min(1.0, m.squash + 0.05), m.squash, std::max(options.min_squash, m.squash - 0.05)}},
                            turn_cost, 1, 0.0)[0];
    refined.push_back(finest);
  }
  ScoredMotion best;
  for (const ScoredMotion& r : refined) {
    if (r.cost < best.cost) best = r;
  }
  for (const ScoredMotion& r : refined) {
    if (std::hypot(r.T.dx - best.T.dx, r.T.dy - best.T.dy) > radius && r.cost < result.rival_cost) {
      result.rival_cost = r.cost, result.rival_dx = r.T.dx, result.rival_dy = r.T.dy;
    }
  }
  result.still_cost = fine(T);
  if (!std::isfinite(best.cost)) {  // nothing better than no motion
    result.cost = result.still_cost;
    return result;
  }
  result.cost = best.cost;
  result.dx = best.T.dx, result.dy = best.T.dy, result.turn_deg = best.T.turn / kDeg, result.scale = best.T.scale;
  result.squash = best.T.squash;
  result.found = result.cost <= options.max_cost && result.cost <= options.max_cost_vs_still * result.still_cost &&
                 !(result.rival_cost < result.cost + options.min_rival_margin * (result.still_cost - result.cost));
  return result;
}

}  // namespace detail

// The region stage over `tracks` (pixels of `start`): `seeds` are the points whose place changed and whose end no
// patch placed; `placed` marks the points whose end the patch stage set (they keep it), and the stage marks there
// the points that it moves. `gain` is the goal's gain per
// channel (null: 1), `threshold` the change threshold in grey levels (> 0), `reach` the shifts searched (px). Each
// seed not yet in a region grows one; each region of at most max_region_fraction of the image with min_seeds seeds
// is searched, and where a motion explains it, the unplaced points that start in it take their end from it.
inline std::vector<RegionMotion> refine_regions(const io::Image& start, const io::Image& goal, Tracks& tracks,
                                                const std::vector<int>& seeds, std::vector<bool>& placed,
                                                const double* gain, double threshold, double reach,
                                                const RegionRefinementOptions& options = {}) {
  std::vector<RegionMotion> out;
  if (static_cast<int>(seeds.size()) < options.min_seeds || !(threshold > 0.0)) return out;
  const detail::RegionScene scene(start, goal, gain, threshold);
  auto pixel_of = [&](int p) -> std::array<int, 2> {
    return {static_cast<int>(std::lround(tracks.x(p, 0))), static_cast<int>(std::lround(tracks.y(p, 0)))};
  };
  detail::PixelBox box{scene.width(), -1, scene.height(), -1};
  for (int p : seeds) {
    const auto q = pixel_of(p);
    box.x0 = std::min(box.x0, q[0]), box.x1 = std::max(box.x1, q[0]);
    box.y0 = std::min(box.y0, q[1]), box.y1 = std::max(box.y1, q[1]);
  }
  const int m = static_cast<int>(std::lround(options.region_margin_px));
  box = {std::max(0, box.x0 - m), std::min(scene.width() - 1, box.x1 + m), std::max(0, box.y0 - m),
         std::min(scene.height() - 1, box.y1 + m)};
  const int max_pixels = static_cast<int>(options.max_region_fraction * scene.width() * scene.height());
  std::vector<std::uint16_t> labels(static_cast<size_t>(scene.width()) * scene.height(), 0);
  std::vector<std::array<int, 2>> stack;
  std::vector<int> sizes(1, 0);  // by label
  for (int p : seeds) {
    const auto q = pixel_of(p);
    if (!box.contains(q[0], q[1]) || labels[scene.index(q[0], q[1])] != 0 || sizes.size() >= 0xffff) continue;
    const auto label = static_cast<std::uint16_t>(sizes.size());
    sizes.push_back(detail::grow_region(scene, q, box, max_pixels, options, label, labels, stack));
  }
  std::vector<int> seeds_in(sizes.size(), 0);
  for (int p : seeds) {
    const auto q = pixel_of(p);
    if (box.contains(q[0], q[1])) ++seeds_in[labels[scene.index(q[0], q[1])]];
  }
  const int last = tracks.horizon() - 1;
  for (size_t label = 1; label < sizes.size(); ++label) {
    if (sizes[label] < options.min_pixels || seeds_in[label] < options.min_seeds) continue;
    RegionMotion r =
        detail::search_region_motion(scene, labels, static_cast<std::uint16_t>(label), box, reach, options);
    r.seeds = seeds_in[label];
    if (r.found) {
      detail::RegionTransform T;
      T.cx = r.cx, T.cy = r.cy, T.dx = r.dx, T.dy = r.dy, T.turn = r.turn_deg * 3.14159265358979323846 / 180.0;
      T.scale = r.scale, T.squash = r.squash;
      for (int p = 0; p < tracks.num_points() && last > 0; ++p) {
        const auto q = pixel_of(p);
        if (placed[static_cast<size_t>(p)] || !box.contains(q[0], q[1]) || labels[scene.index(q[0], q[1])] != label)
          continue;
        double u, v;
        T.apply(tracks.x(p, 0), tracks.y(p, 0), u, v);
        move_track_end(tracks, p, u, v);
        placed[static_cast<size_t>(p)] = true;
        ++r.points;
      }
    }
    out.push_back(r);
  }
  return out;
}

// The still test over `tracks` (pixels of `start`): `undecided` are the points that the model moves whose place is
// unchanged while the goal shows their colour at the model's end too; those marked in `placed` are skipped. Each
// grows a region of the whole start (any size: a wall, the table); a region with min_seeds of them and min_pixels is
// compared standing still against the median of the model's motions of its points (a shift), and where standing
// still explains it at most max_cost and at most max_cost_vs_still of that shift's cost, its undecided points are
// made still. `gain` and `threshold` as for refine_regions.
inline std::vector<StillRegion> hold_still_regions(const io::Image& start, const io::Image& goal, Tracks& tracks,
                                                   const std::vector<int>& undecided, const std::vector<bool>& placed,
                                                   const double* gain, double threshold,
                                                   const RegionRefinementOptions& options = {}) {
  std::vector<StillRegion> out;
  std::vector<int> seeds;
  for (int p : undecided) {
    if (!placed[static_cast<size_t>(p)]) seeds.push_back(p);
  }
  if (static_cast<int>(seeds.size()) < options.min_seeds || !(threshold > 0.0) || tracks.horizon() < 2) return out;
  const detail::RegionScene scene(start, goal, gain, threshold);
  const detail::PixelBox box{0, scene.width() - 1, 0, scene.height() - 1};
  auto pixel_of = [&](int p) -> std::array<int, 2> {
    return {std::clamp(static_cast<int>(std::lround(tracks.x(p, 0))), 0, scene.width() - 1),
            std::clamp(static_cast<int>(std::lround(tracks.y(p, 0))), 0, scene.height() - 1)};
  };
  std::vector<std::uint16_t> labels(static_cast<size_t>(scene.width()) * scene.height(), 0);
  std::vector<std::array<int, 2>> stack;
  std::vector<std::vector<int>> members(1);  // by label: its seeds
  const int every_pixel = scene.width() * scene.height();
  for (int p : seeds) {
    const auto q = pixel_of(p);
    std::uint16_t label = labels[scene.index(q[0], q[1])];
    if (label == 0) {
      if (members.size() >= 0xffff) continue;
      label = static_cast<std::uint16_t>(members.size());
      members.emplace_back();
      detail::grow_region(scene, q, box, every_pixel, options, label, labels, stack);
    }
    members[label].push_back(p);
  }
  const int last = tracks.horizon() - 1;
  for (size_t label = 1; label < members.size(); ++label) {
    const std::vector<int>& in = members[label];
    if (static_cast<int>(in.size()) < options.min_seeds) continue;
    const auto l = static_cast<std::uint16_t>(label);
    StillRegion r;
    r.seeds = static_cast<int>(in.size());
    const std::vector<std::array<int, 2>> all = detail::region_pixels(scene, labels, l, box, 1);
    r.pixels = static_cast<int>(all.size());
    if (r.pixels < options.min_pixels) continue;
    for (const auto& q : all) r.cx += q[0], r.cy += q[1];
    r.cx /= r.pixels, r.cy /= r.pixels;
    std::vector<double> dx, dy;
    for (int p : in) dx.push_back(tracks.x(p, last) - tracks.x(p, 0)), dy.push_back(tracks.y(p, last) - tracks.y(p, 0));
    auto median = [](std::vector<double>& v) {
      std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
      return v[v.size() / 2];
    };
    r.model_dx = median(dx), r.model_dy = median(dy);
    const int stride =
        std::max(1, static_cast<int>(std::ceil(std::sqrt(static_cast<double>(r.pixels) / options.max_still_samples))));
    // Inside only: a region of the background meets its neighbours at soft edges (a speckle, a shade), where the
    // edge term costs a still region about as much as a moved one; a shift is told from no motion by where its
    // pixels arrive and what they leave.
    const detail::RegionCost cost(scene, labels, l,
                                  stride == 1 ? all : detail::region_pixels(scene, labels, l, box, stride), {}, 0.0);
    detail::RegionTransform T;
    T.cx = r.cx, T.cy = r.cy;
    r.still_cost = cost(T);
    T.dx = r.model_dx, T.dy = r.model_dy;
    r.model_cost = cost(T);
    r.held = r.still_cost <= options.max_cost && r.still_cost <= options.max_cost_vs_still * r.model_cost;
    if (r.held) {
      for (int p : in) make_track_still(tracks, p);
    }
    out.push_back(r);
  }
  return out;
}

}  // namespace t2a::predict
