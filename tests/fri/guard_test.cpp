#include "selftouch/fri/guard.hpp"

#include <gtest/gtest.h>

#include <limits>

namespace selftouch::fri {
namespace {

const robot::JointVector kQ = (robot::JointVector() << 0.1, 0.5, -0.2, -1.0, 0.3, 0.7, 0.0).finished();

JointCommand commandAt(const robot::JointVector& q) {
  JointCommand c;
  c.q_rad = q;
  return c;
}

TEST(CommandGuard, AcceptsASmallStep) {
  const CommandGuard g(robot::ArmModel::lwr4(), GuardConfig{});
  robot::JointVector q = kQ;
  q(3) += 0.001;  // 1 mrad in 1 ms = 1 rad/s < 2.23 rad/s
  EXPECT_TRUE(g.check(commandAt(q), kQ, 0.001).ok());
}

TEST(CommandGuard, RejectsNonFiniteEverywhere) {
  const CommandGuard g(robot::ArmModel::lwr4(), GuardConfig{});
  const double nan = std::numeric_limits<double>::quiet_NaN();
  JointCommand c = commandAt(kQ);
  c.q_rad(2) = nan;
  GuardVerdict v = g.check(c, kQ, 0.001);
  EXPECT_EQ(v.error, GuardError::kNonFinite);
  EXPECT_EQ(v.joint, 2);
  c = commandAt(kQ);
  c.add_torque_Nm(6) = std::numeric_limits<double>::infinity();
  EXPECT_EQ(g.check(c, kQ, 0.001).error, GuardError::kNonFinite);
  c = commandAt(kQ);
  c.stiffness_Nm_per_rad(0) = nan;
  EXPECT_EQ(g.check(c, kQ, 0.001).error, GuardError::kNonFinite);
  c = commandAt(kQ);
  c.damping_ratio(5) = -nan;
  EXPECT_EQ(g.check(c, kQ, 0.001).error, GuardError::kNonFinite);
}

TEST(CommandGuard, RejectsJointLimitsWithMargin) {
  const robot::ArmModel model = robot::ArmModel::lwr4();
  GuardConfig cfg;
  cfg.max_step_rad = 10.0;  // isolate the limit check
  cfg.velocity_scale = 1.0;
  const CommandGuard g(model, cfg);
  robot::JointVector q = kQ;
  q(1) = model.qMax()(1) - 0.5 * cfg.limit_margin_rad;  // inside the range, but inside the margin
  robot::JointVector prev = q;
  const GuardVerdict v = g.check(commandAt(q), prev, 0.001);
  EXPECT_EQ(v.error, GuardError::kJointLimit);
  EXPECT_EQ(v.joint, 1);
  EXPECT_NEAR(v.limit, model.qMax()(1) - cfg.limit_margin_rad, 1e-15);
  q(1) = model.qMin()(1) - 0.1;
  prev = q;
  EXPECT_EQ(g.check(commandAt(q), prev, 0.001).error, GuardError::kJointLimit);
}

TEST(CommandGuard, RejectsVelocityAndStepViolations) {
  const robot::ArmModel model = robot::ArmModel::lwr4();
  const CommandGuard g(model, GuardConfig{});
  robot::JointVector q = kQ;
  q(0) += 0.003;  // 3 rad/s at 1 ms > 1.92 rad/s, but a small step
  GuardVerdict v = g.check(commandAt(q), kQ, 0.001);
  EXPECT_EQ(v.error, GuardError::kVelocityLimit);
  EXPECT_EQ(v.joint, 0);
  EXPECT_NEAR(v.value, 3.0, 1e-9);
  // The same step at 10 ms is only 0.3 rad/s: accepted.
  EXPECT_TRUE(g.check(commandAt(q), kQ, 0.01).ok());
  // A 0.03 rad jump is a step violation whatever the period.
  q = kQ;
  q(4) -= 0.03;
  v = g.check(commandAt(q), kQ, 0.01);
  EXPECT_EQ(v.error, GuardError::kStepLimit);
  EXPECT_EQ(v.joint, 4);
}

TEST(CommandGuard, RejectsTorqueAndImpedanceOutOfRange) {
  const CommandGuard g(robot::ArmModel::lwr4(), GuardConfig{});
  JointCommand c = commandAt(kQ);
  c.add_torque_Nm(3) = 6.0;
  EXPECT_EQ(g.check(c, kQ, 0.001).error, GuardError::kTorqueLimit);
  c = commandAt(kQ);
  c.stiffness_Nm_per_rad(2) = 6000.0;
  EXPECT_EQ(g.check(c, kQ, 0.001).error, GuardError::kImpedanceRange);
  c = commandAt(kQ);
  c.damping_ratio(2) = 1.5;
  EXPECT_EQ(g.check(c, kQ, 0.001).error, GuardError::kImpedanceRange);
}

TEST(CommandGuard, ConfigKeys) {
  const auto cfg =
      host::Config::parse("[fri]\nguard_max_step_deg = 0.5\nguard_velocity_scale = 0.2\n", "<g>");
  cfg.requireKnown(guardConfigKeys("fri"));
  const GuardConfig g = loadGuardConfig(cfg, "fri");
  EXPECT_NEAR(g.max_step_rad, 0.5 * M_PI / 180, 1e-15);
  EXPECT_DOUBLE_EQ(g.velocity_scale, 0.2);
}

}  // namespace
}  // namespace selftouch::fri
