// Composition of residual actions with the open-loop plan on SE(3), plan tokens and the receding-horizon window.
#include <track2act/policy/residual.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

namespace {

using t2a::policy::ActionDelta;
using t2a::policy::PlanPhase;
using t2a::policy::PlanStep;

PlanStep some_step(double gripper = 0.4) {
  PlanStep s;
  s.ee_in_base.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  s.ee_in_base.translation() = Eigen::Vector3d(0.5, -0.1, 0.3);
  s.gripper_opening = gripper;
  s.phase = PlanPhase::kMove;
  return s;
}

TEST(Compose, ZeroResidualIsTheExactPlan) {
  const PlanStep a = some_step();
  const PlanStep b = t2a::policy::compose(a, ActionDelta{});
  EXPECT_EQ(b.ee_in_base.matrix(), a.ee_in_base.matrix());  // bit for bit: exp(0) is the identity
  EXPECT_EQ(b.gripper_opening, a.gripper_opening);
  EXPECT_EQ(b.phase, a.phase);
}

TEST(Compose, TranslationAddsRotationComposesOnTheLeft) {
  const PlanStep a = some_step();
  ActionDelta d;
  d.translation = Eigen::Vector3d(0.01, -0.02, 0.03);
  d.rotation = Eigen::Vector3d(0.0, 0.0, 0.2);
  const PlanStep b = t2a::policy::compose(a, d);
  EXPECT_TRUE(b.ee_in_base.translation().isApprox(a.ee_in_base.translation() + d.translation, 1e-15));
  const Eigen::Matrix3d expected =
      Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitZ()).toRotationMatrix() * a.ee_in_base.linear();
  EXPECT_TRUE(b.ee_in_base.linear().isApprox(expected, 1e-12));
  // Still a rotation.
  EXPECT_NEAR((b.ee_in_base.linear() * b.ee_in_base.linear().transpose() - Eigen::Matrix3d::Identity()).norm(), 0.0,
              1e-12);
}

TEST(Compose, GripperAddsAndClamps) {
  ActionDelta d;
  d.gripper = 0.3;
  EXPECT_DOUBLE_EQ(t2a::policy::compose(some_step(0.4), d).gripper_opening, 0.7);
  d.gripper = 0.9;
  EXPECT_EQ(t2a::policy::compose(some_step(0.4), d).gripper_opening, 1.0);
  d.gripper = -2.0;
  EXPECT_EQ(t2a::policy::compose(some_step(0.4), d).gripper_opening, 0.0);
}

TEST(Compose, NonFiniteResidualIsRefused) {
  ActionDelta d;
  d.rotation.y() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(t2a::policy::compose(some_step(), d), t2a::InvalidArgument);
  d = ActionDelta{};
  d.gripper = std::numeric_limits<double>::infinity();
  EXPECT_THROW(t2a::policy::compose(some_step(), d), t2a::InvalidArgument);
}

TEST(Compose, ResidualBetweenInvertsCompose) {
  const PlanStep a = some_step(0.2);
  PlanStep target = some_step(0.9);
  target.ee_in_base.linear() = Eigen::AngleAxisd(-1.1, Eigen::Vector3d(0, 1, 1).normalized()).toRotationMatrix();
  target.ee_in_base.translation() = Eigen::Vector3d(0.45, 0.05, 0.25);
  const ActionDelta d = t2a::policy::residual_between(a, target);
  const PlanStep back = t2a::policy::compose(a, d);
  EXPECT_TRUE(back.ee_in_base.matrix().isApprox(target.ee_in_base.matrix(), 1e-12));
  EXPECT_NEAR(back.gripper_opening, 0.9, 1e-15);
}

TEST(ResidualLimits, LimitTranslationShortensKeepingTheDirection) {
  ActionDelta d;
  d.translation = Eigen::Vector3d(0.0, 0.03, 0.04);  // 5 cm
  d.rotation = Eigen::Vector3d(0.1, 0.0, 0.0);
  d.gripper = 0.5;
  ActionDelta limited = d;
  EXPECT_TRUE(t2a::policy::limit_translation(limited, 0.01));
  EXPECT_NEAR(limited.translation.norm(), 0.01, 1e-15);
  EXPECT_NEAR(limited.translation.normalized().dot(d.translation.normalized()), 1.0, 1e-15);
  EXPECT_TRUE(limited.rotation == d.rotation);
  EXPECT_EQ(limited.gripper, d.gripper);

  ActionDelta same = d;
  EXPECT_FALSE(t2a::policy::limit_translation(same, 0.05));  // at the limit: unchanged
  EXPECT_TRUE(same.translation == d.translation);
  EXPECT_FALSE(t2a::policy::limit_translation(same, t2a::policy::ResidualLimits::kNone));
  EXPECT_TRUE(same.translation == d.translation);
  ActionDelta zero;
  EXPECT_FALSE(t2a::policy::limit_translation(zero, 1e-9));
  EXPECT_TRUE(zero.is_zero());
  for (const double bad : {0.0, -1.0, std::nan("")}) {
    EXPECT_THROW(t2a::policy::limit_translation(same, bad), t2a::InvalidArgument) << bad;
  }
}

TEST(ResidualLimits, EachPhaseHasItsOwnLimit) {
  const t2a::policy::ResidualLimits none;
  EXPECT_FALSE(none.any());
  EXPECT_NO_THROW(none.validate());
  const t2a::policy::ResidualLimits grasp_only{t2a::policy::ResidualLimits::kNone, 0.002,
                                               t2a::policy::ResidualLimits::kNone};
  EXPECT_TRUE(grasp_only.any());
  EXPECT_EQ(grasp_only.translation(PlanPhase::kGrasp), 0.002);
  EXPECT_TRUE(std::isinf(grasp_only.translation(PlanPhase::kPreGrasp)));
  EXPECT_TRUE(std::isinf(grasp_only.translation(PlanPhase::kMove)));
  t2a::policy::ResidualLimits bad = grasp_only;
  bad.move = std::nan("");
  try {
    bad.validate();
    ADD_FAILURE() << "a NaN limit was accepted";
  } catch (const t2a::InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("move"), std::string::npos) << e.what();
  }
}

TEST(ResidualLimits, ParsedFromCentimetresByPhase) {
  using t2a::policy::parse_residual_limits_cm;
  const auto main_job = parse_residual_limits_cm("0.2,0.2,0.5");
  EXPECT_DOUBLE_EQ(main_job.pre_grasp, 0.002);
  EXPECT_DOUBLE_EQ(main_job.grasp, 0.002);
  EXPECT_DOUBLE_EQ(main_job.move, 0.005);
  const auto every = parse_residual_limits_cm("1.5");
  EXPECT_DOUBLE_EQ(every.pre_grasp, 0.015);
  EXPECT_DOUBLE_EQ(every.move, 0.015);
  const auto open_move = parse_residual_limits_cm("0.5,none,100");
  EXPECT_TRUE(std::isinf(open_move.grasp));
  EXPECT_DOUBLE_EQ(open_move.move, 1.0);
  EXPECT_FALSE(parse_residual_limits_cm("none").any());
  for (const char* bad : {"", "0", "-1", "100.5", "nan", "1,2", "1,2,3,4", "1,,2", "1cm", "1,2,"}) {
    try {
      parse_residual_limits_cm(bad);
      ADD_FAILURE() << "'" << bad << "' was accepted";
    } catch (const t2a::InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find(std::string("'") + bad + "'"), std::string::npos) << e.what();
    }
  }
}

TEST(Actions, AbsoluteActionRoundTrip) {
  const PlanStep a = some_step(0.25);
  const PlanStep back = t2a::policy::absolute_action(t2a::policy::action_of(a), PlanPhase::kGrasp);
  EXPECT_TRUE(back.ee_in_base.matrix().isApprox(a.ee_in_base.matrix(), 1e-12));
  EXPECT_DOUBLE_EQ(back.gripper_opening, 0.25);
  EXPECT_EQ(back.phase, PlanPhase::kGrasp);
}

TEST(PlanToken, TranslationSixDRotationGripper) {
  const PlanStep a = some_step(0.4);
  const auto tok = t2a::policy::plan_token(a);
  const Eigen::Matrix3d R = a.ee_in_base.linear();
  EXPECT_FLOAT_EQ(tok[0], 0.5f);
  EXPECT_FLOAT_EQ(tok[1], -0.1f);
  EXPECT_FLOAT_EQ(tok[2], 0.3f);
  EXPECT_FLOAT_EQ(tok[3], static_cast<float>(R(0, 0)));
  EXPECT_FLOAT_EQ(tok[4], static_cast<float>(R(1, 0)));
  EXPECT_FLOAT_EQ(tok[5], static_cast<float>(R(2, 0)));
  EXPECT_FLOAT_EQ(tok[6], static_cast<float>(R(0, 1)));
  EXPECT_FLOAT_EQ(tok[7], static_cast<float>(R(1, 1)));
  EXPECT_FLOAT_EQ(tok[8], static_cast<float>(R(2, 1)));
  EXPECT_FLOAT_EQ(tok[9], 0.4f);
  Eigen::Matrix<double, 6, 1> r6;
  for (int i = 0; i < 6; ++i) r6[i] = tok[3 + i];
  EXPECT_TRUE(t2a::policy::rotation_from_6d(r6).isApprox(R, 1e-6));
}

TEST(PlanToken, SixDOfDegenerateColumnsIsAnError) {
  Eigen::Matrix<double, 6, 1> r6;
  r6 << 1, 0, 0, 2, 0, 0;
  EXPECT_THROW(t2a::policy::rotation_from_6d(r6), t2a::InvalidArgument);
  r6.setZero();
  EXPECT_THROW(t2a::policy::rotation_from_6d(r6), t2a::InvalidArgument);
}

TEST(PlanWindow, PadsWithTheLastStep) {
  std::vector<PlanStep> plan;
  for (int i = 0; i < 5; ++i) plan.push_back(some_step(0.1 * i));
  const auto w = t2a::policy::plan_window(plan, 3, 4);
  ASSERT_EQ(w.size(), 4u);
  EXPECT_DOUBLE_EQ(w[0].gripper_opening, 0.3);
  EXPECT_DOUBLE_EQ(w[1].gripper_opening, 0.4);
  EXPECT_DOUBLE_EQ(w[2].gripper_opening, 0.4);
  EXPECT_DOUBLE_EQ(w[3].gripper_opening, 0.4);
  EXPECT_THROW(t2a::policy::plan_window({}, 0, 4), t2a::InvalidArgument);
  EXPECT_THROW(t2a::policy::plan_window(plan, -1, 4), t2a::InvalidArgument);
  EXPECT_THROW(t2a::policy::plan_window(plan, 0, 0), t2a::InvalidArgument);
}

TEST(ControlMode, NamesRoundTrip) {
  using t2a::policy::ControlMode;
  for (auto m : {ControlMode::kOpenLoop, ControlMode::kResidual, ControlMode::kActions}) {
    EXPECT_EQ(t2a::policy::control_mode_from_string(t2a::policy::to_string(m)), m);
  }
  EXPECT_THROW(t2a::policy::control_mode_from_string("closed"), t2a::InvalidArgument);
}

}  // namespace
