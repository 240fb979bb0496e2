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

// A small object: few moving points in a small box of the image, a third of them a track model's strays (each 8 px
// off at the last step, in its own direction). Each image neighbourhood that seeds a group is then most of the points
// in a box smaller still, where PnP's chance test asks for more inliers than a neighbourhood has; only the retry
// seeded by all the moving points at once finds the object.
TEST(RigidTransforms, ASmallObjectWithStrayTracksIsSeededByAllItsPoints) {
  t2a::test::SceneOptions options;
  options.motion = Motion::kLiftAndPour;
  options.outlier_fraction = 0.0;
  options.with_hand = false;
  options.track_noise = 0.3;
  auto scene = t2a::test::make_scene(options);
  // The object is the points of a 28 x 42 px box of face A (0.6 m away); the rest of it keeps still.
  std::vector<int> small;
  for (int p : scene.object) {
    const Eigen::Vector2f s = scene.tracks.point(p, 0);
    if (s.x() >= 70 && s.x() < 98 && s.y() >= 100 && s.y() < 142) {
      small.push_back(p);
    } else {
      for (int t = 1; t < 8; ++t) scene.tracks.set_point(p, t, s);
    }
  }
  std::sort(small.begin(), small.end());
  ASSERT_GE(small.size(), 15u);
  std::vector<int> strays;
  for (size_t i = 1; i < small.size(); i += 3) strays.push_back(small[i]);
  for (size_t k = 0; k < strays.size(); ++k) {
    const Eigen::Vector2f off(8.0f * std::cos(2.4f * k), 8.0f * std::sin(2.4f * k));
    for (int t = 1; t < 8; ++t)
      scene.tracks.set_point(strays[k], t, scene.tracks.point(strays[k], t) + off * (t / 7.0f));
  }
  t2a::geometry::RigidTransformOptions neighbourhoods_only;
  neighbourhoods_only.whole_seed_retry = false;
  const auto without = rigid_transforms_from_tracks(scene.tracks, scene.depth, scene.camera, neighbourhoods_only);
  EXPECT_EQ(without.status, RigidTransformStatus::kNoRigidGroup) << without.message;

  const auto r = rigid_transforms_from_tracks(scene.tracks, scene.depth, scene.camera);
  ASSERT_TRUE(r.ok()) << to_string(r.status) << ": " << r.message;
  EXPECT_TRUE(r.whole_seed);
  EXPECT_NE(r.message.find("seeded by all the moving points"), std::string::npos) << r.message;
  for (int p : strays) EXPECT_EQ(std::find(r.object_points.begin(), r.object_points.end(), p), r.object_points.end());
  EXPECT_EQ(r.object_points.size(), small.size() - strays.size());
  // The lift is 12 cm and the pour 50 degrees; twelve points in a 28 x 42 px box pin them to about a centimetre.
  EXPECT_LT(t2a::test::translation_error(r.steps[7].T, scene.truth[7]), 0.02);
  EXPECT_LT(t2a::test::rotation_error_deg(r.steps[7].T, scene.truth[7]), 2.5);
}
