#include "selftouch/robot/ik.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "selftouch/robot/spatial.hpp"
#include "test_util.hpp"

namespace selftouch::robot {
namespace {

const JointVector kTypical = (JointVector() << 0.2, 0.6, -0.3, -1.2, 0.4, 0.8, -0.5).finished();

void expectWithinBounds(const IkResult& r) {
  for (int i = 0; i < kNumJoints; ++i) {
    EXPECT_LE(r.qd_radps(i), r.qd_upper_radps(i) + 1e-12) << i;
    EXPECT_GE(r.qd_radps(i), r.qd_lower_radps(i) - 1e-12) << i;
  }
}

TEST(Ik, SmallTwistIsTrackedExactlyAwayFromSingularities) {
  const ArmModel model = ArmModel::lwr4();
  ArmData data;
  computeKinematics(model, data, kTypical);
  const Twist V = (Twist() << 0.01, -0.02, 0.005, 0.02, 0.0, -0.03).finished();
  const IkResult r = resolvedRate(model, IkParams{}, data.J_base_tool, kTypical, V, 0.001);
  EXPECT_GT(r.manipulability, IkParams{}.manipulability_threshold);
  EXPECT_EQ(r.saturated_mask, 0);
  EXPECT_FALSE(r.clipped);
  // Only λ_min² = 1e-8 of damping remains: relative residual ~ λ²/σ².
  EXPECT_LT(r.task_residual, 1e-6 * V.norm());
  EXPECT_LT((data.J_base_tool * r.qd_radps - V).norm(), 1e-8);
}

TEST(Ik, VelocityClampHoldsForHugeTwists) {
  const ArmModel model = ArmModel::lwr4();
  ArmData data;
  computeKinematics(model, data, kTypical);
  IkParams params;
  params.velocity_scale = 0.5;
  const Twist V = (Twist() << 5.0, -3.0, 2.0, 4.0, 1.0, -6.0).finished();
  const IkResult r = resolvedRate(model, params, data.J_base_tool, kTypical, V, 0.001);
  expectWithinBounds(r);
  for (int i = 0; i < kNumJoints; ++i) EXPECT_LE(std::abs(r.qd_radps(i)), 0.5 * model.qdMax()(i) + 1e-12);
  EXPECT_NE(r.saturated_mask, 0);
  // Still moves in the commanded direction (positive power towards the task).
  EXPECT_GT((data.J_base_tool * r.qd_radps).dot(V), 0.0);
}

TEST(Ik, SaturationInNullSpaceKeepsTheTaskWhenRedundancyAllows) {
  const ArmModel model = ArmModel::lwr4();
  ArmData data;
  computeKinematics(model, data, kTypical);
  // Find a twist whose plain DLS solution drives one joint over a tight bound, then check the
  // redundant arm still realises the twist with that joint frozen.
  IkParams loose;
  const Twist V = (Twist() << 0.0, 0.0, 0.0, 0.0, 0.0, 0.5).finished();
  const IkResult free = resolvedRate(model, loose, data.J_base_tool, kTypical, V, 0.001);
  ASSERT_EQ(free.saturated_mask, 0);
  Eigen::Index big = 0;
  free.qd_radps.cwiseAbs().maxCoeff(&big);
  const double limit = 0.6 * std::abs(free.qd_radps(big));
  ArmModelSpec spec = lwr4Spec();
  spec.qd_max_radps(big) = limit;
  const ArmModel tight(spec);
  const IkResult r = resolvedRate(tight, loose, data.J_base_tool, kTypical, V, 0.001);
  expectWithinBounds(r);
  EXPECT_NE(r.saturated_mask & (1U << big), 0U);
  EXPECT_NEAR(std::abs(r.qd_radps(big)), limit, 1e-12);
  EXPECT_FALSE(r.clipped);
  EXPECT_LT(r.task_residual, 1e-6);
}

TEST(Ik, NeverCrossesJointLimitsWhilePushingIntoThem) {
  const ArmModel model = ArmModel::lwr4();
  ArmData data;
  JointVector q = kTypical;
  q(3) = model.qMax()(3) - 0.3;  // A3 close to its upper limit
  IkParams params;
  const double dt = 0.002;
  double closest = 1e9;
  for (int k = 0; k < 1500; ++k) {
    computeKinematics(model, data, q);
    // Push the tool towards the base: folds the elbow (A3) further.
    const Twist V =
        (Twist() << -0.2 * data.X_base_tool.translation().normalized(), Eigen::Vector3d::Zero()).finished();
    const IkResult r = resolvedRate(model, params, data.J_base_tool, q, V, dt);
    expectWithinBounds(r);
    q += r.qd_radps * dt;
    ASSERT_TRUE(model.withinLimits(q)) << "step " << k << " q = " << q.transpose();
    closest = std::min(closest, (model.qMax() - q).minCoeff());
  }
  EXPECT_GE(closest, 0.0);
  EXPECT_LT(closest, 0.02);  // it really was pushed into the limit zone
}

TEST(Ik, KeepoutHoldsTheJointsInsideTheInnerLimit) {
  const ArmModel model = ArmModel::lwr4();
  ArmData data;
  JointVector q = kTypical;
  q(3) = model.qMax()(3) - 0.3;
  IkParams params;
  params.limit_keepout_rad = 0.05;
  const double dt = 0.002;
  double closest = 1e9;
  for (int k = 0; k < 1500; ++k) {
    computeKinematics(model, data, q);
    const Twist V =
        (Twist() << -0.2 * data.X_base_tool.translation().normalized(), Eigen::Vector3d::Zero()).finished();
    const IkResult r = resolvedRate(model, params, data.J_base_tool, q, V, dt);
    expectWithinBounds(r);
    q += r.qd_radps * dt;
    closest = std::min(closest, (model.qMax() - q).minCoeff());
  }
  EXPECT_GE(closest, 0.05 - 1e-12);  // never inside the keep-out band
  EXPECT_LT(closest, 0.07);          // but pushed up to it

  // Already inside the band: no motion towards the limit, none forced away from it either.
  q = kTypical;
  q(0) = model.qMax()(0) - 0.02;
  computeKinematics(model, data, q);
  const IkResult r = resolvedRate(model, params, data.J_base_tool, q, Twist::Zero(), dt);
  EXPECT_EQ(r.qd_upper_radps(0), 0.0);
  EXPECT_LT(r.qd_lower_radps(0), 0.0);
}

TEST(Ik, StartsOutsideALimitAndMovesBack) {
  const ArmModel model = ArmModel::lwr4();
  ArmData data;
  JointVector q = kTypical;
  q(0) = model.qMax()(0) + 0.05;
  computeKinematics(model, data, q);
  const IkResult r = resolvedRate(model, IkParams{}, data.J_base_tool, q, Twist::Zero(), 0.001);
  expectWithinBounds(r);
  EXPECT_LT(r.qd_upper_radps(0), 0.0);
  EXPECT_LT(r.qd_radps(0), 0.0);
}

TEST(Ik, SingularCandleStaysBoundedAndDamped) {
  const ArmModel model = ArmModel::lwr4();
  ArmData data;
  computeKinematics(model, data, JointVector::Zero());
  const Twist V = (Twist() << 0.0, 0.0, 0.1, 0.0, 0.0, 0.0).finished();  // straight up: impossible
  const IkResult r = resolvedRate(model, IkParams{}, data.J_base_tool, JointVector::Zero(), V, 0.001);
  EXPECT_LT(r.manipulability, 1e-9);
  EXPECT_NEAR(r.damping, IkParams{}.damping_max, 1e-6);
  EXPECT_TRUE(r.qd_radps.allFinite());
  expectWithinBounds(r);
  EXPECT_LT(r.qd_radps.norm(), 1.0);
}

TEST(Ik, PostureTermActsInTheNullSpaceOnly) {
  const ArmModel model = ArmModel::lwr4();
  ArmData data;
  computeKinematics(model, data, kTypical);
  IkParams params;
  params.posture_gain_1ps = 1.0;
  params.q_posture_rad = kTypical;
  params.q_posture_rad(2) += 0.5;  // wants the redundant elbow joint E1 elsewhere
  const IkResult r = resolvedRate(model, params, data.J_base_tool, kTypical, Twist::Zero(), 0.001);
  EXPECT_GT(r.qd_radps(2), 0.05);                           // moves E1 towards the posture
  EXPECT_LT((data.J_base_tool * r.qd_radps).norm(), 1e-6);  // without moving the tool
}

TEST(Ik, NonFiniteInputsHold) {
  const ArmModel model = ArmModel::lwr4();
  ArmData data;
  computeKinematics(model, data, kTypical);
  Twist V = Twist::Zero();
  V(2) = std::numeric_limits<double>::quiet_NaN();
  const IkResult r = resolvedRate(model, IkParams{}, data.J_base_tool, kTypical, V, 0.001);
  EXPECT_TRUE(r.qd_radps.isZero(0.0));
  EXPECT_TRUE(r.clipped);
  Jacobian J = data.J_base_tool;
  J(0, 0) = std::numeric_limits<double>::infinity();
  EXPECT_TRUE(resolvedRate(model, IkParams{}, J, kTypical, Twist::Zero(), 0.001).qd_radps.isZero(0.0));
}

TEST(Ik, PoseIkConvergesFromPerturbedSeeds) {
  ArmModelSpec spec = lwr4Spec();
  spec.X_flange_tool = poseFromXyzRpy({0.0, 0.0, 0.1}, {0.0, 0.0, 0.0});
  const ArmModel model(spec);
  std::mt19937 rng(21);
  std::normal_distribution<double> noise(0.0, 0.2);
  ArmData data;
  int converged = 0;
  const int trials = 12;
  for (int k = 0; k < trials; ++k) {
    const JointVector q_true = testing::randomConfiguration(model, rng, 0.3);
    const Eigen::Isometry3d target = toolPose(model, q_true);
    JointVector seed = q_true;
    for (int i = 0; i < kNumJoints; ++i) seed(i) += noise(rng);
    PoseIkOptions options;
    options.max_iterations = 300;
    const PoseIkResult res = solvePoseIk(model, IkParams{}, data, target, seed, options);
    EXPECT_TRUE(model.withinLimits(res.q_rad));
    if (res.converged) {
      ++converged;
      EXPECT_LT(res.iterations, 150);  // gain 20/s at dt 10 ms: ~60 iterations to 1e-6
      EXPECT_LT((toolPose(model, res.q_rad).translation() - target.translation()).norm(), 1e-6);
    }
  }
  // Random targets can sit near singular or limit-blocked poses; nearly all must converge.
  EXPECT_GE(converged, trials - 1);
}

TEST(Ik, ParamsFromConfig) {
  const auto cfg = host::Config::parse(
      "[ik]\ndamping_max = 0.1\nvelocity_scale = 0.3\nlimit_margin_deg = 10\nposture_gain_1ps = 2\n"
      "q_posture_deg = 0, 30, 0, -60, 0, 30, 0\n",
      "<ik>");
  cfg.requireKnown(ikParamKeys("ik"));
  const IkParams p = loadIkParams(cfg, "ik");
  EXPECT_DOUBLE_EQ(p.damping_max, 0.1);
  EXPECT_DOUBLE_EQ(p.velocity_scale, 0.3);
  EXPECT_NEAR(p.limit_margin_rad, 10 * std::numbers::pi / 180, 1e-15);
  EXPECT_NEAR(p.q_posture_rad(3), -60 * std::numbers::pi / 180, 1e-15);
  const auto bad = host::Config::parse("[ik]\nvelocity_scale = 2\n", "<bad>");
  EXPECT_THROW((void)loadIkParams(bad, "ik"), host::ConfigError);
}

}  // namespace
}  // namespace selftouch::robot
