#include "synthetic_scene.hpp"

#include <track2act/geometry/rigid_transforms.hpp>

#include <gtest/gtest.h>

using t2a::geometry::rigid_transforms_from_tracks;
using t2a::geometry::RigidTransformStatus;
using t2a::test::Motion;

namespace {

void expect_recovers(Motion motion, unsigned seed) {
  t2a::test::SceneOptions options;
  options.motion = motion;
  options.seed = seed;
  const auto scene = t2a::test::make_scene(options);
  const auto result = rigid_transforms_from_tracks(scene.tracks, scene.depth, scene.camera);
  ASSERT_TRUE(result.ok()) << to_string(result.status) << ": " << result.message;
  ASSERT_EQ(result.steps.size(), 8u);
  EXPECT_TRUE(result.steps[0].T.matrix().isIdentity());
  for (int t = 0; t < 8; ++t) {
    EXPECT_LT(t2a::test::rotation_error_deg(result.steps[t].T, scene.truth[t]), 1.0) << "step " << t;
    EXPECT_LT(t2a::test::translation_error(result.steps[t].T, scene.truth[t]), 0.01) << "step " << t;
  }
  // The object group is the object (no background, no hand, no outlier tracks), the hand a group of its own.
  for (int p : result.object_points) {
    EXPECT_NE(std::find(scene.object.begin(), scene.object.end(), p), scene.object.end()) << "track " << p;
  }
  // Most of the object's tracks that move (near a door's hinge they barely do) end up in the group.
  const Eigen::VectorXf moved = t2a::max_displacement(scene.tracks);
  size_t moving_object = 0;
  for (int p : scene.object) moving_object += moved[p] > 0.02f * std::hypot(256.0f, 256.0f);
  EXPECT_GE(result.object_points.size(), moving_object * 9 / 10);
  for (int p : scene.background)
    EXPECT_EQ(std::find(result.moving.begin(), result.moving.end(), p), result.moving.end());
  ASSERT_GE(result.other_groups.size(), 1u);
  int hand_in_group = 0;
  for (int p : result.other_groups[0])
    hand_in_group += std::find(scene.hand.begin(), scene.hand.end(), p) != scene.hand.end();
  EXPECT_GE(hand_in_group, static_cast<int>(scene.hand.size()) * 8 / 10);
  EXPECT_EQ(result.object_points_3d.size(), result.object_points.size());
}

}  // namespace

TEST(RigidTransforms, RecoversADrawerPull) { expect_recovers(Motion::kDrawerPull, 1); }
TEST(RigidTransforms, RecoversADoorSwing) { expect_recovers(Motion::kDoorSwing, 2); }
TEST(RigidTransforms, RecoversALiftAndPour) { expect_recovers(Motion::kLiftAndPour, 3); }

TEST(RigidTransforms, ZeroMotionGoalIsAStatus) {
  auto scene = t2a::test::make_scene({});
  for (int p = 0; p < scene.tracks.num_points(); ++p)
    for (int t = 1; t < 8; ++t) scene.tracks.set_point(p, t, scene.tracks.point(p, 0));
  const auto r = rigid_transforms_from_tracks(scene.tracks, scene.depth, scene.camera);
  EXPECT_EQ(r.status, RigidTransformStatus::kNoMotion);
  for (const auto& s : r.steps) EXPECT_TRUE(s.T.matrix().allFinite());
}

TEST(RigidTransforms, FewerThanFourMovingPointsIsAStatus) {
  auto scene = t2a::test::make_scene({});
  for (int p = 3; p < scene.tracks.num_points(); ++p)
    for (int t = 1; t < 8; ++t) scene.tracks.set_point(p, t, scene.tracks.point(p, 0));
  for (int p = 0; p < 3; ++p) scene.tracks.set_point(p, 7, scene.tracks.point(p, 0) + Eigen::Vector2f(30, 0));
  EXPECT_EQ(rigid_transforms_from_tracks(scene.tracks, scene.depth, scene.camera).status,
            RigidTransformStatus::kTooFewMovingPoints);
}

TEST(RigidTransforms, MissingDepthIsAStatus) {
  auto scene = t2a::test::make_scene({});
  std::fill(scene.depth.pixels.begin(), scene.depth.pixels.end(), 0.0f);
  const auto r = rigid_transforms_from_tracks(scene.tracks, scene.depth, scene.camera);
  EXPECT_EQ(r.status, RigidTransformStatus::kNoDepth) << r.message;
  EXPECT_EQ(r.depth_status[static_cast<size_t>(r.moving[0])], t2a::geometry::DepthStatus::kHole);
}

TEST(RigidTransforms, NaNTracksAndMismatchedImagesAreInvalidInput) {
  auto scene = t2a::test::make_scene({});
  auto nan_tracks = scene.tracks;
  nan_tracks.x(5, 3) = NAN;
  EXPECT_EQ(rigid_transforms_from_tracks(nan_tracks, scene.depth, scene.camera).status,
            RigidTransformStatus::kInvalidInput);
  const auto other_size = t2a::rescaled(scene.tracks, {512, 512});
  const auto r = rigid_transforms_from_tracks(other_size, scene.depth, scene.camera);
  EXPECT_EQ(r.status, RigidTransformStatus::kInvalidInput);
  EXPECT_NE(r.message.find("rescale"), std::string::npos);
}

TEST(RigidTransforms, TracksLeavingTheImageDoNotBreakIt) {
  auto scene = t2a::test::make_scene({});
  // A few outlier tracks wander far outside the image; query points outside the image are dropped.
  for (int t = 1; t < 8; ++t) scene.tracks.set_point(scene.outliers[0], t, Eigen::Vector2f(-500, 900));
  scene.tracks.set_point(scene.background[0], 0, Eigen::Vector2f(-20, -20));
  scene.tracks.set_point(scene.background[0], 7, Eigen::Vector2f(100, 100));
  const auto r = rigid_transforms_from_tracks(scene.tracks, scene.depth, scene.camera);
  EXPECT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(r.depth_status[static_cast<size_t>(scene.background[0])], t2a::geometry::DepthStatus::kOutside);
  EXPECT_LT(t2a::test::translation_error(r.steps[7].T, scene.truth[7]), 0.01);
}
