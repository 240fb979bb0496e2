// predict/endpoint_refinement.hpp against ground truth (issue #42): synthetic start and goal images whose objects
// move by known amounts, sub-pixel ones included, and the refined ends compared with where the objects went. Each
// test names the mutation of the library that it was checked to catch.
//
// The images: a smooth background (a sum of three plane waves of non-commensurate frequencies and directions,
// wavelengths of 40 to 47 px: the sum does not repeat) and textured objects, each a continuous function of the object's
// own coordinates. A moved object is drawn by evaluating that function at the shifted coordinates (exact resampling, no
// interpolation blur), with edges antialiased over one pixel, and rounded to 8 bits. Two textures: smooth random blobs
// (Gaussians of sigma 2 to 3.5 px) for the sub-pixel tests, and independent random pixels (a hash of the pixel's
// coordinates: a one-pixel offset decorrelates completely) where a match must be exact or not at all.
#include <track2act/predict/endpoint_refinement.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <random>
#include <string>
#include <utility>
#include <vector>

namespace refinement_ground_truth_test {

using t2a::Tracks;
using t2a::io::Image;
using t2a::predict::EndpointRefinementOptions;
using t2a::predict::EndpointRefinementReport;
using t2a::predict::refine_endpoints;

// ---- Textures and scenes

// Smooth random texture over [0, w] x [0, h]: Gaussian blobs of random sign and colour at random places, about one
// per spacing x spacing px (and a margin, so that the edges are as textured as the middle).
struct Blobs {
  struct Blob {
    double x, y, k, a[3];
  };
  std::vector<Blob> blobs;
  Blobs(unsigned seed, double w, double h, double spacing) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> ux(-6.0, w + 6.0), uy(-6.0, h + 6.0), sigma(2.0, 3.5), amp(-70.0, 70.0);
    const int count = static_cast<int>((w + 12.0) * (h + 12.0) / (spacing * spacing));
    for (int i = 0; i < count; ++i) {
      Blob b{};
      b.x = ux(rng);
      b.y = uy(rng);
      const double s = sigma(rng);
      b.k = 1.0 / (2.0 * s * s);
      for (double& a : b.a) a = amp(rng);
      blobs.push_back(b);
    }
  }
  double operator()(double u, double v, int c) const {
    double value = 128.0;
    for (const Blob& b : blobs) {
      const double d2 = (u - b.x) * (u - b.x) + (v - b.y) * (v - b.y);
      if (d2 < 100.0) value += b.a[c] * std::exp(-b.k * d2);
    }
    return value;
  }
};

// Independent random grey levels per pixel and channel: a hash of the (whole-pixel) coordinates.
double random_pixel(std::uint32_t seed, double u, double v, int c) {
  std::uint32_t h = seed ^ static_cast<std::uint32_t>(std::lround(u)) * 0x9E3779B1u ^
                    static_cast<std::uint32_t>(std::lround(v)) * 0x85EBCA77u ^
                    static_cast<std::uint32_t>(c) * 0xC2B2AE3Du;
  h ^= h >> 16;
  h *= 0x7FEB352Du;
  h ^= h >> 15;
  h *= 0x846CA68Bu;
  h ^= h >> 16;
  return static_cast<double>(h >> 24);
}

double background(double x, double y, int c) {
  return 120.0 + 18.0 * std::sin(0.131 * x + 0.057 * y + 1.3 * c) + 14.0 * std::sin(-0.043 * x + 0.149 * y + 0.7 + c) +
         10.0 * std::sin(0.0893 * x + 0.1013 * y + 2.1 * c + 0.4);
}

// An object: a texture in its own coordinates (u, v) over [0, w] x [0, h], its top-left corner at (x, y).
struct Layer {
  std::function<double(double, double, int)> texture;
  double x, y, w, h;
};

// The background with the layers drawn over it in order, edges antialiased over one pixel.
Image render(int width, int height, const std::vector<Layer>& layers) {
  Image im(width, height, 3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      for (int c = 0; c < 3; ++c) {
        double value = background(x, y, c);
        for (const Layer& l : layers) {
          const double u = x - l.x, v = y - l.y;
          const double alpha = std::clamp(0.5 + std::min({u, l.w - u, v, l.h - v}), 0.0, 1.0);
          if (alpha > 0.0) value = alpha * l.texture(u, v, c) + (1.0 - alpha) * value;
        }
        im.at(x, y, c) = static_cast<std::uint8_t>(std::clamp(std::lround(value), 0L, 255L));
      }
    }
  }
  return im;
}

// Tracks over `horizon` steps from the query points, each moved by the model's guess (gx, gy) by the last step.
struct Guess {
  double x, y, gx, gy;
};
Tracks guessed_tracks(const std::vector<Guess>& points, int width, int height, int horizon = 8) {
  Tracks t(static_cast<int>(points.size()), horizon, {width, height});
  for (int p = 0; p < t.num_points(); ++p) {
    for (int s = 0; s < horizon; ++s) {
      const double f = static_cast<double>(s) / (horizon - 1);
      t.x(p, s) = static_cast<float>(points[p].x + f * points[p].gx);
      t.y(p, s) = static_cast<float>(points[p].y + f * points[p].gy);
    }
  }
  return t;
}

// ---- 1. Sub-pixel shifts

constexpr int kSub = 96;                                 // image side
constexpr double kSubX = 24, kSubY = 24, kSubSide = 48;  // the object
constexpr double kSubLocal[4] = {10, 19, 28, 37};        // its 4 x 4 points (patches 6 to 41 px into it)

struct EndErrors {
  int refined = 0;
  double max = 0.0, mean = 0.0;  // over the points and both axes, px
};

// Refines the object's 16 points (the model guesses a 4 px, -3 px move; each query (fx, fy) px off its whole pixel)
// with the default options against the object moved by (dx, dy), and measures the ends against the truth.
EndErrors sub_pixel_errors(double dx, double dy, double fx = 0.0, double fy = 0.0) {
  const Blobs blobs(5, kSubSide, kSubSide, 4.0);
  const auto texture = [&blobs](double u, double v, int c) { return blobs(u, v, c); };
  const Image start = render(kSub, kSub, {{texture, kSubX, kSubY, kSubSide, kSubSide}});
  const Image goal = render(kSub, kSub, {{texture, kSubX + dx, kSubY + dy, kSubSide, kSubSide}});
  std::vector<Guess> points;
  for (double v : kSubLocal)
    for (double u : kSubLocal) points.push_back({kSubX + u + fx, kSubY + v + fy, 4.0, -3.0});
  Tracks t = guessed_tracks(points, kSub, kSub);
  const EndpointRefinementReport report = refine_endpoints(start, goal, t);
  EndErrors e;
  e.refined = report.refined;
  const int last = t.horizon() - 1;
  for (int p = 0; p < t.num_points(); ++p) {
    const double ex = std::abs(t.x(p, last) - (points[p].x + dx)), ey = std::abs(t.y(p, last) - (points[p].y + dy));
    e.max = std::max({e.max, ex, ey});
    e.mean += (ex + ey) / (2.0 * t.num_points());
  }
  return e;
}

// The refinement's sub-pixel step fits a parabola through the best score and its two neighbours along x (in the best
// row) and along y (in the best column). On this texture that leaves single points off by up to 0.18 px even near
// whole pixels (the correlation peak of a 9 x 9 patch is neither symmetric nor aligned with the axes), so the tests
// bound the mean error over the 16 points and both axes, which whole pixels cannot meet, and each point's error
// loosely.

// Shifts 0.15 to 0.2 px from whole pixels on both axes: rounding the ends to whole pixels is off by at least 0.15 px
// on every coordinate (a mean of 0.15 px or more). Measured (x86-64, g++ -O3): mean 0.042 px, largest 0.123 at
// (3.15, -1.85); mean 0.046, largest 0.177 at (-2.2, 4.8); mean 0.048, largest 0.140 at (1.85, 2.15).
// Mutations caught (checked): the sub-pixel step left out (detail::parabola_vertex returning 0: mean 0.15 px or
// more), and the second best taken next to the best (its neighbours: no match is unambiguous).
TEST(RefinementGroundTruth, SubPixelShiftsNearWholePixelsAreFoundToAFewHundredthsOnAverage) {
  constexpr double kMeanTolerance = 0.08, kMaxTolerance = 0.25;
  const double shifts[3][2] = {{3.15, -1.85}, {-2.2, 4.8}, {1.85, 2.15}};
  for (const auto& s : shifts) {
    ASSERT_GE(std::abs(s[0] - std::round(s[0])), 0.15 - 1e-9);  // the premise: whole pixels miss by 0.15 px or more
    ASSERT_GE(std::abs(s[1] - std::round(s[1])), 0.15 - 1e-9);
    const EndErrors e = sub_pixel_errors(s[0], s[1]);
    EXPECT_EQ(e.refined, 16) << "shift " << s[0] << ", " << s[1];
    EXPECT_LE(e.mean, kMeanTolerance) << "shift " << s[0] << ", " << s[1];
    EXPECT_LE(e.max, kMaxTolerance) << "shift " << s[0] << ", " << s[1];
  }
}

// Query points off their whole pixel (the default grid's and the change queries' are): the patch is centred on the
// nearest pixel, so the end must carry the query's own fraction. Measured (x86-64, g++ -O3) with queries 0.4 / 0.3 px
// off: the whole-pixel queries' errors exactly (mean 0.034 px, largest 0.105 at (3, -2); 0.042 and 0.123 at
// (3.15, -1.85)). Mutation caught (checked): the fraction dropped, the end at the rounded pixel's match (the library
// before this test): mean 0.352 and 0.359 px, largest 0.442 and 0.523.
TEST(RefinementGroundTruth, FractionalQueryPointsKeepTheirFraction) {
  for (const auto& [dx, dy] : {std::pair<double, double>{3.0, -2.0}, {3.15, -1.85}}) {
    SCOPED_TRACE(::testing::Message() << "shift (" << dx << ", " << dy << ")");
    const EndErrors whole = sub_pixel_errors(dx, dy);
    const EndErrors off = sub_pixel_errors(dx, dy, 0.4, 0.3);
    EXPECT_EQ(off.refined, 16);
    EXPECT_LT(off.mean, 0.08);
    EXPECT_LT(off.max, 0.25);
    EXPECT_LT(off.mean, whole.mean + 0.05);
  }
}

// Shifts near half a pixel on one or both axes: whole pixels miss by 0.45 px or more there (a mean of 0.24 px or
// more). The separable parabolas fare worst here: where y is half a pixel off, the best row runs beside the tilted
// peak's ridge and the parabola along it is off in x, by up to 0.3 px (see the report of #42). Measured: mean 0.100
// px, largest 0.289 at (5.45, -2.55); mean 0.058, largest 0.282 at (-3.52, 1.0); mean 0.054, largest 0.302 at
// (2.0, 3.48).
// Mutations caught (checked): the sub-pixel step left out (mean 0.24 px or more), its sign flipped (0.55 px off on
// the half-pixel axis).
TEST(RefinementGroundTruth, SubPixelShiftsNearHalfPixelsAreFoundOnAverage) {
  constexpr double kMeanTolerance = 0.15, kMaxTolerance = 0.4;
  const double shifts[3][2] = {{5.45, -2.55}, {-3.52, 1.0}, {2.0, 3.48}};
  for (const auto& s : shifts) {
    const EndErrors e = sub_pixel_errors(s[0], s[1]);
    EXPECT_EQ(e.refined, 16) << "shift " << s[0] << ", " << s[1];
    EXPECT_LE(e.mean, kMeanTolerance) << "shift " << s[0] << ", " << s[1];
    EXPECT_LE(e.max, kMaxTolerance) << "shift " << s[0] << ", " << s[1];
  }
}

// ---- 2. Two objects moving differently

// Object A (blobs, 56 x 40 px at (8, 40)) moves 15 px right; object B (other blobs, 56 x 44 px at (84, 44)) moves
// 10 px up. Each has a flat part (A left of u = 16, B right of u = 36) whose patches cannot match: only a group's map
// (propagate_groups) moves their points. A has 9 textured points, B 6, so A's group is the largest and comes first.
// The model moves A's points by (8, 3) and B's by (3, -3): both 7.6 px from the truth, more than group_outlier_px.
// The objects are close (their points 34 px apart, more than group_margin_px) and their matched points spread over
// 22 to 32 px: two objects much farther apart than they are large are one affine group (see the report of #42).
constexpr int kTwoW = 160, kTwoH = 120;

TEST(RefinementGroundTruth, TwoObjectsMovingDifferentlyGetAGroupEach) {
  const Blobs blobs_a(21, 56, 40, 4.0), blobs_b(22, 56, 44, 4.0);
  const auto texture_a = [&blobs_a](double u, double v, int c) { return u < 16.0 ? 150.0 + 10 * c : blobs_a(u, v, c); };
  const auto texture_b = [&blobs_b](double u, double v, int c) { return u >= 36.0 ? 90.0 + 20 * c : blobs_b(u, v, c); };
  const Image start = render(kTwoW, kTwoH, {{texture_a, 8, 40, 56, 40}, {texture_b, 84, 44, 56, 44}});
  const Image goal = render(kTwoW, kTwoH, {{texture_a, 8 + 15, 40, 56, 40}, {texture_b, 84, 44 - 10, 56, 44}});
  std::vector<Guess> points;
  std::vector<double> true_dx, true_dy;
  const auto add = [&](double x, double y, double gx, double gy, double dx, double dy) {
    points.push_back({x, y, gx, gy});
    true_dx.push_back(dx);
    true_dy.push_back(dy);
  };
  for (double v : {6.0, 20.0, 34.0})
    for (double u : {22.0, 36.0, 50.0}) add(8 + u, 40 + v, 8, 3, 15, 0);  // A, textured: 0..8
  for (double v : {10.0, 30.0}) add(8 + 8, 40 + v, 8, 3, 15, 0);          // A, flat: 9, 10
  for (double v : {6.0, 22.0, 38.0})
    for (double u : {8.0, 30.0}) add(84 + u, 44 + v, 3, -3, 0, -10);  // B, textured: 11..16
  for (double v : {12.0, 32.0}) add(84 + 42, 44 + v, 3, -3, 0, -10);  // B, flat: 17, 18
  add(80, 10, 0, 0, 0, 0);                                            // background the model keeps still: 19, 20
  add(150, 110, 0, 0, 0, 0);
  const Tracks before = guessed_tracks(points, kTwoW, kTwoH);

  Tracks t = before;
  const EndpointRefinementReport report = refine_endpoints(start, goal, t, EndpointRefinementOptions::with_groups());
  EXPECT_EQ(report.considered, 19);
  EXPECT_EQ(report.refined, 15);
  EXPECT_EQ(report.groups, 2);
  EXPECT_EQ(report.propagated, 4);  // the flat points; the matched ones agree with their map
  const int last = t.horizon() - 1;
  for (int p = 0; p < 19; ++p) {
    // Measured: 0.12 px at most (whole-pixel moves; the flat points through their group's affine map).
    EXPECT_NEAR(t.x(p, last), points[p].x + true_dx[p], 0.3) << "point " << p;
    EXPECT_NEAR(t.y(p, last), points[p].y + true_dy[p], 0.3) << "point " << p;
  }
  for (int p = 19; p < 21; ++p) {
    for (int s = 0; s < t.horizon(); ++s) {
      EXPECT_EQ(t.x(p, s), before.x(p, s)) << "point " << p;
      EXPECT_EQ(t.y(p, s), before.y(p, s)) << "point " << p;
    }
  }

  // One group only: B's flat points keep the model's guess. Mutations caught (checked): only one group ever fitted
  // (the loop over max_groups run once: the groups count, B's flat points), a group reaching every moving point
  // whatever group_margin_px (B's points take A's map).
  EndpointRefinementOptions one = EndpointRefinementOptions::with_groups();
  one.max_groups = 1;
  Tracks single = before;
  const EndpointRefinementReport single_report = refine_endpoints(start, goal, single, one);
  EXPECT_EQ(single_report.groups, 1);
  EXPECT_EQ(single_report.propagated, 2);
  for (int p = 9; p < 11; ++p) EXPECT_NEAR(single.x(p, last), points[p].x + 15, 0.3) << "A's group: point " << p;
  for (int p = 17; p < 19; ++p) {
    EXPECT_EQ(single.x(p, last), before.x(p, last)) << "no group for B: point " << p;
    EXPECT_EQ(single.y(p, last), before.y(p, last)) << "no group for B: point " << p;
  }
}

// ---- 3. The image border

// The whole scene (random pixels) shifts by (dx, dy), the camera panning. A point's patch is (2r + 1)^2 px about
// its (rounded) query point; with r = 4 it fits for 4 <= x <= width - 5 (and so in y). Points one pixel outside
// that are left exactly as the model put them, points on it are refined, and both are counted as considered.
// Mutations caught (checked): the fit test one pixel too strict (x - r <= 0, x + r >= width - 1: the points on it
// are refused) or too loose on the right and bottom (x + r > width: the points beyond it are refined), and points
// whose patch does not fit left out of `considered` (counted after the fit test).
TEST(RefinementGroundTruth, PointsWhosePatchLeavesTheImageAreLeftAsTheModelPutThem) {
  constexpr int kW = 64, kH = 48;
  const auto scene = [](double dx, double dy) {
    const auto pixels = [dx, dy](double u, double v, int c) { return random_pixel(77u, u - dx, v - dy, c); };
    return render(kW, kH, {{pixels, -1, -1, kW + 2, kH + 2}});  // covers the image, edges outside it
  };
  struct Case {
    double dx, dy;
    std::vector<Guess> outside, inside;  // one pixel beyond the fit, and on it
  };
  const Case cases[2] = {
      {5, 3, {{3, 24, 3, 1}, {30, 3, 3, 1}, {3, 3, 3, 1}}, {{4, 24, 3, 1}, {30, 4, 3, 1}, {4, 4, 3, 1}}},
      {-5,
       -3,
       {{kW - 4, 24, -3, -1}, {30, kH - 4, -3, -1}, {kW - 4, kH - 4, -3, -1}},
       {{kW - 5, 24, -3, -1}, {30, kH - 5, -3, -1}, {kW - 5, kH - 5, -3, -1}}},
  };
  for (const Case& k : cases) {
    std::vector<Guess> points = k.outside;
    points.insert(points.end(), k.inside.begin(), k.inside.end());
    points.push_back({32, 24, k.dx > 0 ? 3.0 : -3.0, k.dy > 0 ? 1.0 : -1.0});  // the middle, for comparison
    const Tracks before = guessed_tracks(points, kW, kH);
    Tracks t = before;
    const EndpointRefinementReport report = refine_endpoints(scene(0, 0), scene(k.dx, k.dy), t);
    EXPECT_EQ(report.considered, 7) << "shift " << k.dx;
    EXPECT_EQ(report.refined, 4) << "shift " << k.dx;
    for (int p = 0; p < 3; ++p) {  // outside: every step as given
      for (int s = 0; s < t.horizon(); ++s) {
        EXPECT_EQ(t.x(p, s), before.x(p, s)) << "shift " << k.dx << ", point " << p << ", step " << s;
        EXPECT_EQ(t.y(p, s), before.y(p, s)) << "shift " << k.dx << ", point " << p << ", step " << s;
      }
    }
    const int last = t.horizon() - 1;
    for (int p = 3; p < 7; ++p) {  // on the border and in the middle: the truth (measured: 0.02 px at most)
      EXPECT_NEAR(t.x(p, last), points[p].x + k.dx, 0.1) << "shift " << k.dx << ", point " << p;
      EXPECT_NEAR(t.y(p, last), points[p].y + k.dy, 0.1) << "shift " << k.dx << ", point " << p;
    }
  }
}

// ---- 4. The default search radius

// EndpointRefinementOptions{}: search_radius_fraction 0.3 of the larger side, rounded to the nearest pixel: in a
// 132 x 100 image lround(39.6) = 40 px, a square window about the point's start. A random-pixel object (24 x 24 px)
// that moves 40 px (in x, or in y) is found exactly; one that moves 41 px is not (a one-pixel offset of random pixels
// correlates with nothing), even though the model guessed 30 px of it.
// Mutations caught (checked): the radius from the smaller side (30 px), truncated (39 px) or one more (41 px); the
// search centred on the model's end instead of the start (finds the 41 px move).
TEST(RefinementGroundTruth, TheDefaultSearchRadiusIsThreeTenthsOfTheLargerSide) {
  constexpr int kW = 132, kH = 100, kRadius = 40;
  ASSERT_EQ(std::lround(EndpointRefinementOptions{}.search_radius_fraction * std::max(kW, kH)), kRadius);
  const auto pixels = [](double u, double v, int c) { return random_pixel(5u, u, v, c); };
  // The object at (ox, oy) moves by (dx, dy); its 2 x 2 points (patches 2 px into it), which the model moves by
  // 30/41 of that. Returns the tracks before and after.
  const auto run = [&](double ox, double oy, double dx, double dy, Tracks& before, Tracks& after) {
    std::vector<Guess> points;
    for (double v : {6.0, 17.0})
      for (double u : {6.0, 17.0}) points.push_back({ox + u, oy + v, dx * 30.0 / 41.0, dy * 30.0 / 41.0});
    before = after = guessed_tracks(points, kW, kH);
    const Image start = render(kW, kH, {{pixels, ox, oy, 24, 24}});
    const Image goal = render(kW, kH, {{pixels, ox + dx, oy + dy, 24, 24}});
    return refine_endpoints(start, goal, after);
  };
  for (const bool along_x : {true, false}) {
    const char* axis = along_x ? "x" : "y";
    const double ox = along_x ? 10 : 54, oy = along_x ? 38 : 8;
    for (const int move : {kRadius, kRadius + 1}) {
      const double dx = along_x ? move : 0, dy = along_x ? 0 : move;
      Tracks before, t;
      const EndpointRefinementReport report = run(ox, oy, dx, dy, before, t);
      EXPECT_EQ(report.considered, 4) << axis << " " << move;
      const int last = t.horizon() - 1;
      if (move <= kRadius) {  // found: the truth (measured: 0.023 px at most)
        EXPECT_EQ(report.refined, 4) << axis << " " << move;
        for (int p = 0; p < 4; ++p) {
          EXPECT_NEAR(t.x(p, last), t.x(p, 0) + dx, 0.1) << axis << " " << move << ", point " << p;
          EXPECT_NEAR(t.y(p, last), t.y(p, 0) + dy, 0.1) << axis << " " << move << ", point " << p;
        }
      } else {  // beyond: as given
        EXPECT_EQ(report.refined, 0) << axis << " " << move;
        EXPECT_EQ(t.data(), before.data()) << axis << " " << move;
      }
    }
  }
}

// ---- 5. min_margin: a repeated texture

// The zero-mean normalised cross-correlation of a's and b's (2r + 1)^2 patches about (ax, ay) and (bx, by), every
// channel: the refinement's score.
double ncc(const Image& a, int ax, int ay, const Image& b, int bx, int by, int r = 4) {
  double sa = 0, sb = 0, n = 0;
  for (int dy = -r; dy <= r; ++dy)
    for (int dx = -r; dx <= r; ++dx)
      for (int c = 0; c < 3; ++c) sa += a.at(ax + dx, ay + dy, c), sb += b.at(bx + dx, by + dy, c), n += 1;
  sa /= n, sb /= n;
  double ab = 0, aa = 0, bb = 0;
  for (int dy = -r; dy <= r; ++dy) {
    for (int dx = -r; dx <= r; ++dx) {
      for (int c = 0; c < 3; ++c) {
        const double u = a.at(ax + dx, ay + dy, c) - sa, v = b.at(bx + dx, by + dy, c) - sb;
        ab += u * v, aa += u * u, bb += v * v;
      }
    }
  }
  return ab / std::sqrt(aa * bb);
}

// Two random-pixel objects (20 x 20 px) at (20, 20) and (20, 46), the second a copy of the first with Gaussian noise
// of sigma grey levels; the first moves 16 px right, the second stays (26 px below the first's start, within the
// default search radius of 29 px). The first's patches match where it went (NCC 1) and their twins (the margin:
// 1 minus that NCC; measured 0 without noise, 0.0078 to 0.0084 with sigma 10, 0.041 to 0.045 with sigma 24).
// - the exact twin: ambiguous, left as the model guessed by the default min_margin (0.02);
// - sigma 10: still ambiguous by default; min_margin 0 takes the right copy, and so does a min_margin just below
//   every point's margin, while one just above it takes none;
// - sigma 24: the default takes the right copy.
// Mutations caught (checked): min_margin ignored (the exact twin moves), min_margin scaled by 1.2 (the just-below
// case is left) or by 2.5 (sigma 24 is left). Not caught: >= replaced by > (no test has an exact tie that the
// refinement accepts: see the report of #42 on min_margin 0).
TEST(RefinementGroundTruth, ARepeatedTextureIsAmbiguousUnlessMinMarginAllowsIt) {
  constexpr int kS = 96, kTwinY = 46;
  const auto pixels = [](double u, double v, int c) { return random_pixel(9u, u, v, c); };
  std::mt19937 rng(4);
  std::normal_distribution<double> unit(0.0, 1.0);
  std::vector<double> offsets(21 * 21 * 3);  // u, v = 0..20: the pixels the 20-px object covers
  for (double& o : offsets) o = unit(rng);
  std::vector<Guess> points;
  for (double v : {6.0, 13.0})
    for (double u : {6.0, 13.0}) points.push_back({20 + u, 20 + v, 8, 4});  // the model: 8 px right, 4 down
  const Tracks before = guessed_tracks(points, kS, kS);
  const int last = before.horizon() - 1;
  // Refines with a twin of the given noise; `margin` gets the smallest and largest 1 - NCC of a point with its twin.
  const auto refine = [&](double sigma, double min_margin, Tracks& t, double margin[2]) {
    const auto twin = [&](double u, double v, int c) {
      const int i = (static_cast<int>(std::lround(v)) * 21 + static_cast<int>(std::lround(u))) * 3 + c;
      return pixels(u, v, c) + sigma * offsets[static_cast<size_t>(i)];
    };
    const Image start = render(kS, kS, {{pixels, 20, 20, 20, 20}, {twin, 20, kTwinY, 20, 20}});
    const Image goal = render(kS, kS, {{pixels, 36, 20, 20, 20}, {twin, 20, kTwinY, 20, 20}});
    margin[0] = 1.0, margin[1] = 0.0;
    for (const Guess& g : points) {
      const int x = static_cast<int>(g.x), y = static_cast<int>(g.y);
      EXPECT_NEAR(ncc(start, x, y, goal, x + 16, y), 1.0, 1e-9);  // the truth
      const double m = 1.0 - ncc(start, x, y, goal, x, y + kTwinY - 20);
      margin[0] = std::min(margin[0], m), margin[1] = std::max(margin[1], m);
    }
    EndpointRefinementOptions o;
    o.min_margin = min_margin;
    t = before;
    return refine_endpoints(start, goal, t, o);
  };
  const auto at_truth = [&](const Tracks& t, const char* what) {
    for (int p = 0; p < 4; ++p) {  // measured: 0.006 px at most
      EXPECT_NEAR(t.x(p, last), points[p].x + 16, 0.1) << what << ", point " << p;
      EXPECT_NEAR(t.y(p, last), points[p].y, 0.1) << what << ", point " << p;
    }
  };
  const double kDefault = EndpointRefinementOptions{}.min_margin;
  ASSERT_EQ(kDefault, 0.02);
  Tracks t;
  double margin[2];

  const EndpointRefinementReport exact = refine(0.0, kDefault, t, margin);
  EXPECT_LT(margin[1], 1e-9);
  EXPECT_EQ(exact.considered, 4);
  EXPECT_EQ(exact.refined, 0);
  EXPECT_EQ(t.data(), before.data());

  const EndpointRefinementReport close = refine(10.0, kDefault, t, margin);
  EXPECT_GT(margin[0], 0.001);  // the premise: ambiguous by the default, not by 0
  EXPECT_LT(margin[1], kDefault);
  EXPECT_EQ(close.refined, 0);
  EXPECT_EQ(t.data(), before.data());
  const EndpointRefinementReport allowed = refine(10.0, 0.0, t, margin);
  EXPECT_EQ(allowed.refined, 4);
  at_truth(t, "sigma 10, min_margin 0");
  // min_margin is the difference of the two scores: just below every point's margin all move, just above none.
  const double lo = margin[0], hi = margin[1];
  EXPECT_EQ(refine(10.0, lo - 5e-4, t, margin).refined, 4);
  at_truth(t, "sigma 10, min_margin just below the margins");
  EXPECT_EQ(refine(10.0, hi + 5e-4, t, margin).refined, 0);
  EXPECT_EQ(t.data(), before.data());

  const EndpointRefinementReport distinct = refine(24.0, kDefault, t, margin);
  EXPECT_GT(margin[0], kDefault);  // the premise
  EXPECT_EQ(distinct.refined, 4);
  at_truth(t, "sigma 24");
}

// ---- The presets, against the values the header documents (not against the functions that make them)

// Mutations caught: any preset field changed (with_groups(): turn steps, search radius, propagation; with_changes():
// the thresholds and adapt_to_images), or a preset name mapped to another preset (checked: with_groups()'s
// turn_steps 3 -> 2, with_changes()'s changed_min_difference 20 -> 25).
TEST(RefinementGroundTruth, PresetsHoldTheDocumentedValues) {
  const EndpointRefinementOptions e = EndpointRefinementOptions::preset("endpoints");
  EXPECT_EQ(e.patch_radius, 4);
  EXPECT_EQ(e.search_radius_fraction, 0.3);
  EXPECT_EQ(e.turn_steps, 0);
  EXPECT_FALSE(e.propagate_groups);
  EXPECT_EQ(e.still_max_difference, 0.0);
  EXPECT_EQ(e.changed_min_difference, 0.0);
  EXPECT_FALSE(e.adapt_to_images);
  for (const char* name : {"groups", "changes"}) {
    const EndpointRefinementOptions g = EndpointRefinementOptions::preset(name);
    EXPECT_EQ(g.turn_steps, 3) << name;
    EXPECT_EQ(g.turn_step_deg, 15.0) << name;  // up to 45 degrees
    EXPECT_EQ(g.search_radius_fraction, 0.4) << name;
    EXPECT_TRUE(g.propagate_groups) << name;
    EXPECT_EQ(g.max_groups, 3) << name;
    EXPECT_EQ(g.patch_radius, 4) << name;
    EXPECT_EQ(g.min_margin, 0.02) << name;
  }
  const EndpointRefinementOptions g = EndpointRefinementOptions::preset("groups");
  EXPECT_EQ(g.still_max_difference, 0.0);
  EXPECT_EQ(g.changed_min_difference, 0.0);
  EXPECT_FALSE(g.adapt_to_images);
  EXPECT_FALSE(g.still_needs_contrast);
  EXPECT_FALSE(e.still_needs_contrast);
  const EndpointRefinementOptions c = EndpointRefinementOptions::preset("changes");
  EXPECT_EQ(c.still_max_difference, 2.0);
  EXPECT_EQ(c.changed_min_difference, 20.0);
  EXPECT_TRUE(c.adapt_to_images);
  EXPECT_EQ(c.still_noise_factor, 1.0);
  EXPECT_EQ(c.changed_noise_factor, 3.0);
  EXPECT_TRUE(c.still_needs_contrast);
}

// ---- The still rule on a plain object

// A plain (one-colour) 40 px square that moves 12 px to the right: its interior points' places are still covered by
// it in the goal, so the goal shows them unchanged, and shows the same colour at their true ends. The still rule
// alone makes them still (the fault that cost the plain-texture episodes); with still_needs_contrast it cannot
// decide there and keeps the model's tracks, while a background point that the model moves by mistake onto a
// different-looking place is still made still. Mutation caught (checked): decides_still always true (the interior
// points are held still again).
TEST(RefinementGroundTruth, APlainObjectsPointsAreNotHeldStillWhereTheGoalCannotTellTheAnswersApart) {
  constexpr int kSide = 128;
  const auto plain = [](double, double, int c) { return 60.0 + 50.0 * c; };
  const Image start = render(kSide, kSide, {{plain, 30, 40, 40, 40}});
  const Image goal = render(kSide, kSide, {{plain, 42, 40, 40, 40}});
  std::vector<Guess> points;
  for (double v : {50.0, 60.0, 70.0})
    for (double u : {48.0, 54.0, 60.0}) points.push_back({u, v, 12.0, 0.0});  // inside, the model exact
  const int background_point = static_cast<int>(points.size());
  points.push_back({100.0, 60.0, -30.0, 0.0});  // the background, moved by mistake onto the square
  for (const bool needs_contrast : {false, true}) {
    EndpointRefinementOptions o = EndpointRefinementOptions::with_changes();
    o.still_needs_contrast = needs_contrast;
    Tracks t = guessed_tracks(points, kSide, kSide);
    const EndpointRefinementReport report = refine_endpoints(start, goal, t, o);
    const int last = t.horizon() - 1;
    int kept = 0;
    for (int p = 0; p < background_point; ++p) kept += std::abs(t.x(p, last) - (points[p].x + 12.0)) < 1e-4;
    EXPECT_EQ(kept, needs_contrast ? background_point : 0) << "still_needs_contrast " << needs_contrast;
    EXPECT_EQ(report.undecided, needs_contrast ? background_point : 0);
    EXPECT_EQ(t.x(background_point, last), t.x(background_point, 0)) << "still_needs_contrast " << needs_contrast;
    EXPECT_EQ(report.held_still, needs_contrast ? 1 : background_point + 1);
  }
}

}  // namespace refinement_ground_truth_test
