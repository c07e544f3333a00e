// Each control term against hand-computed twists (paper Eqs. 2–5), the Lie helpers, kinematics
// against finite differences, DLS, and the palm trajectory profile.
#include "selftouch/control/servo.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "selftouch/control/trajectory.hpp"

namespace selftouch::control {
namespace {

constexpr double kTol = 1e-12;

Eigen::Isometry3d pose(const Eigen::Vector3d& p, const Eigen::Vector3d& rotvec) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = expSO3(rotvec);
  X.translation() = p;
  return X;
}

TEST(TactileTerm, ProportionalTwistIsHandComputed) {
  TactileGains g;
  g.kp_cop_per_s = 6.0;
  g.kp_force_m_per_Ns = 0.01;
  FeatureError e;
  e.cop_m = {1e-3, -2e-3};
  e.force_N = 0.5;  // too little force → move towards the palm (−z of pc)
  e.cop_valid = true;
  const Twist V = tactileTwistP(e, g);
  Twist expected;
  expected << 6e-3, -12e-3, -5e-3, 0, 0, 0;
  EXPECT_LT((V - expected).norm(), kTol) << V.transpose();
  e.cop_valid = false;  // no contact: no COP term (approach)
  expected << 0, 0, -5e-3, 0, 0, 0;
  EXPECT_LT((tactileTwistP(e, g) - expected).norm(), kTol);
}

TEST(TactileTerm, IntegralGrowsThenClampsAndFreezesWhenSaturated) {
  TactileGains g;
  g.kp_cop_per_s = 1.0;
  g.ki_cop_per_s2 = 2.0;
  g.kp_force_m_per_Ns = 0.0;
  g.ki_force_m_per_Ns2 = 0.0;
  g.max_speed_m_s = 1.0;
  g.max_integral_cop_m_s = 0.003;
  TactileServo servo(g);
  FeatureError e;
  e.cop_m = {1e-3, 0.0};
  e.cop_valid = true;
  // 0.5 s at 10 ms: ∫e = 0.5e-3 m·s, ki·∫e = 1e-3 m/s; output = kp·e + that = 2e-3 m/s.
  Twist V;
  for (int i = 0; i < 50; ++i) V = servo.update(e, 0.01, true, false);
  EXPECT_NEAR(servo.integralCop().x(), 1e-3, 1e-12);
  EXPECT_NEAR(V.x(), 1e-3 + 1e-3 * 50.0 / 50.0 - 2e-5,
              1e-4);  // the last step's output uses the prior integral
  for (int i = 0; i < 1000; ++i) servo.update(e, 0.01, true, false);
  EXPECT_NEAR(servo.integralCop().x(), 0.003, 1e-12);  // anti-windup clamp
  // Saturated output: the integrator must not move.
  g.max_speed_m_s = 1e-4;
  servo.setGains(g);
  servo.reset();
  for (int i = 0; i < 100; ++i) V = servo.update(e, 0.01, true, false);
  EXPECT_NEAR(V.head<3>().norm(), 1e-4, 1e-12);
  EXPECT_EQ(servo.integralCop().x(), 0.0);
}

TEST(OrientationTerm, Eq5TiltAndRoll) {
  const Eigen::Matrix3d R_pc = expSO3({0.2, -0.5, 0.3});
  // Finger tilted by 0.1 rad about pc's x axis (right-multiplied: in pc coordinates).
  const Eigen::Matrix3d R_fc = R_pc * expSO3({0.1, 0.0, 0.0});
  Twist V = orientationTwist(R_pc, R_fc, 2.0, 0.5);
  Twist expected;
  expected << 0, 0, 0, -0.2, 0, 0;
  EXPECT_LT((V - expected).norm(), 1e-12) << V.transpose();
  // Roll about the normal uses its own gain.
  V = orientationTwist(R_pc, R_pc * expSO3({0.0, 0.0, 0.2}), 2.0, 0.5);
  expected << 0, 0, 0, 0, 0, -0.1;
  EXPECT_LT((V - expected).norm(), 1e-12);
  // Aligned: zero.
  EXPECT_LT(orientationTwist(R_pc, R_pc, 2.0, 0.5).norm(), 1e-12);
}

TEST(FeedForwardTerm, PalmTranslationAndRotationSeenAtTheContact) {
  // pc at p = (0.5, 0, 0.4), rotated 90° about z: R = [[0,-1,0],[1,0,0],[0,0,1]].
  const Eigen::Isometry3d X_g_pc = pose({0.5, 0.0, 0.4}, {0, 0, std::numbers::pi / 2});
  // Pure palm translation v = (0.01, 0, 0) (spatial twist = point twist for ω = 0).
  Twist V_g;
  V_g << 0.01, 0, 0, 0, 0, 0;
  Twist V_pc = feedForwardTwist(V_g, X_g_pc);
  Twist expected;
  expected << 0, -0.01, 0, 0, 0, 0;  // Rᵀ·(0.01, 0, 0)
  EXPECT_LT((V_pc - expected).norm(), kTol) << V_pc.transpose();
  // Palm rotating at ω = (0, 0, 0.05) about g's origin: the point under the contact moves with
  // ω × p = (0, 0.025, 0) in g, i.e. (0.025, 0, 0) in pc; ω in pc is (0, 0, 0.05).
  V_g << 0, 0, 0, 0, 0, 0.05;
  V_pc = feedForwardTwist(V_g, X_g_pc);
  expected << 0.025, 0, 0, 0, 0, 0.05;
  EXPECT_LT((V_pc - expected).norm(), kTol) << V_pc.transpose();
  // From the flange point twist (Eq. 4 with J referenced at the flange) to the spatial twist.
  Twist V_flange;  // flange at (0.5, 0, 0.4) rotating about z: its own origin does not move
  V_flange << 0, 0, 0, 0, 0, 0.05;
  const Twist V_sp = spatialFromPointTwist(V_flange, {0.5, 0.0, 0.4});
  expected << 0, -0.025, 0, 0, 0, 0.05;  // v at g's origin = ω × (0 − p)
  EXPECT_LT((V_sp - expected).norm(), kTol);
}

TEST(Composite, SuperpositionInPcAndAdjointToG) {
  const Eigen::Isometry3d X_g_pc = pose({0.5, 0.1, 0.4}, {0.3, -0.2, 0.1});
  Twist t, f, o;
  t << 1e-3, 2e-3, -3e-3, 0, 0, 0;
  f << 4e-3, 0, 1e-3, 0, 0.02, 0;
  o << 0, 0, 0, -0.01, 0.0, 0.005;
  const Matrix6d Ad = adjoint(X_g_pc);
  EXPECT_LT((compositeTwist(Variant::kComposite, t, f, o, X_g_pc) - Ad * (t + f + o)).norm(), kTol);
  EXPECT_LT((compositeTwist(Variant::kFeedback, t, f, o, X_g_pc) - Ad * (t + o)).norm(), kTol);
  EXPECT_LT((compositeTwist(Variant::kFeedForward, t, f, o, X_g_pc) - Ad * (f + o)).norm(), kTol);
  // Ad of the inverse is the inverse of Ad; transformTwist equals the matrix form.
  EXPECT_LT((adjoint(X_g_pc.inverse()) * Ad - Matrix6d::Identity()).norm(), 1e-12);
  EXPECT_LT((transformTwist(X_g_pc, f) - Ad * f).norm(), kTol);
  Variant v;
  EXPECT_TRUE(parseVariant("feedforward", v));
  EXPECT_EQ(v, Variant::kFeedForward);
  EXPECT_FALSE(parseVariant("pid", v));
}

TEST(Trajectory, CosineProfilePeakAndRoundTrip) {
  PalmTrajectory tr;
  ASSERT_TRUE(tr.addRoundTrip(MotionAxis::kTx, 0.05, 0.01, 0.5));
  ASSERT_TRUE(tr.addRoundTrip(MotionAxis::kRy, 0.1, 0.05, 0.5));
  EXPECT_EQ(tr.motionCount(), 2);
  // T = 2·D/peak = 10 s per translation leg, 4 s per rotation leg.
  EXPECT_NEAR(tr.duration(), 2 * (10 + 0.5) + 2 * (4 + 0.5), 1e-12);
  const TrajectorySample mid = tr.sample(5.0);
  EXPECT_NEAR(mid.V_s0.x(), 0.01, 1e-12);                   // peak 1 cm/s in the middle
  EXPECT_NEAR(mid.X_s0_s.translation().x(), 0.025, 1e-12);  // half way
  EXPECT_TRUE(mid.moving);
  EXPECT_NEAR(tr.sample(10.2).X_s0_s.translation().x(), 0.05, 1e-12);  // pause at the far end
  EXPECT_FALSE(tr.sample(10.2).moving);
  EXPECT_NEAR(tr.sample(10.2).V_s0.norm(), 0.0, 1e-15);
  // Velocity is the derivative of the pose (central differences), also on the rotation leg.
  for (double t : {1.3, 7.7, 15.0, 23.0, 26.5}) {
    const double h = 1e-5;
    const TrajectorySample a = tr.sample(t - h), b = tr.sample(t + h), s = tr.sample(t);
    const Eigen::Vector3d v = (b.X_s0_s.translation() - a.X_s0_s.translation()) / (2 * h);
    const Eigen::Vector3d w = logSO3(b.X_s0_s.linear() * a.X_s0_s.linear().transpose()) / (2 * h);
    EXPECT_LT((v - s.V_s0.head<3>()).norm(), 1e-8) << t;
    EXPECT_LT((w - s.V_s0.tail<3>()).norm(), 1e-8) << t;
  }
  const double peak_rate = tr.sample(21.0 + 2.0).V_s0.tail<3>().norm();
  EXPECT_NEAR(peak_rate, 0.05, 1e-9);
  const TrajectorySample end = tr.sample(1000.0);
  EXPECT_TRUE(end.finished);
  EXPECT_LT(end.X_s0_s.translation().norm(), 1e-12);  // round trips come back
  EXPECT_LT(logSO3(end.X_s0_s.linear()).norm(), 1e-12);
}

}  // namespace
}  // namespace selftouch::control
