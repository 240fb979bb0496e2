// SpotArmKinematics: the closed-form inverse kinematics gives back the pose it was asked for, within the joint
// limits, nearest to the current angles; a pose out of reach is refused by name.
#include "spot_arm_kinematics.hpp"

#include <gtest/gtest.h>

#include <random>

namespace {

using t2a::spot::SpotArmJoints;
using K = t2a::spot::SpotArmKinematics;

SpotArmJoints random_joints(std::mt19937& rng, double margin = 0.05) {
  SpotArmJoints j;
  for (size_t i = 0; i < 6; ++i) {
    j[i] = std::uniform_real_distribution<double>(K::kLower[i] + margin, K::kUpper[i] - margin)(rng);
  }
  return j;
}

double pose_error(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  const double angle = Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle();
  return (a.translation() - b.translation()).norm() + angle;
}

// At zero angles the arm lies straight forward from the shoulder: the hand 0.3385 + 0.4033 + 0.19557 m ahead of it
// and 0.075 m above.
TEST(SpotArmKinematics, TheStraightArmPutsTheHandAheadOfTheShoulder) {
  const Eigen::Isometry3d hand = K::hand_in_body(SpotArmJoints{});
  EXPECT_NEAR(hand.translation().x(), 0.292 + 0.3385 + 0.4033 + 0.19557, 1e-12);
  EXPECT_NEAR(hand.translation().y(), 0.0, 1e-12);
  EXPECT_NEAR(hand.translation().z(), 0.188 + 0.075, 1e-12);
  EXPECT_TRUE(hand.linear().isIdentity(1e-12));
}

// A positive sh1 turns the arm about y, which tilts it down; el1 and wr1 turn about the forearm's and wrist's x.
TEST(SpotArmKinematics, JointAxesAreThoseOfTheChain) {
  SpotArmJoints j;
  j[1] = 0.3;
  EXPECT_LT(K::hand_in_body(j).translation().z(), 0.188);
  j = SpotArmJoints{};
  j[5] = 0.7;  // wr1 turns the hand about its own x: the hand's position stays
  EXPECT_NEAR((K::hand_in_body(j).translation() - K::hand_in_body(SpotArmJoints{}).translation()).norm(), 0.0, 1e-12);
  j = SpotArmJoints{};
  j[0] = 0.5;  // sh0 turns the whole arm about the shoulder's vertical
  EXPECT_NEAR(std::atan2(K::hand_in_body(j).translation().y(), K::hand_in_body(j).translation().x() - 0.292), 0.5,
              1e-9);
}

TEST(SpotArmKinematics, InverseOfForwardIsTheSameJointsFromANearbySeed) {
  std::mt19937 rng(1);
  int checked = 0;
  for (int k = 0; k < 2000; ++k) {
    const SpotArmJoints q = random_joints(rng);
    // A straight wrist has a family of solutions, and at full stretch (el0 at the forearm's own angle) the angles
    // move much for a little of the pose: both are singular.
    if (std::abs(std::sin(q[4])) < 0.05 || std::abs(q[2] - std::atan2(K::kForearmZ, K::kForearmX)) < 0.05) continue;
    SpotArmJoints seed = q;
    for (size_t i = 0; i < 6; ++i) seed[i] += 0.01;
    const K::Solution s = K::inverse(K::hand_in_body(q), seed);
    ASSERT_TRUE(s.joints) << s.why_not;
    for (size_t i = 0; i < 6; ++i) EXPECT_NEAR((*s.joints)[i], q[i], 1e-6) << K::kNames[i] << " of case " << k;
    ++checked;
  }
  EXPECT_GT(checked, 1500);
}

// Every answer is within the limits and puts the hand where it was asked, from any seed, for any reachable pose.
TEST(SpotArmKinematics, EverySolutionReachesThePoseWithinTheLimits) {
  std::mt19937 rng(2);
  for (int k = 0; k < 2000; ++k) {
    const Eigen::Isometry3d target = K::hand_in_body(random_joints(rng, 0.0));
    const K::Solution s = K::inverse(target, random_joints(rng, 0.0));
    ASSERT_TRUE(s.joints) << s.why_not;
    EXPECT_TRUE(K::within_limits(*s.joints, 1e-9));
    EXPECT_LT(pose_error(K::hand_in_body(*s.joints), target), 1e-8) << "case " << k;
  }
}

TEST(SpotArmKinematics, APoseOutOfReachIsRefusedWithItsDistance) {
  Eigen::Isometry3d far = Eigen::Isometry3d::Identity();
  far.translation() = Eigen::Vector3d(2.0, 0.0, 0.3);
  const K::Solution s = K::inverse(far, SpotArmJoints{});
  EXPECT_FALSE(s.joints);
  EXPECT_NE(s.why_not.find("from the shoulder"), std::string::npos) << s.why_not;
  Eigen::Isometry3d bad = far;
  bad.translation().x() = std::nan("");
  EXPECT_NE(K::inverse(bad, SpotArmJoints{}).why_not.find("not finite"), std::string::npos);
}

// Within reach but not within the limits: the hand 0.5 m ahead, pointing straight back at the shoulder, needs the
// wrist bent by more than wr0's 1.83 rad in every arm posture that puts the wrist centre there.
TEST(SpotArmKinematics, APoseBeyondTheJointLimitsIsRefusedNamingAJoint) {
  Eigen::Isometry3d back = Eigen::Isometry3d::Identity();
  back.linear() = Eigen::Matrix3d(Eigen::AngleAxisd(K::kPi, Eigen::Vector3d::UnitZ()));
  back.translation() = Eigen::Vector3d(0.6, 0.0, 0.1);
  const K::Solution s = K::inverse(back, SpotArmJoints{});
  ASSERT_FALSE(s.joints) << "solved: el0 " << (*s.joints)[2] << " wr0 " << (*s.joints)[4];
  EXPECT_NE(s.why_not.find("joint limits"), std::string::npos) << s.why_not;
  EXPECT_NE(s.why_not.find("arm0."), std::string::npos) << s.why_not;
}

// A margin narrows every joint's range: a pose 0.1 rad inside wr1's limit is reachable, and not with 0.2 rad to spare.
TEST(SpotArmKinematics, AMarginKeepsSolutionsThatFarInsideTheLimits) {
  SpotArmJoints q;
  q[1] = -0.9, q[2] = 1.8, q[4] = 0.8, q[5] = K::kUpper[5] - 0.1;
  const Eigen::Isometry3d pose = K::hand_in_body(q);
  EXPECT_TRUE(K::inverse(pose, q, 0.0).joints);
  const K::Solution s = K::inverse(pose, q, 0.2);
  if (s.joints) {  // another branch may have the room
    for (size_t i = 0; i < 6; ++i) {
      EXPECT_GE((*s.joints)[i], K::kLower[i] + 0.2 - 1e-9);
      EXPECT_LE((*s.joints)[i], K::kUpper[i] - 0.2 + 1e-9);
    }
  } else {
    EXPECT_NE(s.why_not.find("margin"), std::string::npos) << s.why_not;
  }
}

// Neighbouring poses give neighbouring angles (the seed picks the branch): a 1.4 cm step moves no joint by a turn
// (away from full stretch, where the elbow's angle changes fast).
TEST(SpotArmKinematics, SmallStepsGiveSmallJointSteps) {
  SpotArmJoints q;
  q[1] = -0.9, q[2] = 1.8, q[4] = 0.8;
  Eigen::Isometry3d pose = K::hand_in_body(q);
  for (int k = 0; k < 12; ++k) {
    pose.translation().x() += 0.01;
    pose.translation().y() += 0.01;
    const K::Solution s = K::inverse(pose, q);
    ASSERT_TRUE(s.joints) << s.why_not;
    for (size_t i = 0; i < 6; ++i) EXPECT_LT(std::abs((*s.joints)[i] - q[i]), 0.1) << K::kNames[i];
    q = *s.joints;
  }
}

}  // namespace
