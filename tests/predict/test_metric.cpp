#include <gtest/gtest.h>

#include <track2act/predict/track_consensus.hpp>
#include <track2act/predict/track_metric.hpp>

#include <vector>

namespace {

TEST(TrackMetric, HandMadeTracksWithKnownDelta) {
  // Two points, steps 0..2. Point A is 0.5 px off at both predicted steps: within every x. Point B is 5.5 px off
  // at step 1 (within x = 6..10) and 20 px off at step 2 (never). δ(step 1) = (1 + 0.5) / 2, δ(step 2) = 0.5.
  t2a::Tracks gt(2, 3, {100, 100}), pred(2, 3, {100, 100});
  for (int t = 0; t < 3; ++t) {
    gt.set_point(0, t, {10.0f + t, 20.0f});
    gt.set_point(1, t, {50.0f, 50.0f + t});
  }
  pred = gt;
  pred.set_point(0, 1, {11.0f, 20.5f});
  pred.set_point(0, 2, {12.3f, 19.6f});
  pred.set_point(1, 1, {55.5f, 51.0f});
  pred.set_point(1, 2, {50.0f, 72.0f});
  const auto m = t2a::predict::track_metric(pred, gt);
  EXPECT_NEAR(m.delta, 0.625, 1e-12);
  EXPECT_NEAR(m.delta_x[0], 0.5, 1e-12);   // x = 1: only A
  EXPECT_NEAR(m.delta_x[5], 0.75, 1e-12);  // x = 6: A twice, B once
  EXPECT_NEAR(t2a::predict::track_metric(gt, gt).delta, 1.0, 1e-12);

  // A prediction in half the resolution is rescaled first.
  const auto half = t2a::rescaled(gt, {50, 50});
  EXPECT_NEAR(t2a::predict::track_metric(half, gt).delta, 1.0, 1e-6);
  EXPECT_THROW(t2a::predict::track_metric(t2a::Tracks(3, 3, {100, 100}), gt), t2a::ShapeError);
}

TEST(MedianTracks, EveryCoordinateIsTheMedianOfTheSamples) {
  // One point, two steps; x at step 1 over the samples: 3, 9, 1 (median 3), then 3, 9, 1, 5 (median (3 + 5) / 2).
  // y: one sample far off, which the median ignores.
  std::vector<t2a::Tracks> samples(3, t2a::Tracks(1, 2, {64, 64}));
  const float xs[] = {3.0f, 9.0f, 1.0f, 5.0f}, ys[] = {10.0f, 11.0f, 60.0f, 12.0f};
  for (int k = 0; k < 3; ++k) samples[static_cast<size_t>(k)].set_point(0, 1, {xs[k], ys[k]});
  auto m = t2a::predict::median_tracks(samples);
  EXPECT_EQ(m.point(0, 1), Eigen::Vector2f(3.0f, 11.0f));
  EXPECT_FALSE(m.has_visibility());
  samples.push_back(t2a::Tracks(1, 2, {64, 64}));
  samples[3].set_point(0, 1, {xs[3], ys[3]});
  m = t2a::predict::median_tracks(samples);
  EXPECT_EQ(m.point(0, 1), Eigen::Vector2f(4.0f, 11.5f));
  EXPECT_EQ(t2a::predict::median_tracks({samples[1]}).data(), samples[1].data());

  // Visible where more than half of the samples say so (2 of 4 is not more than half).
  samples[0].set_visible(0, 1, false);
  samples[1].set_visible(0, 1, false);
  m = t2a::predict::median_tracks(samples);
  ASSERT_TRUE(m.has_visibility());
  EXPECT_FALSE(m.visible(0, 1));
  EXPECT_TRUE(m.visible(0, 0));

  EXPECT_THROW(t2a::predict::median_tracks({}), t2a::InvalidArgument);
  samples.push_back(t2a::Tracks(2, 2, {64, 64}));
  EXPECT_THROW(t2a::predict::median_tracks(samples), t2a::ShapeError);
  samples.back() = t2a::Tracks(1, 2, {32, 64});
  EXPECT_THROW(t2a::predict::median_tracks(samples), t2a::ShapeError);
}

}  // namespace
