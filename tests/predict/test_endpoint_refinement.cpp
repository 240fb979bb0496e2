// predict/endpoint_refinement.hpp: a textured square moves 20 px right and 12 px up between the start and the goal
// image over a smooth background; tracks that move it to the wrong place get their ends (and, in proportion, their
// earlier steps) moved to where its texture is in the goal, and nothing else changes.
#include <track2act/predict/endpoint_refinement.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace {

using t2a::Tracks;
using t2a::io::Image;
using t2a::predict::EndpointRefinementOptions;
using t2a::predict::refine_endpoints;

constexpr int kSize = 96, kSquare = 24, kX0 = 20, kY0 = 40, kDx = 20, kDy = -12;

// A smooth gradient with a square of random colours at (x0, y0).
Image scene(int x0, int y0, bool periodic = false) {
  Image im(kSize, kSize, 3);
  for (int y = 0; y < kSize; ++y) {
    for (int x = 0; x < kSize; ++x) {
      for (int c = 0; c < 3; ++c) im.at(x, y, c) = static_cast<std::uint8_t>(60 + x / 2 + c * 10);
    }
  }
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> u(0, 255);
  for (int y = 0; y < kSquare; ++y) {
    for (int x = 0; x < kSquare; ++x) {
      for (int c = 0; c < 3; ++c) {
        const int v = periodic ? ((x / 3 + y / 3) % 2) * 200 + 20 : u(rng);
        im.at(x0 + x, y0 + y, c) = static_cast<std::uint8_t>(v);
      }
    }
  }
  return im;
}

// Points on the square, moved by (mx, my) over 8 steps, and background points that stay.
Tracks tracks(double mx, double my) {
  Tracks t(6, 8, {kSize, kSize});
  const double xs[6] = {kX0 + 8, kX0 + 16, kX0 + 12, 70, 80, 60};
  const double ys[6] = {kY0 + 8, kY0 + 16, kY0 + 12, 20, 80, 10};
  for (int p = 0; p < 6; ++p) {
    for (int s = 0; s < 8; ++s) {
      const double f = p < 3 ? s / 7.0 : 0.0;
      t.x(p, s) = static_cast<float>(xs[p] + f * mx);
      t.y(p, s) = static_cast<float>(ys[p] + f * my);
    }
  }
  return t;
}

TEST(EndpointRefinement, MovesTheEndsOfMovingPointsToTheirMatchInTheGoal) {
  const Image start = scene(kX0, kY0), goal = scene(kX0 + kDx, kY0 + kDy);
  Tracks t = tracks(8.0, 6.0);  // the right points moved, to the wrong place
  const Tracks before = t;
  EndpointRefinementOptions o;
  o.search_radius_fraction = 0.5;
  const auto report = refine_endpoints(start, goal, t, o);
  EXPECT_EQ(report.considered, 3);
  EXPECT_EQ(report.refined, 3);
  for (int p = 0; p < 3; ++p) {
    EXPECT_NEAR(t.x(p, 7), t.x(p, 0) + kDx, 0.51) << "point " << p;
    EXPECT_NEAR(t.y(p, 7), t.y(p, 0) + kDy, 0.51) << "point " << p;
    // Earlier steps move in proportion: half way at step 3.5.
    EXPECT_NEAR(t.x(p, 0), before.x(p, 0), 1e-6);
    const double sx = (t.x(p, 7) - before.x(p, 7)) * 3.0 / 7.0;
    EXPECT_NEAR(t.x(p, 3), before.x(p, 3) + sx, 1e-4);
  }
  for (int p = 3; p < 6; ++p) {  // the background: the model keeps it still, so is it kept
    for (int s = 0; s < 8; ++s) {
      EXPECT_EQ(t.x(p, s), before.x(p, s));
      EXPECT_EQ(t.y(p, s), before.y(p, s));
    }
  }
}

TEST(EndpointRefinement, LeavesAmbiguousAndFlatPatchesAlone) {
  // A checkerboard square: its patches match many places equally well.
  const Image start = scene(kX0, kY0, true), goal = scene(kX0 + kDx, kY0 + kDy, true);
  Tracks t = tracks(8.0, 6.0);
  const Tracks before = t;
  EndpointRefinementOptions o;
  o.search_radius_fraction = 0.5;
  EXPECT_EQ(refine_endpoints(start, goal, t, o).refined, 0);
  EXPECT_EQ(t.data(), before.data());
  // The gradient background has no texture worth matching: a moving background point is left alone.
  Tracks bg(1, 8, {kSize, kSize});
  for (int s = 0; s < 8; ++s) bg.x(0, s) = 70.0f + s, bg.y(0, s) = 20.0f;
  const Tracks bg_before = bg;
  EXPECT_EQ(refine_endpoints(scene(kX0, kY0), scene(kX0, kY0), bg, o).refined, 0);
  EXPECT_EQ(bg.data(), bg_before.data());
}

TEST(EndpointRefinement, RefusesImagesOfAnotherSize) {
  const Image start = scene(kX0, kY0);
  Tracks t = tracks(8.0, 6.0);
  EXPECT_THROW(refine_endpoints(start, Image(kSize / 2, kSize, 3), t), t2a::InvalidArgument);
  Tracks other(2, 8, {kSize * 2, kSize * 2});
  EXPECT_THROW(refine_endpoints(start, start, other), t2a::InvalidArgument);
}

}  // namespace
