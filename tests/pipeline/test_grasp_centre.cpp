// plan_from_tracks' grasp centre with planar motion: a track model that moves the table beside an object along with
// it puts table points into the object's rigid group (a translation moves both alike); the centre leaves out the
// group's points on the support plane, which it fits to the depth of the points that stay still.
#include "tabletop_scene.hpp"

#include <track2act/policy/plan_from_tracks.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

namespace grasp_centre_test {  // named: the tests build as one unity translation unit

using t2a_test::TabletopScene;

// The box moves 4 cm along +x; `drag_table`: the table in front of it moves along (the model's error).
TabletopScene pushed_box(bool drag_table) {
  TabletopScene scene;
  scene.box_motion.translation() = Eigen::Vector3d(0.04, 0.0, 0.0);
  scene.drag_table = drag_table;
  return scene;
}

Eigen::Vector3d grasp_centre(const TabletopScene& scene, double support_margin) {
  t2a::policy::TrackPlannerOptions o;
  o.motion = t2a::policy::MotionModel::kPlanar;
  o.support_margin = support_margin;
  const auto plan = t2a::policy::plan_from_tracks(scene.tracks(), scene.depth(), scene.camera, scene.camera_to_base,
                                                  TabletopScene::e0(), 1.0, o);
  EXPECT_TRUE(plan.ok) << plan.message;
  return scene.camera_to_base * plan.object_centre_in_camera;
}

}  // namespace grasp_centre_test

using grasp_centre_test::grasp_centre;
using grasp_centre_test::pushed_box;

TEST(GraspCentre, TablePointsDraggedWithTheObjectDoNotPullTheGraspOffIt) {
  const auto scene = pushed_box(true);
  const Eigen::Vector3d whole_group = grasp_centre(scene, 0.0);
  EXPECT_GT(whole_group.x(), 0.515);  // the dragged band pulls the centroid towards +x and down to the table
  EXPECT_LT(whole_group.z(), 0.045);
  const Eigen::Vector3d off_support = grasp_centre(scene, 0.01);
  EXPECT_NEAR(off_support.x(), 0.5, 0.004);
  EXPECT_NEAR(off_support.y(), 0.0, 0.004);
  EXPECT_NEAR(off_support.z(), scene.box_top, 0.003);
}

TEST(GraspCentre, ExactTracksKeepTheirCentre) {
  const auto scene = pushed_box(false);
  const Eigen::Vector3d a = grasp_centre(scene, 0.0), b = grasp_centre(scene, 0.01);
  EXPECT_LT((a - b).norm(), 1e-9);  // the box's top stands 6 cm off the table: nothing is left out
  EXPECT_NEAR(a.x(), 0.5, 0.004);
}

TEST(GraspCentre, ANegativeOrNanSupportMarginIsRefusedByName) {
  const auto scene = pushed_box(true);
  for (double bad : {-0.01, std::nan(""), std::numeric_limits<double>::infinity()}) {
    try {
      grasp_centre(scene, bad);
      ADD_FAILURE() << "support_margin " << bad << " was accepted";
    } catch (const t2a::InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find("support_margin"), std::string::npos) << e.what();
    }
  }
}

// One view of an upright cylinder sees its top and the half of its side that faces the camera: the centroid of those
// points lies off the axis, toward the camera, and the footprint's centre does not.
TEST(GraspCentre, TheFootprintsCentreFindsTheAxisOfAHalfSeenCylinder) {
  const double r = 0.03, height = 0.10;
  const Eigen::Vector3d axis(0.5, 0.1, 0.0);
  std::vector<Eigen::Vector3d> seen_in_base;
  for (int i = -12; i <= 12; ++i) {  // the top disc, on a grid as an image's queries fall on it
    for (int j = -12; j <= 12; ++j) {
      const Eigen::Vector3d top(r * i / 12.0, r * j / 12.0, height);
      if (top.head<2>().norm() <= r) seen_in_base.push_back(axis + top);
    }
  }
  for (int i = 0; i <= 12; ++i) {
    for (int j = 0; j <= 12; ++j) {  // the side facing a camera on the -x side
      const double phi = M_PI / 2 + M_PI * j / 12.0, z = height * i / 12.0;
      seen_in_base.push_back(axis + Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), z));
    }
  }
  t2a::Pose camera_to_base = t2a::Pose::Identity();
  camera_to_base.linear() = Eigen::AngleAxisd(2.2, Eigen::Vector3d(0.3, 1.0, 0.2).normalized()).toRotationMatrix();
  camera_to_base.translation() = Eigen::Vector3d(-0.2, 0.05, 0.6);
  std::vector<Eigen::Vector3d> seen_in_camera;
  for (const auto& X : seen_in_base) seen_in_camera.push_back(camera_to_base.inverse() * X);
  using t2a::policy::GraspCentre;
  const Eigen::Vector3d centroid =
      camera_to_base * t2a::policy::grasp_centre(seen_in_camera, camera_to_base, GraspCentre::kCentroid);
  const Eigen::Vector3d footprint =
      camera_to_base * t2a::policy::grasp_centre(seen_in_camera, camera_to_base, GraspCentre::kFootprint);
  EXPECT_LT(centroid.x(), axis.x() - 0.004);     // pulled toward the camera by the side's points
  EXPECT_NEAR(footprint.x(), axis.x(), 0.0035);  // the percentiles stop short of the sparse far rim
  EXPECT_LT(std::abs(footprint.x() - axis.x()), 0.7 * std::abs(centroid.x() - axis.x()));
  EXPECT_NEAR(footprint.y(), axis.y(), 0.001);
  EXPECT_NEAR(footprint.z(), centroid.z(), 1e-12);  // the height is the centroid's
  EXPECT_EQ(t2a::policy::grasp_centre_from_string("footprint"), GraspCentre::kFootprint);
  EXPECT_EQ(t2a::policy::grasp_centre_from_string(t2a::policy::to_string(GraspCentre::kCentroid)),
            GraspCentre::kCentroid);
  EXPECT_THROW(t2a::policy::grasp_centre_from_string("middle"), t2a::InvalidArgument);
}

// The depth image's pixels between a few tracked points on the box's top fill in its whole top and nothing of the
// table around it, so its footprint's centre is the box's centre although the tracked points sit off it.
TEST(GraspCentre, TheObjectsSurfaceComesFromTheDepthBetweenItsTrackedPoints) {
  const auto scene = pushed_box(false);
  const auto depth = scene.depth();
  const t2a::Pose base_to_camera = scene.camera_to_base.inverse();
  std::vector<Eigen::Vector3d> seeds;  // a 4 x 4 grid 1.5 cm apart, shifted toward -x and -y by 5 mm
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      seeds.push_back(base_to_camera * Eigen::Vector3d(0.5 - 0.0275 + 0.015 * i, -0.0275 + 0.015 * j, scene.box_top));
  t2a::geometry::SupportPlane table;
  table.found = true;  // z = 0 in the base frame
  const auto surface = t2a::policy::object_surface_points(depth, scene.camera, scene.camera_to_base, seeds, table, 0.01,
                                                          t2a::geometry::DepthOptions{});
  ASSERT_GT(surface.size(), 10 * seeds.size());
  for (const auto& X : surface) {
    const Eigen::Vector3d B = scene.camera_to_base * X;
    ASSERT_TRUE(scene.on_box(B)) << B.transpose();
    ASSERT_NEAR(B.z(), scene.box_top, 1e-3);
  }
  const Eigen::Vector3d from_seeds = scene.camera_to_base * t2a::geometry::centroid(seeds);
  const Eigen::Vector3d footprint =
      scene.camera_to_base *
      t2a::policy::grasp_centre(surface, scene.camera_to_base, t2a::policy::GraspCentre::kFootprint);
  EXPECT_NEAR(from_seeds.x(), 0.495, 1e-9);  // the seeds sit 5 mm off
  EXPECT_NEAR(footprint.x(), 0.5, 0.0015);
  EXPECT_NEAR(footprint.y(), 0.0, 0.0015);
  // Without a support plane nor enough spacing to reach, the seeds themselves come back.
  EXPECT_EQ(t2a::policy::object_surface_points(depth, scene.camera, scene.camera_to_base, {seeds[0]}, table, 0.01,
                                               t2a::geometry::DepthOptions{})
                .size(),
            1u);
}
