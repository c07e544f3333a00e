#include "selftouch/robot/impedance_arm.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace selftouch::robot {
namespace {

const JointVector kStart = (JointVector() << 0.1, 0.5, -0.2, -1.0, 0.3, 0.7, 0.0).finished();

// Reference: classic RK4 on the same ODE with a tiny step.
void rk4Reference(const ImpedanceParams& p, double T, double h, const JointVector& q_cmd,
                  const JointVector& tau, JointVector& q, JointVector& qd) {
  const JointVector D =
      2.0 * p.damping_ratio.cwiseProduct((p.stiffness_Nm_per_rad.cwiseProduct(p.inertia_kgm2)).cwiseSqrt());
  auto acc = [&](const JointVector& x, const JointVector& v) -> JointVector {
    return (p.stiffness_Nm_per_rad.cwiseProduct(q_cmd - x) - D.cwiseProduct(v) + tau)
        .cwiseQuotient(p.inertia_kgm2);
  };
  const int n = static_cast<int>(std::lround(T / h));
  for (int i = 0; i < n; ++i) {
    const JointVector k1x = qd, k1v = acc(q, qd);
    const JointVector k2x = qd + 0.5 * h * k1v, k2v = acc(q + 0.5 * h * k1x, qd + 0.5 * h * k1v);
    const JointVector k3x = qd + 0.5 * h * k2v, k3v = acc(q + 0.5 * h * k2x, qd + 0.5 * h * k2v);
    const JointVector k4x = qd + h * k3v, k4v = acc(q + h * k3x, qd + h * k3v);
    q += h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x);
    qd += h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v);
  }
}

TEST(ImpedanceArm, DefaultsAreThePapersJointImpedance) {
  const ImpedanceArm arm(ArmModel::lwr4());
  EXPECT_TRUE(arm.params().stiffness_Nm_per_rad.isApprox(JointVector::Constant(1000.0)));
  EXPECT_TRUE(arm.params().damping_ratio.isApprox(JointVector::Constant(0.7)));
  // D = 2ζ√(KM).
  EXPECT_NEAR(arm.dampingCoefficients()(1), 2 * 0.7 * std::sqrt(1000.0 * 2.5), 1e-12);
}

TEST(ImpedanceArm, MatchesRk4ReferenceForAllDampingRegimes) {
  for (const double zeta : {0.0, 0.7, 1.0, 2.5}) {
    ImpedanceParams p;
    p.damping_ratio.setConstant(zeta);
    ImpedanceArm arm(ArmModel::lwr4(), p, kStart);
    const JointVector q_cmd = kStart + JointVector::Constant(0.05);
    const JointVector tau = (JointVector() << 2, -1, 0.5, 3, 0, -0.2, 0.1).finished();
    for (int k = 0; k < 200; ++k) ASSERT_TRUE(arm.step(0.001, q_cmd, tau));
    JointVector q = kStart;
    JointVector qd = JointVector::Zero();
    rk4Reference(p, 0.2, 5e-5, q_cmd, tau, q, qd);
    EXPECT_LT((arm.q() - q).cwiseAbs().maxCoeff(), 1e-9) << "zeta " << zeta;
    EXPECT_LT((arm.qd() - qd).cwiseAbs().maxCoeff(), 1e-7) << "zeta " << zeta;
    EXPECT_NEAR(arm.time_s(), 0.2, 1e-12);
  }
}

TEST(ImpedanceArm, SubSteppingGivesTheSameTrajectory) {
  ImpedanceArm a(ArmModel::lwr4(), {}, kStart);
  ImpedanceArm b(ArmModel::lwr4(), {}, kStart);
  const JointVector q_cmd = kStart + JointVector::Constant(0.1);
  for (int k = 0; k < 300; ++k) {
    ASSERT_TRUE(a.step(0.001, q_cmd, JointVector::Zero()));
    for (int s = 0; s < 10; ++s) ASSERT_TRUE(b.step(0.0001, q_cmd, JointVector::Zero()));
  }
  EXPECT_LT((a.q() - b.q()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((a.qd() - b.qd()).cwiseAbs().maxCoeff(), 1e-10);
  // And it moved towards the command.
  EXPECT_LT((a.q() - q_cmd).cwiseAbs().maxCoeff(), 0.02);
}

// step() keeps the transcendental factors of the last dt; a new dt or new parameters must be
// picked up exactly as by an arm built with them from the same state.
TEST(ImpedanceArm, NewStepSizeOrParametersTakeEffectAtOnce) {
  const JointVector q_cmd = kStart + JointVector::Constant(0.1);
  ImpedanceArm a(ArmModel::lwr4(), {}, kStart);
  for (int k = 0; k < 50; ++k) ASSERT_TRUE(a.step(0.001, q_cmd, JointVector::Zero()));

  ImpedanceParams stiff;
  stiff.stiffness_Nm_per_rad.setConstant(3000.0);
  stiff.damping_ratio.setConstant(1.5);  // overdamped: another branch of the closed-form solution
  ImpedanceArm fresh(ArmModel::lwr4(), stiff);
  fresh.reset(a.q(), a.qd());
  a.setStiffness(stiff.stiffness_Nm_per_rad);
  a.setDampingRatio(stiff.damping_ratio);
  for (const double dt : {0.001, 0.0004, 0.0004, 0.002, 0.001}) {
    ASSERT_TRUE(a.step(dt, q_cmd, JointVector::Zero()));
    ASSERT_TRUE(fresh.step(dt, q_cmd, JointVector::Zero()));
    EXPECT_EQ(a.q(), fresh.q()) << "dt " << dt;
    EXPECT_EQ(a.qd(), fresh.qd()) << "dt " << dt;
  }
  // And the stiffer, overdamped arm is not the default one any more.
  ImpedanceArm soft(ArmModel::lwr4());
  soft.reset(fresh.q(), fresh.qd());
  ASSERT_TRUE(soft.step(0.01, q_cmd, JointVector::Zero()));
  ASSERT_TRUE(a.step(0.01, q_cmd, JointVector::Zero()));
  EXPECT_GT((a.q() - soft.q()).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(ImpedanceArm, StepResponseOvershootOfZeta07) {
  ImpedanceArm arm(ArmModel::lwr4(), {}, kStart);
  JointVector q_cmd = kStart;
  q_cmd(3) += 0.1;
  double peak = 0.0;
  for (int k = 0; k < 2000; ++k) {
    ASSERT_TRUE(arm.step(0.001, q_cmd, JointVector::Zero()));
    peak = std::max(peak, arm.q()(3) - kStart(3));
  }
  const double expected = std::exp(-0.7 * M_PI / std::sqrt(1 - 0.49));  // 4.6 %
  EXPECT_NEAR((peak - 0.1) / 0.1, expected, 2e-3);
}

TEST(ImpedanceArm, StableForLargeSteps) {
  ImpedanceParams p;
  p.inertia_kgm2.setConstant(0.001);  // ω = 1000 rad/s: explicit Euler at 10 ms would explode
  ImpedanceArm arm(ArmModel::lwr4(), p, kStart);
  const JointVector q_cmd = kStart + JointVector::Constant(0.2);
  for (int k = 0; k < 500; ++k) ASSERT_TRUE(arm.step(0.01, q_cmd, JointVector::Zero()));
  EXPECT_LT((arm.q() - q_cmd).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(ImpedanceArm, StaticDeflectionUnderAToolWrenchIsComplianceTimesJacobianTranspose) {
  ImpedanceArm arm(ArmModel::lwr4(), {}, kStart);
  const Wrench F = (Wrench() << 0.0, 0.0, -10.0, 0.0, 0.5, 0.0).finished();  // 10 N down, 0.5 Nm
  for (int k = 0; k < 2000; ++k) ASSERT_TRUE(arm.stepWithToolWrench(0.001, kStart, F));
  const JointVector expected = kStart + jointTorqueFromWrench(arm.kinematics().J_base_tool, F) / 1000.0;
  EXPECT_LT((arm.q() - expected).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT(arm.qd().norm(), 1e-9);
  EXPECT_TRUE(arm.tauExternal().isApprox(jointTorqueFromWrench(arm.kinematics().J_base_tool, F), 1e-6));
  // The controller balances the external torque.
  EXPECT_LT((arm.tauController() + arm.tauExternal()).norm(), 1e-6);
  // The tool moved down under the force (≈ mm for 10 N at 1000 Nm/rad).
  ImpedanceArm rest(ArmModel::lwr4(), {}, kStart);
  const double dz =
      arm.kinematics().X_base_tool.translation().z() - rest.kinematics().X_base_tool.translation().z();
  EXPECT_LT(dz, -1e-4);
}

TEST(ImpedanceArm, AdditionalTorqueActsLikeExternal) {
  ImpedanceArm a(ArmModel::lwr4(), {}, kStart);
  ImpedanceArm b(ArmModel::lwr4(), {}, kStart);
  const JointVector tau = JointVector::Constant(1.5);
  for (int k = 0; k < 100; ++k) {
    ASSERT_TRUE(a.step(0.001, kStart, tau));
    ASSERT_TRUE(b.step(0.001, kStart, JointVector::Zero(), tau));
  }
  EXPECT_TRUE(a.q().isApprox(b.q(), 1e-15));
  EXPECT_TRUE(b.tauExternal().isZero(0.0));
}

TEST(ImpedanceArm, JointLimitIsAnInelasticStop) {
  const ArmModel model = ArmModel::lwr4();
  ImpedanceArm arm(model, {}, kStart);
  JointVector q_cmd = kStart;
  q_cmd(0) = model.qMax()(0) + 0.5;  // command beyond the stop
  for (int k = 0; k < 2000; ++k) ASSERT_TRUE(arm.step(0.001, q_cmd, JointVector::Zero()));
  EXPECT_DOUBLE_EQ(arm.q()(0), model.qMax()(0));
  EXPECT_GT(arm.limitHits(), 0U);
  EXPECT_TRUE(model.withinLimits(arm.q()));
}

TEST(ImpedanceArm, RejectsNonFiniteInputsAndKeepsState) {
  ImpedanceArm arm(ArmModel::lwr4(), {}, kStart);
  JointVector bad = kStart;
  bad(4) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(arm.step(0.001, bad, JointVector::Zero()));
  EXPECT_FALSE(arm.step(std::numeric_limits<double>::infinity(), kStart, JointVector::Zero()));
  EXPECT_FALSE(arm.step(-0.001, kStart, JointVector::Zero()));
  EXPECT_FALSE(arm.step(0.001, kStart, bad));
  EXPECT_TRUE(arm.q().isApprox(kStart, 0.0));
  EXPECT_DOUBLE_EQ(arm.time_s(), 0.0);
}

TEST(ImpedanceArm, StiffnessAndDampingCanBeChangedAndFromConfig) {
  const auto cfg = host::Config::parse(
      "[imp]\nstiffness_Nm_per_rad = 500\ndamping_ratio = 0.7, 0.7, 0.7, 0.7, 0.7, 0.7, 1.0\n", "<imp>");
  cfg.requireKnown(impedanceParamKeys("imp"));
  const ImpedanceParams p = loadImpedanceParams(cfg, "imp");
  EXPECT_TRUE(p.stiffness_Nm_per_rad.isApprox(JointVector::Constant(500.0)));
  EXPECT_DOUBLE_EQ(p.damping_ratio(6), 1.0);
  ImpedanceArm arm(ArmModel::lwr4(), p, kStart);
  JointVector k = JointVector::Constant(2000.0);
  k(2) = -1.0;  // ignored
  arm.setStiffness(k);
  EXPECT_DOUBLE_EQ(arm.params().stiffness_Nm_per_rad(0), 2000.0);
  EXPECT_DOUBLE_EQ(arm.params().stiffness_Nm_per_rad(2), 500.0);
  const auto bad = host::Config::parse("[imp]\ninertia_kgm2 = 1, 2\n", "<bad>");
  EXPECT_THROW((void)loadImpedanceParams(bad, "imp"), host::ConfigError);
  const auto neg = host::Config::parse("[imp]\ninertia_kgm2 = -1\n", "<neg>");
  EXPECT_THROW((void)loadImpedanceParams(neg, "imp"), host::ConfigError);
}

}  // namespace
}  // namespace selftouch::robot
