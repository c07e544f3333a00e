#include "selftouch/robot/arm_model.hpp"

#include <gtest/gtest.h>

#include <numbers>

#include "selftouch/robot/kinematics.hpp"

namespace selftouch::robot {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

TEST(ArmModel, Lwr4DefaultsFromTheFactSheet) {
  const ArmModel m = ArmModel::lwr4();
  EXPECT_DOUBLE_EQ(m.dh(0).d_m, 0.3105);
  EXPECT_DOUBLE_EQ(m.dh(2).d_m, 0.4);
  EXPECT_DOUBLE_EQ(m.dh(4).d_m, 0.39);
  EXPECT_DOUBLE_EQ(m.dh(6).d_m, 0.078);
  EXPECT_DOUBLE_EQ(m.cosAlpha(0), 0.0);  // snapped
  EXPECT_DOUBLE_EQ(m.sinAlpha(1), -1.0);
  EXPECT_NEAR(m.qMax()(1), 120 * kDeg, 1e-15);
  EXPECT_NEAR(m.qMin()(4), -170 * kDeg, 1e-15);
  EXPECT_NEAR(m.qdMax()(4), 204 * kDeg, 1e-15);
  EXPECT_DOUBLE_EQ(m.tauMax()(6), 38.0);
  EXPECT_TRUE(m.withinLimits(JointVector::Zero()));
  JointVector q = JointVector::Zero();
  q(3) = 121 * kDeg;
  EXPECT_FALSE(m.withinLimits(q));
  EXPECT_NEAR(m.clampToLimits(q)(3), 120 * kDeg, 1e-15);
}

TEST(ArmModel, LoadsOverridesFromConfig) {
  const auto cfg = host::Config::parse(
      "[palm.arm]\nname = palm\ntool_xyz_m = 0, 0, 0.05\ntool_rpy_deg = 0, 0, 90\n"
      "q_max_deg = 160, 110, 160, 110, 160, 110, 160\nq_min_deg = -160, -110, -160, -110, -160, -110, -160\n"
      "dh_d_m = 0.31, 0, 0.4, 0, 0.39, 0, 0.078\n",
      "<cfg>");
  cfg.requireKnown(armModelKeys("palm.arm"));
  const ArmModel m = loadArmModel(cfg, "palm.arm");
  EXPECT_EQ(m.name(), "palm");
  EXPECT_DOUBLE_EQ(m.dh(0).d_m, 0.31);
  EXPECT_NEAR(m.qMax()(0), 160 * kDeg, 1e-15);
  ArmData d;
  forwardKinematics(m, d, JointVector::Zero());
  EXPECT_NEAR(d.X_base_tool.translation().z(), 0.31 + 0.4 + 0.39 + 0.078 + 0.05, 1e-12);
  EXPECT_TRUE(d.X_base_tool.linear().col(0).isApprox(Eigen::Vector3d::UnitY(), 1e-12));
  // Defaults when the section is empty.
  const ArmModel def = loadArmModel(host::Config::parse("", "<empty>"), "x");
  EXPECT_DOUBLE_EQ(def.dh(0).d_m, 0.3105);
}

TEST(ArmModel, BadConfigNamesTheKey) {
  const auto wrong_size = host::Config::parse("[a]\nq_max_deg = 1, 2, 3\n", "f.ini");
  try {
    (void)loadArmModel(wrong_size, "a");
    FAIL();
  } catch (const host::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("a.q_max_deg"), std::string::npos) << e.what();
  }
  const auto inverted = host::Config::parse("[a]\nq_max_deg = -180, 0, 0, 0, 0, 0, 0\n", "f.ini");
  EXPECT_THROW((void)loadArmModel(inverted, "a"), host::ConfigError);
  ArmModelSpec s = lwr4Spec();
  s.qd_max_radps(2) = 0.0;
  EXPECT_THROW(ArmModel{s}, host::Error);
  s = lwr4Spec();
  s.X_flange_tool.linear()(0, 0) = 2.0;
  EXPECT_THROW(ArmModel{s}, host::Error);
}

}  // namespace
}  // namespace selftouch::robot
