#include <track2act/core/tracks.hpp>

#include <gtest/gtest.h>

#include <cmath>

namespace {

t2a::Tracks make_tracks(int P, int H, t2a::ImageSize size) {
  t2a::Tracks tracks(P, H, size);
  for (int p = 0; p < P; ++p) {
    for (int t = 0; t < H; ++t) {
      tracks.x(p, t) = 10.0f * p + t;
      tracks.y(p, t) = 100.0f + 3.0f * p - 2.0f * t;
    }
  }
  return tracks;
}

}  // namespace

TEST(Tracks, StoresPointsByPointAndStep) {
  auto tracks = make_tracks(3, 4, {128, 96});
  EXPECT_EQ(tracks.num_points(), 3);
  EXPECT_EQ(tracks.horizon(), 4);
  EXPECT_EQ(tracks.image_size(), (t2a::ImageSize{128, 96}));
  EXPECT_FLOAT_EQ(tracks.x(2, 3), 23.0f);
  EXPECT_FLOAT_EQ(tracks.y(2, 3), 100.0f);
  // Memory order (P, H, 2).
  EXPECT_FLOAT_EQ(tracks.data()[(2 * 4 + 3) * 2 + 1], 100.0f);
  EXPECT_TRUE(tracks.query_points().isApprox((t2a::Points2f(3, 2) << 0, 100, 10, 103, 20, 106).finished()));
}

TEST(Tracks, RejectsBadSizesAndIndices) {
  EXPECT_THROW(t2a::Tracks(-1, 8, {10, 10}), t2a::InvalidArgument);
  EXPECT_THROW(t2a::Tracks(4, 0, {10, 10}), t2a::InvalidArgument);
  EXPECT_THROW(t2a::Tracks(4, 8, {0, 10}), t2a::InvalidArgument);
  t2a::Tracks tracks(2, 2, {10, 10});
  EXPECT_THROW(tracks.x(2, 0), t2a::InvalidArgument);
  EXPECT_THROW(tracks.y(0, -1), t2a::InvalidArgument);
  EXPECT_THROW(tracks.set_visibility(std::vector<std::uint8_t>(3, 1)), t2a::ShapeError);
}

TEST(Tracks, VisibilityDefaultsToVisibleAndCanBeCleared) {
  t2a::Tracks tracks(2, 3, {10, 10});
  EXPECT_FALSE(tracks.has_visibility());
  EXPECT_TRUE(tracks.visible(1, 2));
  tracks.set_visible(1, 2, false);
  EXPECT_TRUE(tracks.has_visibility());
  EXPECT_FALSE(tracks.visible(1, 2));
  EXPECT_TRUE(tracks.visible(1, 1));
}

TEST(Tracks, ModelLayoutPutsStepTCoordinateKInChannel2tPlusK) {
  auto tracks = make_tracks(5, 8, {128, 128});
  const t2a::MatrixRowF m = t2a::to_model_layout(tracks);
  ASSERT_EQ(m.rows(), 16);
  ASSERT_EQ(m.cols(), 5);
  for (int p = 0; p < 5; ++p) {
    for (int t = 0; t < 8; ++t) {
      EXPECT_EQ(m(2 * t, p), tracks.x(p, t));
      EXPECT_EQ(m(2 * t + 1, p), tracks.y(p, t));
    }
  }
  // Rows 0 and 1 are the query points.
  EXPECT_EQ(m(0, 3), tracks.query_points()(3, 0));
  const t2a::Tracks back = t2a::tracks_from_model_layout(m, {128, 128});
  EXPECT_EQ(back.data(), tracks.data());
  EXPECT_THROW(t2a::tracks_from_model_layout(t2a::MatrixRowF(3, 5), {128, 128}), t2a::ShapeError);
}

TEST(Tracks, NormalisationMatchesTheReferenceFormula) {
  const t2a::CoordinateNormalization n;  // reference default: lo = 0, hi = 96
  EXPECT_FLOAT_EQ(n.normalize(0.0f), -1.0f);
  EXPECT_FLOAT_EQ(n.normalize(96.0f), 1.0f);
  EXPECT_FLOAT_EQ(n.normalize(48.0f), 0.0f);
  EXPECT_FLOAT_EQ(n.normalize(128.0f), 2.0f * 128.0f / 96.0f - 1.0f);
  t2a::MatrixRowF m(2, 2);
  m << 0, 24, 72, 128;
  t2a::MatrixRowF original = m;
  t2a::normalize_coordinates(m, n);
  EXPECT_FLOAT_EQ(m(0, 1), -0.5f);
  t2a::denormalize_coordinates(m, n);
  EXPECT_TRUE(m.isApprox(original, 1e-6f));
  EXPECT_THROW(t2a::normalize_coordinates(m, t2a::CoordinateNormalization{5.0f, 5.0f}), t2a::InvalidArgument);
}

TEST(Tracks, RescalingScalesXByWidthAndYByHeight) {
  auto tracks = make_tracks(2, 3, {512, 384});
  tracks.set_visible(0, 1, false);
  const t2a::Tracks small = t2a::rescaled(tracks, {128, 128});
  EXPECT_FLOAT_EQ(small.x(1, 2), tracks.x(1, 2) * 0.25f);
  EXPECT_FLOAT_EQ(small.y(1, 2), tracks.y(1, 2) * (128.0f / 384.0f));
  EXPECT_FALSE(small.visible(0, 1));
  const t2a::Tracks back = t2a::rescaled(small, {512, 384});
  for (size_t i = 0; i < back.data().size(); ++i) EXPECT_NEAR(back.data()[i], tracks.data()[i], 1e-4f);
}

TEST(Tracks, DefaultGridIsTheReferenceGrid) {
  // docs/design.md §3: 384 x 512 frame, s = 8, x_i = s + i/(g-1) (512 - 2s), y_j = s + j/(g-1) (384 - 2s).
  const t2a::Points2f grid = t2a::default_query_grid({512, 384}, 20);
  ASSERT_EQ(grid.rows(), 400);
  EXPECT_FLOAT_EQ(grid(0, 0), 8.0f);
  EXPECT_FLOAT_EQ(grid(0, 1), 8.0f);
  EXPECT_FLOAT_EQ(grid(19, 0), 504.0f);  // last of the first row: x varies fastest
  EXPECT_FLOAT_EQ(grid(19, 1), 8.0f);
  EXPECT_FLOAT_EQ(grid(20, 0), 8.0f);
  EXPECT_FLOAT_EQ(grid(20, 1), 8.0f + 368.0f / 19.0f);
  EXPECT_FLOAT_EQ(grid(399, 0), 504.0f);
  EXPECT_FLOAT_EQ(grid(399, 1), 376.0f);
  const t2a::Points2f model = t2a::rescale_points(grid, {512, 384}, {128, 128});
  EXPECT_FLOAT_EQ(model(399, 0), 126.0f);
  EXPECT_FLOAT_EQ(model(399, 1), 376.0f * 128.0f / 384.0f);
  EXPECT_THROW(t2a::default_query_grid({512, 384}, 1), t2a::InvalidArgument);
}

TEST(Tracks, DisplacementIsMaxAndFinalDistanceFromTheQueryPoint) {
  t2a::Tracks tracks(2, 3, {100, 100});
  // Point 0 goes out 5 px and comes back; point 1 moves 3-4-5 in a straight line.
  tracks.set_point(0, 0, {10, 10});
  tracks.set_point(0, 1, {13, 14});
  tracks.set_point(0, 2, {10, 10});
  tracks.set_point(1, 0, {0, 0});
  tracks.set_point(1, 1, {3, 4});
  tracks.set_point(1, 2, {6, 8});
  const Eigen::VectorXf max_d = t2a::max_displacement(tracks);
  const Eigen::VectorXf final_d = t2a::final_displacement(tracks);
  EXPECT_FLOAT_EQ(max_d[0], 5.0f);
  EXPECT_FLOAT_EQ(final_d[0], 0.0f);
  EXPECT_FLOAT_EQ(max_d[1], 10.0f);
  EXPECT_FLOAT_EQ(final_d[1], 10.0f);
}

TEST(Tracks, AllFiniteDetectsNaN) {
  auto tracks = make_tracks(2, 2, {10, 10});
  EXPECT_TRUE(tracks.all_finite());
  tracks.y(1, 1) = std::nanf("");
  EXPECT_FALSE(tracks.all_finite());
}

TEST(Tracks, MovingAnEndSpreadsTheChangeOverTheStepsAndMakingStillKeepsTheStart) {
  t2a::Tracks tracks(2, 5, {64, 64});
  for (int p = 0; p < 2; ++p) {
    for (int t = 0; t < 5; ++t) tracks.set_point(p, t, Eigen::Vector2f(10.0f + p + 2.0f * t, 20.0f - t));
  }
  t2a::move_track_end(tracks, 0, 30.0, 8.0);  // the end (18, 16) moves by (12, -8)
  EXPECT_FLOAT_EQ(tracks.x(0, 0), 10.0f);
  EXPECT_FLOAT_EQ(tracks.x(0, 2), 14.0f + 6.0f);
  EXPECT_FLOAT_EQ(tracks.y(0, 2), 18.0f - 4.0f);
  EXPECT_FLOAT_EQ(tracks.x(0, 4), 30.0f);
  EXPECT_FLOAT_EQ(tracks.y(0, 4), 8.0f);
  t2a::make_track_still(tracks, 1);
  for (int t = 0; t < 5; ++t) {
    EXPECT_FLOAT_EQ(tracks.x(1, t), 11.0f) << t;
    EXPECT_FLOAT_EQ(tracks.y(1, t), 20.0f) << t;
  }
  EXPECT_FLOAT_EQ(tracks.x(0, 1), 12.0f + 3.0f);  // the other track is left alone
}
