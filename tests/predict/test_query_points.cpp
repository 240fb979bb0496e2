#include <track2act/predict/query_points.hpp>

#include <gtest/gtest.h>

namespace t2a::predict {
namespace {

io::Image gray_image(int w, int h) { return io::Image(w, h, 3, 128); }

void paint_square(io::Image& im, int x0, int y0, int side) {
  for (int y = y0; y < y0 + side; ++y) {
    for (int x = x0; x < x0 + side; ++x) {
      im.at(x, y, 0) = 220;
      im.at(x, y, 1) = 30;
      im.at(x, y, 2) = 30;
    }
  }
}

bool in_square(const Eigen::Vector2f& p, int x0, int y0, int side) {
  return p.x() >= x0 && p.x() < x0 + side && p.y() >= y0 && p.y() < y0 + side;
}

TEST(ChangeFocusedQueries, PutTheFocusedShareWhereTheImagesDiffer) {
  io::Image start = gray_image(320, 240), goal = gray_image(320, 240);
  paint_square(start, 100, 60, 20);  // the object leaves here ...
  paint_square(goal, 160, 60, 20);   // ... and arrives here
  const QueryPoints q = change_focused_queries(start, goal);
  ASSERT_EQ(q.points.rows(), 400);
  EXPECT_FALSE(q.fell_back_to_grid);
  EXPECT_EQ(q.focused, 100);
  EXPECT_EQ(q.changed_pixels, 2 * 20 * 20);
  int on_change = 0, on_start_square = 0;
  for (int p = 0; p < q.points.rows(); ++p) {
    const Eigen::Vector2f x = q.points.row(p).transpose();
    ASSERT_TRUE(x.x() >= 0 && x.x() < 320 && x.y() >= 0 && x.y() < 240) << "point " << p << " is off the image";
    on_start_square += in_square(x, 100, 60, 20);
    on_change += in_square(x, 100, 60, 20) || in_square(x, 160, 60, 20);
  }
  // 100 focused points plus the uniform ones that happen to land there (the squares are 1% of the image).
  EXPECT_GE(on_change, 100);
  EXPECT_LE(on_change, 115);
  EXPECT_GE(on_start_square, 30);  // about half the focused points sit on the object in the start image
  // Shuffled: the focused points are not the first 100.
  int first_hundred_on_change = 0;
  for (int p = 0; p < 100; ++p) {
    const Eigen::Vector2f x = q.points.row(p).transpose();
    first_hundred_on_change += in_square(x, 100, 60, 20) || in_square(x, 160, 60, 20);
  }
  EXPECT_LT(first_hundred_on_change, 60);
}

TEST(ChangeFocusedQueries, AreDeterministicInTheSeed) {
  io::Image start = gray_image(160, 120), goal = gray_image(160, 120);
  paint_square(goal, 40, 40, 16);
  ChangeQueryOptions o;
  o.seed = 7;
  const auto a = change_focused_queries(start, goal, o), b = change_focused_queries(start, goal, o);
  EXPECT_TRUE(a.points.isApprox(b.points, 0.0f));
  o.seed = 8;
  EXPECT_FALSE(change_focused_queries(start, goal, o).points.isApprox(a.points));
}

TEST(ChangeFocusedQueries, FallBackToTheDefaultGridWhenNothingChanges) {
  const io::Image start = gray_image(256, 256);
  const QueryPoints same = change_focused_queries(start, start);
  EXPECT_TRUE(same.fell_back_to_grid);
  EXPECT_EQ(same.focused, 0);
  EXPECT_TRUE(same.points.isApprox(default_query_grid({256, 256}), 0.0f));

  // Isolated changed pixels (sensor noise) do not make a changed region: one per 4x4 cell.
  io::Image noisy = start;
  for (int y = 1; y < 256; y += 4) {
    for (int x = 2; x < 256; x += 4) noisy.at(x, y, 0) = 255;
  }
  const QueryPoints noise = change_focused_queries(start, noisy);
  EXPECT_TRUE(noise.fell_back_to_grid);
  EXPECT_EQ(noise.changed_pixels, 0);

  ChangeQueryOptions o;
  o.grid = 10;
  EXPECT_EQ(change_focused_queries(start, start, o).points.rows(), 100);
}

TEST(ChangeFocusedQueries, RefuseBadInputByName) {
  const io::Image a = gray_image(64, 48), b = gray_image(48, 64);
  try {
    change_focused_queries(a, b);
    FAIL() << "mismatched sizes were accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("64x48x3"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("48x64x3"), std::string::npos) << e.what();
  }
  EXPECT_THROW(change_focused_queries(io::Image(), a), InvalidArgument);
  ChangeQueryOptions o;
  o.grid = 1;
  EXPECT_THROW(change_focused_queries(a, a, o), InvalidArgument);
  o = {};
  o.focused_fraction = 1.5;
  EXPECT_THROW(change_focused_queries(a, a, o), InvalidArgument);
  o = {};
  o.min_change = 0.0;
  EXPECT_THROW(change_focused_queries(a, a, o), InvalidArgument);
  o = {};
  o.cell = 0;
  EXPECT_THROW(change_focused_queries(a, a, o), InvalidArgument);
}

}  // namespace
}  // namespace t2a::predict
