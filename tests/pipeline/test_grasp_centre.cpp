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
