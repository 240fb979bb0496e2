#include "pose_flag.hpp"

#include <gtest/gtest.h>

#include <string>

namespace {

using t2a::spot::parse_pose_flag;
using t2a::spot::pose_flag_text;

TEST(PoseFlag, ReadsBackWhatItWrites) {
  t2a::Pose p = t2a::Pose::Identity();
  p.linear() = Eigen::AngleAxisd(2.5, Eigen::Vector3d(0.3, -0.8, 0.5).normalized()).toRotationMatrix();
  p.translation() = Eigen::Vector3d(0.366301, -0.411014, 0.317719);
  const t2a::Pose back = parse_pose_flag("--capture-pose", pose_flag_text(p));
  EXPECT_TRUE(back.translation().isApprox(p.translation(), 1e-6));
  EXPECT_LT(Eigen::AngleAxisd(back.linear().transpose() * p.linear()).angle(), 1e-6);
  EXPECT_TRUE(parse_pose_flag("--corrector-base", "0.2,0,-0.15,1,0,0,0")
                  .isApprox(t2a::Pose(Eigen::Translation3d(0.2, 0.0, -0.15)), 1e-12));
}

TEST(PoseFlag, BadValuesNameTheFlagAndTheFault) {
  auto message = [](const std::string& text) {
    try {
      parse_pose_flag("--capture-pose", text);
    } catch (const t2a::InvalidArgument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  for (const char* bad : {"", "1,2,3", "1,2,3,1,0,0", "a,0,0,1,0,0,0", "0,0,0;1,0,0,0", "nan,0,0,1,0,0,0"}) {
    EXPECT_NE(message(bad).find("--capture-pose '"), std::string::npos) << bad << ": " << message(bad);
  }
  EXPECT_NE(message("0,0,0,1,0,0,0,5").find("seven numbers"), std::string::npos);
  EXPECT_NE(message("0,0,0,2,0,0,0").find("norm is 2"), std::string::npos) << message("0,0,0,2,0,0,0");
}

}  // namespace
