// predict/endpoint_refinement.hpp: a textured square moves 20 px right and 12 px up between the start and the goal
// image over a smooth background; tracks that move it to the wrong place get their ends (and, in proportion, their
// earlier steps) moved to where its texture is in the goal, and nothing else changes.
#include <track2act/predict/endpoint_refinement.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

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

// A look-alike: the goal shows the moved square twice, at its place and 26 px right, 36 px down of it. The whole
// search cannot tell the copies apart; with the model's end as the prior, each point goes to the copy near where the
// model put it, and where the model's end is near neither copy nothing moves.
TEST(EndpointRefinement, TheModelsEndDecidesBetweenLookAlikesWithThePrior) {
  const Image start = scene(kX0, kY0);
  Image goal = scene(kX0 + kDx, kY0 + kDy);
  const Image square = scene(kX0 + kDx, kY0 + kDy);
  constexpr int kCopyDx = 26, kCopyDy = 36;
  for (int y = 0; y < kSquare; ++y) {
    for (int x = 0; x < kSquare; ++x) {
      for (int c = 0; c < 3; ++c) {
        goal.at(kX0 + kDx + kCopyDx + x, kY0 + kDy + kCopyDy + y, c) = square.at(kX0 + kDx + x, kY0 + kDy + y, c);
      }
    }
  }
  EndpointRefinementOptions o;
  o.search_radius_fraction = 0.9;
  Tracks near_true = tracks(kDx - 3.0, kDy + 2.0);
  const Tracks before = near_true;
  EXPECT_EQ(refine_endpoints(start, goal, near_true, o).refined, 0);
  EXPECT_EQ(near_true.data(), before.data());
  o.prior_radius_fraction = 0.1;  // 9.6 px
  EXPECT_EQ(refine_endpoints(start, goal, near_true, o).refined, 3);
  Tracks near_copy = tracks(kDx + kCopyDx + 2.0, kDy + kCopyDy - 3.0);
  EXPECT_EQ(refine_endpoints(start, goal, near_copy, o).refined, 3);
  for (int p = 0; p < 3; ++p) {
    EXPECT_NEAR(near_true.x(p, 7), near_true.x(p, 0) + kDx, 0.51) << "point " << p;
    EXPECT_NEAR(near_true.y(p, 7), near_true.y(p, 0) + kDy, 0.51) << "point " << p;
    EXPECT_NEAR(near_copy.x(p, 7), near_copy.x(p, 0) + kDx + kCopyDx, 0.51) << "point " << p;
    EXPECT_NEAR(near_copy.y(p, 7), near_copy.y(p, 0) + kDy + kCopyDy, 0.51) << "point " << p;
  }
  Tracks between = tracks(kDx + kCopyDx / 2.0, kDy + kCopyDy / 2.0);  // 22 px from either
  const Tracks between_before = between;
  EXPECT_EQ(refine_endpoints(start, goal, between, o).refined, 0);
  EXPECT_EQ(between.data(), between_before.data());
  o.prior_radius_fraction = 1.5;
  EXPECT_THROW(refine_endpoints(start, goal, between, o), t2a::InvalidArgument);
}

// The model is wrong about which points move: it keeps the square's points still and moves a background point.
// The goal image shows the square's places changed (it left them) and the background point's place unchanged.
TEST(EndpointRefinement, TheGoalImagesChangesSayWhichPointsMove) {
  const Image start = scene(kX0, kY0), goal = scene(kX0 + kDx, kY0 + kDy);
  Tracks t = tracks(0.0, 0.0);
  for (int s = 1; s < 8; ++s) t.x(3, s) = 70.0f + 2.0f * s;  // (70, 20), 14 px right by the end
  const Tracks before = t;
  EndpointRefinementOptions o;
  o.search_radius_fraction = 0.5;
  Tracks by_default = t;  // both rules off: the model's decision stands
  refine_endpoints(start, goal, by_default, o);
  EXPECT_EQ(by_default.data(), before.data());

  o.still_max_difference = 2.0;
  o.changed_min_difference = 20.0;
  const auto report = refine_endpoints(start, goal, t, o);
  EXPECT_EQ(report.changed, 3);
  EXPECT_EQ(report.held_still, 1);
  EXPECT_EQ(report.refined, 3);
  for (int p = 0; p < 3; ++p) {  // looked for, and found where the square went
    EXPECT_NEAR(t.x(p, 7), t.x(p, 0) + kDx, 0.51) << "point " << p;
    EXPECT_NEAR(t.y(p, 7), t.y(p, 0) + kDy, 0.51) << "point " << p;
  }
  for (int s = 0; s < 8; ++s) {  // made still
    EXPECT_EQ(t.x(3, s), 70.0f);
    EXPECT_EQ(t.y(3, s), 20.0f);
  }
  for (int p = 4; p < 6; ++p) EXPECT_EQ(t.x(p, 7), before.x(p, 7)) << "point " << p;  // still, unchanged: kept

  // Exact tracks stay exact: the square's places changed, so none is held still, and each matches its true end.
  Tracks exact = tracks(kDx, kDy);
  const Tracks exact_before = exact;
  const auto exact_report = refine_endpoints(start, goal, exact, o);
  EXPECT_EQ(exact_report.held_still, 0);
  EXPECT_EQ(exact_report.changed, 0);
  for (int p = 0; p < 6; ++p) {
    EXPECT_NEAR(exact.x(p, 7), exact_before.x(p, 7), 0.51) << "point " << p;
    EXPECT_NEAR(exact.y(p, 7), exact_before.y(p, 7), 0.51) << "point " << p;
  }
}

// The same rules on a goal image that a camera took: 12 % brighter in red, 8 % in green, 5 % darker in blue, with
// read noise of 2 grey levels on both images. Fixed thresholds then see every place changed (no point is held still);
// measured against the images, the gain and the noise are divided out and the rules decide as on clean images.
TEST(EndpointRefinement, TheChangeRulesMeasureTheImagesGainAndNoise) {
  Image start = scene(kX0, kY0), goal = scene(kX0 + kDx, kY0 + kDy);
  const double gain[3] = {1.12, 1.08, 0.95};
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 2.0);
  for (int y = 0; y < kSize; ++y) {
    for (int x = 0; x < kSize; ++x) {
      for (int c = 0; c < 3; ++c) {
        const auto put = [&](Image& im, double g) {
          im.at(x, y, c) =
              static_cast<std::uint8_t>(std::clamp(std::lround(g * im.at(x, y, c) + noise(rng)), 0L, 255L));
        };
        put(start, 1.0);
        put(goal, gain[c]);
      }
    }
  }
  Tracks t = tracks(0.0, 0.0);
  for (int s = 1; s < 8; ++s) t.x(3, s) = 70.0f + 2.0f * s;  // a background point the model moves
  EndpointRefinementOptions o;
  o.search_radius_fraction = 0.5;
  o.still_max_difference = 2.0;
  o.changed_min_difference = 20.0;
  Tracks fixed = t;
  const auto fixed_report = refine_endpoints(start, goal, fixed, o);
  EXPECT_EQ(fixed_report.held_still, 0);  // the background's difference is the gain's and the noise's
  EXPECT_NE(fixed.x(3, 7), 70.0f);

  o.adapt_to_images = true;
  const auto report = refine_endpoints(start, goal, t, o);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(report.gain[c], gain[c], 0.02) << "channel " << c;
  EXPECT_NEAR(report.noise, 2.0 * std::sqrt(2.0), 0.6);  // two images' noise
  EXPECT_NEAR(report.still_threshold, 2.0 + report.noise, 1e-12);
  EXPECT_NEAR(report.changed_threshold, 20.0 + 3.0 * report.noise, 1e-12);
  EXPECT_EQ(report.held_still, 1);
  EXPECT_EQ(report.changed, 3);
  for (int s = 0; s < 8; ++s) EXPECT_EQ(t.x(3, s), 70.0f);
  for (int p = 0; p < 3; ++p) EXPECT_NEAR(t.x(p, 7), t.x(p, 0) + kDx, 1.0) << "point " << p;

  // Clean, equally exposed images: a gain of 1 and no noise, so the thresholds as written.
  const Image clean_start = scene(kX0, kY0), clean_goal = scene(kX0 + kDx, kY0 + kDy);
  Tracks c = tracks(0.0, 0.0);
  const auto clean = refine_endpoints(clean_start, clean_goal, c, o);
  EXPECT_EQ(clean.noise, 0.0);
  for (double g : clean.gain) EXPECT_EQ(g, 1.0);
  EXPECT_EQ(clean.still_threshold, 2.0);
  EXPECT_EQ(clean.changed_threshold, 20.0);
  o.changed_noise_factor = -1.0;
  EXPECT_THROW(refine_endpoints(clean_start, clean_goal, c, o), t2a::InvalidArgument);
}

// A point the model keeps still whose place changed is not sent where nothing changed: the square leaves the
// image, and the only other copy of its texture is a second square that stays where it is in both images.
TEST(EndpointRefinement, AChangedPointIsNotSentWhereNothingChanged) {
  constexpr int kBx = 60, kBy = 60;
  const Image goal = scene(kBx, kBy);
  Image start = scene(kBx, kBy);
  const Image first = scene(kX0, kY0);  // the same texture (the same seed) at (kX0, kY0)
  for (int y = kY0; y < kY0 + kSquare; ++y)
    for (int x = kX0; x < kX0 + kSquare; ++x)
      for (int c = 0; c < 3; ++c) start.at(x, y, c) = first.at(x, y, c);
  Tracks t = tracks(0.0, 0.0);
  const Tracks before = t;
  EndpointRefinementOptions o;
  o.search_radius_fraction = 0.5;
  o.changed_min_difference = 20.0;
  const auto report = refine_endpoints(start, goal, t, o);
  EXPECT_EQ(report.changed, 3);
  EXPECT_EQ(report.refined, 0);
  EXPECT_EQ(t.data(), before.data());
}

TEST(EndpointRefinement, RefusesImagesOfAnotherSize) {
  const Image start = scene(kX0, kY0);
  Tracks t = tracks(8.0, 6.0);
  EXPECT_THROW(refine_endpoints(start, Image(kSize / 2, kSize, 3), t), t2a::InvalidArgument);
  Tracks other(2, 8, {kSize * 2, kSize * 2});
  EXPECT_THROW(refine_endpoints(start, start, other), t2a::InvalidArgument);
}

// ---- Turned templates and group propagation: a square of smooth random texture (value noise on a 4-px lattice,
// bilinear) turns by 30 degrees about its centre and moves; its right third is flat, so no patch there matches.
constexpr double kTurn = 30.0 * 3.14159265358979323846 / 180.0;
constexpr double kHalf = 14.0, kCx = 40.0, kCy = 50.0, kMoveX = 18.0, kMoveY = -10.0;

Image turned_scene(double cx, double cy, double angle) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.0, 255.0);
  const int lattice = 9;  // 4-px cells over the 28-px square, plus one
  std::vector<double> v(lattice * lattice * 3);
  for (double& x : v) x = u(rng);
  auto texture = [&](double lx, double ly, int c) {  // lx, ly in [0, 2 kHalf]
    const double gx = lx / 4.0, gy = ly / 4.0;
    const int ix = std::min(static_cast<int>(gx), lattice - 2), iy = std::min(static_cast<int>(gy), lattice - 2);
    const double fx = gx - ix, fy = gy - iy;
    auto at = [&](int x, int y) { return v[(static_cast<size_t>(y) * lattice + x) * 3 + c]; };
    return (1 - fx) * (1 - fy) * at(ix, iy) + fx * (1 - fy) * at(ix + 1, iy) + (1 - fx) * fy * at(ix, iy + 1) +
           fx * fy * at(ix + 1, iy + 1);
  };
  Image im(kSize, kSize, 3);
  const double c = std::cos(angle), s = std::sin(angle);
  for (int y = 0; y < kSize; ++y) {
    for (int x = 0; x < kSize; ++x) {
      const double lx = c * (x - cx) + s * (y - cy), ly = -s * (x - cx) + c * (y - cy);  // R(-angle)
      for (int ch = 0; ch < 3; ++ch) {
        double value = 60 + x / 2 + ch * 10;
        if (std::abs(lx) <= kHalf && std::abs(ly) <= kHalf)
          value = lx > 4.0 ? 120.0 : texture(lx + kHalf, ly + kHalf, ch);
        im.at(x, y, ch) = static_cast<std::uint8_t>(std::lround(value));
      }
    }
  }
  return im;
}

// Points on the square (six textured, then two on the flat third), moved by the model 6 px right and 4 px down:
// the wrong way, and not turned.
constexpr int kTextured = 6, kOnSquare = 8;
const double kLocal[kOnSquare][2] = {{-9, -9}, {-9, 0}, {-9, 9}, {-2, -9}, {-2, 0}, {-2, 9}, {9, -6}, {9, 6}};

Tracks square_tracks() {
  Tracks t(kOnSquare, 8, {kSize, kSize});
  for (int p = 0; p < kOnSquare; ++p) {
    for (int s = 0; s < 8; ++s) {
      t.x(p, s) = static_cast<float>(kCx + kLocal[p][0] + 6.0 * s / 7.0);
      t.y(p, s) = static_cast<float>(kCy + kLocal[p][1] + 4.0 * s / 7.0);
    }
  }
  return t;
}

// Where point p of the square is in the goal.
void true_end(int p, double& x, double& y) {
  const double c = std::cos(kTurn), s = std::sin(kTurn);
  x = kCx + kMoveX + c * kLocal[p][0] - s * kLocal[p][1];
  y = kCy + kMoveY + s * kLocal[p][0] + c * kLocal[p][1];
}

TEST(EndpointRefinement, TurnedTemplatesFindPatchesOfAnObjectThatTurned) {
  const Image start = turned_scene(kCx, kCy, 0.0), goal = turned_scene(kCx + kMoveX, kCy + kMoveY, kTurn);
  EndpointRefinementOptions o;
  o.search_radius_fraction = 0.5;
  Tracks plain = square_tracks();
  const auto upright = refine_endpoints(start, goal, plain, o);
  o.turn_steps = 3;  // 0, +-15, +-30, +-45 degrees
  Tracks turned = square_tracks();
  const auto report = refine_endpoints(start, goal, turned, o);
  EXPECT_EQ(report.considered, kOnSquare);
  EXPECT_EQ(report.refined, kTextured) << "upright templates refined " << upright.refined;
  EXPECT_LT(upright.refined, kTextured);
  for (int p = 0; p < kTextured; ++p) {
    double x, y;
    true_end(p, x, y);
    EXPECT_NEAR(turned.x(p, 7), x, 1.0) << "point " << p;
    EXPECT_NEAR(turned.y(p, 7), y, 1.0) << "point " << p;
  }
  EXPECT_EQ(report.groups, 0);  // propagation is off
}

TEST(EndpointRefinement, GroupPropagationMovesPointsWhosePatchesCannotMatch) {
  const Image start = turned_scene(kCx, kCy, 0.0), goal = turned_scene(kCx + kMoveX, kCy + kMoveY, kTurn);
  EndpointRefinementOptions o;
  o.search_radius_fraction = 0.5;
  o.turn_steps = 3;
  o.propagate_groups = true;
  Tracks t = square_tracks();
  // And a background point that the model keeps still, far from the square: untouched.
  Tracks with_background(kOnSquare + 1, 8, {kSize, kSize});
  for (int p = 0; p < kOnSquare; ++p)
    for (int s = 0; s < 8; ++s) with_background.set_point(p, s, t.point(p, s));
  for (int s = 0; s < 8; ++s) with_background.set_point(kOnSquare, s, {85.0f, 10.0f});
  const auto report = refine_endpoints(start, goal, with_background, o);
  EXPECT_EQ(report.refined, kTextured);
  EXPECT_EQ(report.groups, 1);
  EXPECT_EQ(report.propagated, kOnSquare - kTextured);  // the matched ends agree with the map and stay
  for (int p = 0; p < kOnSquare; ++p) {                 // the flat third too: the square's map
    double x, y;
    true_end(p, x, y);
    EXPECT_NEAR(with_background.x(p, 7), x, 1.5) << "point " << p;
    EXPECT_NEAR(with_background.y(p, 7), y, 1.5) << "point " << p;
  }
  EXPECT_EQ(with_background.x(kOnSquare, 7), 85.0f);
  EXPECT_EQ(with_background.y(kOnSquare, 7), 10.0f);
  // Fewer matches than a group needs: nothing is propagated.
  o.min_group_matches = kTextured + 1;
  Tracks few = square_tracks();
  const auto none = refine_endpoints(start, goal, few, o);
  EXPECT_EQ(none.groups, 0);
  EXPECT_EQ(none.propagated, 0);
}

// A square that does not move, which the model moves: every textured point matches where it started, and such
// matches lend no motion to the flat third (which keeps the model's move).
TEST(EndpointRefinement, MatchesThatStayPutFormNoGroup) {
  const Image still = turned_scene(kCx, kCy, 0.0);
  EndpointRefinementOptions o;
  o.search_radius_fraction = 0.5;
  o.turn_steps = 3;
  o.propagate_groups = true;
  Tracks t = square_tracks();
  const Tracks before = t;
  const auto report = refine_endpoints(still, still, t, o);
  EXPECT_EQ(report.refined, kTextured);
  EXPECT_EQ(report.groups, 0);
  for (int p = 0; p < kTextured; ++p) {
    EXPECT_NEAR(t.x(p, 7), t.x(p, 0), 0.5) << "point " << p;
    EXPECT_NEAR(t.y(p, 7), t.y(p, 0), 0.5) << "point " << p;
  }
  for (int p = kTextured; p < kOnSquare; ++p) EXPECT_EQ(t.x(p, 7), before.x(p, 7)) << "point " << p;
}

TEST(EndpointRefinement, RefusesBadTurnAndGroupSettingsByName) {
  const Image start = scene(kX0, kY0);
  Tracks t = tracks(8.0, 6.0);
  EndpointRefinementOptions o;
  o.turn_steps = -1;
  EXPECT_THROW(refine_endpoints(start, start, t, o), t2a::InvalidArgument);
  o = EndpointRefinementOptions{};
  o.min_group_matches = 2;
  try {
    refine_endpoints(start, start, t, o);
    ADD_FAILURE() << "min_group_matches 2 was accepted";
  } catch (const t2a::InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("min_group_matches"), std::string::npos) << e.what();
  }
}

TEST(EndpointRefinement, PresetsByTheCommandLinesNames) {
  const EndpointRefinementOptions endpoints = EndpointRefinementOptions::preset("endpoints");
  EXPECT_FALSE(endpoints.propagate_groups);
  EXPECT_EQ(endpoints.still_max_difference, 0.0);
  const EndpointRefinementOptions groups = EndpointRefinementOptions::preset("groups");
  EXPECT_TRUE(groups.propagate_groups);
  EXPECT_EQ(groups.turn_steps, EndpointRefinementOptions::with_groups().turn_steps);
  EXPECT_EQ(groups.changed_min_difference, 0.0);
  const EndpointRefinementOptions changes = EndpointRefinementOptions::preset("changes");
  EXPECT_TRUE(changes.propagate_groups);
  EXPECT_EQ(changes.still_max_difference, EndpointRefinementOptions::with_changes().still_max_difference);
  EXPECT_EQ(changes.changed_min_difference, EndpointRefinementOptions::with_changes().changed_min_difference);
  try {
    EndpointRefinementOptions::preset("change");
    ADD_FAILURE() << "'change' was accepted";
  } catch (const t2a::InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("'change'"), std::string::npos) << e.what();
  }
}

TEST(EndpointRefinement, RefusesBadChangeThresholdsByName) {
  const Image start = scene(kX0, kY0);
  for (const double bad : {-1.0, 256.0, static_cast<double>(NAN)}) {
    for (const bool still : {true, false}) {
      Tracks t = tracks(8.0, 6.0);
      EndpointRefinementOptions o;
      (still ? o.still_max_difference : o.changed_min_difference) = bad;
      try {
        refine_endpoints(start, start, t, o);
        ADD_FAILURE() << bad << " was accepted";
      } catch (const t2a::InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find(still ? "still_max_difference" : "changed_min_difference"),
                  std::string::npos)
            << e.what();
      }
    }
  }
}

}  // namespace
