// predict/region_refinement.hpp through refine_endpoints: a plain red square (no texture, so no patch of it
// matches) moves and turns over a shaded background; the points on it, which the model keeps still, are placed by
// the region stage where the square went, and not on a look-alike square that was in the goal's place already; where
// the goal shows two copies, it does not choose.
#include <track2act/predict/endpoint_refinement.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace region_test {

using t2a::Tracks;
using t2a::io::Image;
using t2a::predict::EndpointRefinementOptions;
using t2a::predict::refine_endpoints;

constexpr int kSize = 128;
constexpr double kHalf = 12.0, kCx = 40.0, kCy = 70.0, kMoveX = 34.0, kMoveY = -22.0;
constexpr double kTurn = 20.0 * 3.14159265358979323846 / 180.0;

// A vertical shade with plain red squares painted over it: each a square of a plane whose image is squashed
// vertically by `squash` (a table seen at a slant), turned by `angle` in that plane.
struct Square {
  double cx, cy, angle, squash = 1.0;
};
Image scene(const std::vector<Square>& squares) {
  Image im(kSize, kSize, 3);
  for (int y = 0; y < kSize; ++y) {
    for (int x = 0; x < kSize; ++x) {
      const int shade[3] = {90 + y / 4, 110 + y / 4, 70 + y / 4};
      for (int c = 0; c < 3; ++c) im.at(x, y, c) = static_cast<std::uint8_t>(shade[c]);
      for (const Square& s : squares) {
        const double cs = std::cos(s.angle), sn = std::sin(s.angle);
        const double px = x - s.cx, py = (y - s.cy) / s.squash;
        const double lx = cs * px + sn * py, ly = -sn * px + cs * py;
        if (std::abs(lx) <= kHalf && std::abs(ly) <= kHalf) {
          im.at(x, y, 0) = 200, im.at(x, y, 1) = 30, im.at(x, y, 2) = 40;
        }
      }
    }
  }
  return im;
}

// Nine points on the square (a 3 x 3 lattice 8 px apart) that the model keeps still, and three background points.
constexpr int kOnSquare = 9;
Tracks still_tracks() {
  Tracks t(kOnSquare + 3, 8, {kSize, kSize});
  for (int p = 0; p < kOnSquare + 3; ++p) {
    const double x = p < kOnSquare ? kCx + 8.0 * (p % 3 - 1) : 100.0 + 6.0 * (p - kOnSquare);
    const double y = p < kOnSquare ? kCy + 8.0 * (p / 3 - 1) : 110.0;
    for (int s = 0; s < 8; ++s) t.x(p, s) = static_cast<float>(x), t.y(p, s) = static_cast<float>(y);
  }
  return t;
}

// Where point p of the square is in the goal (turned in a plane squashed by `squash`).
void true_end(const Tracks& t, int p, double& x, double& y, double squash = 1.0) {
  const double lx = t.x(p, 0) - kCx, ly = (t.y(p, 0) - kCy) / squash, c = std::cos(kTurn), s = std::sin(kTurn);
  x = kCx + kMoveX + c * lx - s * ly;
  y = kCy + kMoveY + squash * (s * lx + c * ly);
}

EndpointRefinementOptions with_regions() {
  EndpointRefinementOptions o = EndpointRefinementOptions::with_changes();
  o.refine_regions = true;
  return o;
}

TEST(RegionRefinement, PlacesThePointsOfAnObjectWithoutTextureWhereItsRegionWent) {
  const Image start = scene({{kCx, kCy, 0.0}}), goal = scene({{kCx + kMoveX, kCy + kMoveY, kTurn}});
  Tracks patches_only = still_tracks();
  EndpointRefinementOptions patches = EndpointRefinementOptions::with_changes();
  patches.refine_regions = false;
  const auto without = refine_endpoints(start, goal, patches_only, patches);
  EXPECT_EQ(without.refined, 0);  // a plain square: no patch matches
  EXPECT_TRUE(without.regions.empty());
  Tracks t = still_tracks();
  const auto report = refine_endpoints(start, goal, t, with_regions());
  ASSERT_EQ(report.regions.size(), 1u);
  const t2a::predict::RegionMotion& r = report.regions[0];
  EXPECT_TRUE(r.found) << "cost " << r.cost << ", no motion " << r.still_cost;
  EXPECT_EQ(r.points, kOnSquare);
  EXPECT_NEAR(r.turn_deg, 20.0, 2.0);
  // Nearest-pixel sampling lets the edge sit up to half a pixel inside: 0.05 of a 24-px square.
  EXPECT_NEAR(r.scale, 1.0, 0.06) << "turn " << r.turn_deg << ", squash " << r.squash << ", cost " << r.cost;
  EXPECT_LT(r.cost, 0.5 * r.still_cost);
  for (int p = 0; p < kOnSquare; ++p) {
    double x, y;
    true_end(t, p, x, y);
    EXPECT_NEAR(t.x(p, 7), x, 1.5) << "point " << p;
    EXPECT_NEAR(t.y(p, 7), y, 1.5) << "point " << p;
    EXPECT_NEAR(t.x(p, 0), patches_only.x(p, 0), 1e-6);  // the query stays
  }
  for (int p = kOnSquare; p < kOnSquare + 3; ++p) {  // the background stays
    EXPECT_FLOAT_EQ(t.x(p, 7), t.x(p, 0));
    EXPECT_FLOAT_EQ(t.y(p, 7), t.y(p, 0));
  }
}

TEST(RegionRefinement, ATurnOnATableSeenAtASlantIsFoundAsOne) {
  // The square lies on a plane seen squashed to 0.6 of its height: its turn is no turn of the image (a similarity
  // misses it), but a turn under the plane's squash.
  constexpr double kSquash = 0.6;
  const Image start = scene({{kCx, kCy, 0.0, kSquash}}), goal = scene({{kCx + kMoveX, kCy + kMoveY, kTurn, kSquash}});
  Tracks t = still_tracks();
  for (int p = 0; p < kOnSquare; ++p) {  // the lattice squashed too, to stay on the square
    for (int s = 0; s < 8; ++s) t.y(p, s) = static_cast<float>(kCy + kSquash * (t.y(p, s) - kCy));
  }
  Tracks similarity_only = t;
  EndpointRefinementOptions unsquashed = with_regions();
  unsquashed.region.min_squash = 1.0;
  const auto upright = refine_endpoints(start, goal, similarity_only, unsquashed);
  const auto report = refine_endpoints(start, goal, t, with_regions());
  ASSERT_EQ(report.regions.size(), 1u);
  const t2a::predict::RegionMotion& r = report.regions[0];
  ASSERT_TRUE(r.found) << "cost " << r.cost << ", no motion " << r.still_cost;
  EXPECT_NEAR(r.squash, kSquash, 0.1);
  EXPECT_NEAR(r.turn_deg, 20.0, 3.0);
  ASSERT_EQ(upright.regions.size(), 1u);
  EXPECT_GT(upright.regions[0].cost, r.cost + 0.05);  // the image's own turns explain it less well
  double worst = 0.0;
  for (int p = 0; p < kOnSquare; ++p) {
    double x, y;
    true_end(t, p, x, y, kSquash);
    worst = std::max({worst, std::abs(t.x(p, 7) - x), std::abs(t.y(p, 7) - y)});
  }
  EXPECT_LT(worst, 1.5);
}

TEST(RegionRefinement, ALookAlikeThatWasThereAlreadyIsNotWhereTheObjectWent) {
  // A second square, the same colour, stands still in both images, within the search and matched by colour and
  // outline as well as the goal's, on the coarse search's own grid of shifts and turns and turned less (so that it
  // would win every tie): only that its place did not change tells it apart.
  const Square twin{kCx - 12.0, kCy - 48.0, 15.0 * 3.14159265358979323846 / 180.0};
  const Image start = scene({{kCx, kCy, 0.0}, twin}), goal = scene({{kCx + kMoveX, kCy + kMoveY, kTurn}, twin});
  Tracks t = still_tracks();
  const auto report = refine_endpoints(start, goal, t, with_regions());
  ASSERT_FALSE(report.regions.empty());
  EXPECT_TRUE(report.regions[0].found);
  for (int p = 0; p < kOnSquare; ++p) {
    double x, y;
    true_end(t, p, x, y);
    EXPECT_NEAR(t.x(p, 7), x, 1.5) << "point " << p;
    EXPECT_NEAR(t.y(p, 7), y, 1.5) << "point " << p;
  }
}

TEST(RegionRefinement, TwoCopiesWhereOneWasLeaveTheRegionUndecided) {
  // The goal shows the square twice, both places new: either explains the region as well, so the stage does not
  // choose, and says that a rival was as good.
  const Square copy{kCx - 4.0, kCy - 44.0, kTurn};
  const Image start = scene({{kCx, kCy, 0.0}}), goal = scene({{kCx + kMoveX, kCy + kMoveY, kTurn}, copy});
  Tracks t = still_tracks();
  const auto report = refine_endpoints(start, goal, t, with_regions());
  ASSERT_EQ(report.regions.size(), 1u);
  const t2a::predict::RegionMotion& r = report.regions[0];
  EXPECT_FALSE(r.found) << "cost " << r.cost << ", rival " << r.rival_cost;
  ASSERT_TRUE(std::isfinite(r.rival_cost));
  EXPECT_NEAR(r.rival_cost, r.cost, 0.05);
  EXPECT_GT(std::hypot(r.rival_dx - r.dx, r.rival_dy - r.dy), 30.0);  // the other copy
  for (int p = 0; p < kOnSquare; ++p) EXPECT_FLOAT_EQ(t.x(p, 7), t.x(p, 0));
  // Without the rule, one copy is taken.
  EndpointRefinementOptions o = with_regions();
  o.region.min_rival_margin = 0.0;
  Tracks chosen = still_tracks();
  const auto either = refine_endpoints(start, goal, chosen, o);
  ASSERT_EQ(either.regions.size(), 1u);
  EXPECT_TRUE(either.regions[0].found);
}

TEST(RegionRefinement, NothingChangedNothingMoves) {
  const Image start = scene({{kCx, kCy, 0.0}});
  Tracks t = still_tracks();
  const Tracks before = t;
  const auto report = refine_endpoints(start, start, t, with_regions());
  EXPECT_TRUE(report.regions.empty());
  for (int p = 0; p < t.num_points(); ++p) EXPECT_FLOAT_EQ(t.x(p, 7), before.x(p, 7));
}

TEST(RegionRefinement, AnObjectThatLeftTheViewIsNotPlacedAnywhere) {
  // The square is gone from the goal: its region changed, but no motion within the search explains that.
  const Image start = scene({{kCx, kCy, 0.0}}), goal = scene({});
  Tracks t = still_tracks();
  const auto report = refine_endpoints(start, goal, t, with_regions());
  ASSERT_EQ(report.regions.size(), 1u);
  EXPECT_FALSE(report.regions[0].found) << "cost " << report.regions[0].cost;
  EXPECT_EQ(report.regions[0].points, 0);
  for (int p = 0; p < kOnSquare; ++p) EXPECT_FLOAT_EQ(t.x(p, 7), t.x(p, 0));
}

// Six points of the square, two columns from x0 8 px apart, each moved by the model by (dx, 0). Where their patches
// stay on the plain square, at their places and at the model's ends, the two show the same colour, and the still
// rule cannot decide them.
constexpr double kMoveAlong = 8.0;
Tracks inner_tracks(double x0, double dx) {
  Tracks t(6, 8, {kSize, kSize});
  for (int p = 0; p < 6; ++p) {
    const double x = x0 + 8.0 * (p % 2), y = kCy + 8.0 * (p / 2 - 1);
    for (int s = 0; s < 8; ++s) t.x(p, s) = static_cast<float>(x + dx * s / 7.0), t.y(p, s) = static_cast<float>(y);
  }
  return t;
}

TEST(RegionRefinement, PointsThatTheModelMovesAlongAStillPlainSurfaceAreHeldAtTheirStart) {
  // The square stands still; the model moves its points along it (as it moves a plain wall it takes for an object).
  const Image start = scene({{kCx, kCy, 0.0}});
  Tracks t = inner_tracks(kCx - 8.0, kMoveAlong);
  const auto report = refine_endpoints(start, start, t, with_regions());
  EXPECT_EQ(report.undecided, 6);
  ASSERT_EQ(report.still_regions.size(), 1u);
  const t2a::predict::StillRegion& r = report.still_regions[0];
  EXPECT_TRUE(r.held) << "no motion " << r.still_cost << ", the model's " << r.model_cost;
  EXPECT_EQ(r.seeds, 6);
  EXPECT_NEAR(r.pixels, 625, 30);  // the 25 x 25 square alone
  EXPECT_NEAR(r.model_dx, kMoveAlong, 1e-4);
  EXPECT_LT(r.still_cost, 0.05);
  for (int p = 0; p < 6; ++p) {
    for (int s = 1; s < 8; ++s) EXPECT_FLOAT_EQ(t.x(p, s), t.x(p, 0)) << "point " << p << " step " << s;
  }
  EndpointRefinementOptions o = with_regions();
  o.region.hold_still_regions = false;
  Tracks kept = inner_tracks(kCx - 8.0, kMoveAlong);
  const auto off = refine_endpoints(start, start, kept, o);
  EXPECT_TRUE(off.still_regions.empty());
  for (int p = 0; p < 6; ++p) EXPECT_NEAR(kept.x(p, 7), kept.x(p, 0) + kMoveAlong, 1e-4);
}

TEST(RegionRefinement, TheStillTestKeepsTheModelsMotionWhereItExplainsTheGoalBetter) {
  // The square moved by less than its size, as the model says: its inner points' places still show the square (so
  // they are undecided), but the goal is explained better by the model's shift than by no motion, and they keep it.
  // Its points from the centre right: their places are on the square in the goal too.
  const Image start = scene({{kCx, kCy, 0.0}}), goal = scene({{kCx + kMoveAlong, kCy, 0.0}});
  Tracks t = inner_tracks(kCx, kMoveAlong);
  const auto report = refine_endpoints(start, goal, t, with_regions());
  EXPECT_EQ(report.undecided, 6);
  ASSERT_EQ(report.still_regions.size(), 1u);
  const t2a::predict::StillRegion& r = report.still_regions[0];
  EXPECT_FALSE(r.held);
  EXPECT_LT(r.model_cost, 0.05);
  EXPECT_GT(r.still_cost, 0.2);  // the third of the square that it left shows the background
  for (int p = 0; p < 6; ++p) EXPECT_NEAR(t.x(p, 7), t.x(p, 0) + kMoveAlong, 1e-4);
}

TEST(RegionRefinement, RefusesBadRegionSettingsByName) {
  const Image start = scene({{kCx, kCy, 0.0}});
  auto refused = [&](auto change) {
    EndpointRefinementOptions o = with_regions();
    change(o.region);
    Tracks t = still_tracks();
    try {
      refine_endpoints(start, start, t, o);
    } catch (const t2a::InvalidArgument& e) {
      return std::string(e.what()).find("region") != std::string::npos;
    }
    return false;
  };
  using Options = t2a::predict::RegionRefinementOptions;
  EXPECT_TRUE(refused([](Options& r) { r.min_seeds = 0; }));
  EXPECT_TRUE(refused([](Options& r) { r.max_turn_deg = 120.0; }));
  EXPECT_TRUE(refused([](Options& r) { r.max_scale_change = 0.9; }));
  EXPECT_TRUE(refused([](Options& r) { r.colour_tolerance = NAN; }));
  EXPECT_TRUE(refused([](Options& r) { r.max_region_fraction = 0.0; }));
  EXPECT_TRUE(refused([](Options& r) { r.max_cost = -1.0; }));
  EXPECT_TRUE(refused([](Options& r) { r.min_squash = 0.0; }));
  EXPECT_TRUE(refused([](Options& r) { r.min_rival_margin = 1.5; }));
  EXPECT_TRUE(refused([](Options& r) { r.max_still_samples = 0; }));
  EXPECT_FALSE(refused([](Options&) {}));
}

}  // namespace region_test
