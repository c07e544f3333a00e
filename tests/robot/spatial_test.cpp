#include "selftouch/robot/spatial.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

namespace selftouch::robot {
namespace {

Eigen::Isometry3d randomPose(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized().toRotationMatrix();
  X.translation() << n(rng), n(rng), n(rng);
  return X;
}

Twist randomTwist(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Twist v;
  for (int i = 0; i < 6; ++i) v(i) = n(rng);
  return v;
}

TEST(Spatial, SkewIsCrossProduct) {
  const Eigen::Vector3d a(0.3, -1.2, 2.0);
  const Eigen::Vector3d b(-0.7, 0.4, 1.1);
  EXPECT_TRUE((skew(a) * b).isApprox(a.cross(b), 1e-15));
  EXPECT_TRUE(unskew(skew(a)).isApprox(a, 1e-15));
  EXPECT_TRUE((skew(a) + skew(a).transpose()).isZero(0.0));
}

TEST(Spatial, ExpSO3MatchesAngleAxisAndLogInverts) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> angle(0.0, std::numbers::pi - 1e-9);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int k = 0; k < 200; ++k) {
    const Eigen::Vector3d axis = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
    const double th = angle(rng);
    const Eigen::Matrix3d R = expSO3(th * axis);
    EXPECT_TRUE(R.isApprox(Eigen::AngleAxisd(th, axis).toRotationMatrix(), 1e-12));
    EXPECT_TRUE(logSO3(R).isApprox(th * axis, 1e-9)) << "theta " << th;
  }
}

TEST(Spatial, LogSO3NearZeroAndNearPi) {
  const Eigen::Vector3d axis = Eigen::Vector3d(1.0, -2.0, 0.5).normalized();
  for (const double th : {0.0, 1e-12, 1e-8, 1e-5, 1e-3}) {
    const Eigen::Vector3d w = th * axis;
    EXPECT_LT((logSO3(expSO3(w)) - w).norm(), 1e-15 + 1e-9 * th) << th;
  }
  for (const double eps : {1e-3, 1e-6, 1e-9, 0.0}) {
    const double th = std::numbers::pi - eps;
    const Eigen::Matrix3d R = Eigen::AngleAxisd(th, axis).toRotationMatrix();
    const Eigen::Vector3d w = logSO3(R);
    EXPECT_NEAR(w.norm(), th, 1e-9) << eps;
    // At exactly π the sign is arbitrary; otherwise it must be the original axis.
    if (eps > 0.0) {
      EXPECT_TRUE(w.isApprox(th * axis, 1e-6)) << eps << " " << w.transpose();
    } else {
      EXPECT_NEAR(std::abs(w.normalized().dot(axis)), 1.0, 1e-9);
    }
    EXPECT_TRUE(expSO3(w).isApprox(R, 1e-9));
  }
}

TEST(Spatial, ExpLogSE3RoundTrip) {
  std::mt19937 rng(2);
  for (int k = 0; k < 100; ++k) {
    Twist xi = randomTwist(rng);
    if (xi.tail<3>().norm() > 3.0) xi.tail<3>() *= 3.0 / xi.tail<3>().norm();
    const Eigen::Isometry3d X = expSE3(xi);
    EXPECT_TRUE(logSE3(X).isApprox(xi, 1e-9));
    EXPECT_TRUE(expSE3(logSE3(X)).matrix().isApprox(X.matrix(), 1e-12));
  }
  // Pure translation.
  Twist t = Twist::Zero();
  t.head<3>() << 1.0, 2.0, 3.0;
  EXPECT_TRUE(expSE3(t).translation().isApprox(t.head<3>(), 1e-15));
  // expSE3 of a constant body twist equals integrating it: compare with many small steps.
  const Twist xi = (Twist() << 0.3, -0.1, 0.2, 0.5, 1.0, -0.4).finished();
  Eigen::Isometry3d Xn = Eigen::Isometry3d::Identity();
  const int n = 2000;
  for (int i = 0; i < n; ++i) Xn = Xn * expSE3(xi / n);
  EXPECT_TRUE(Xn.matrix().isApprox(expSE3(xi).matrix(), 1e-10));
}

TEST(Spatial, AdjointIdentities) {
  std::mt19937 rng(3);
  for (int k = 0; k < 50; ++k) {
    const Eigen::Isometry3d X1 = randomPose(rng);
    const Eigen::Isometry3d X2 = randomPose(rng);
    const Twist V = randomTwist(rng);
    const Wrench F = randomTwist(rng);
    // Homomorphism and inverse.
    EXPECT_TRUE(adjoint(X1 * X2).isApprox(adjoint(X1) * adjoint(X2), 1e-12));
    EXPECT_TRUE(adjointInverse(X1).isApprox(adjoint(X1.inverse()), 1e-12));
    EXPECT_TRUE((adjoint(X1) * adjointInverse(X1)).isApprox(Matrix6::Identity(), 1e-12));
    // Matrix-free forms.
    EXPECT_TRUE(transformTwist(X1, V).isApprox(adjoint(X1) * V, 1e-12));
    EXPECT_TRUE(transformWrench(X1, F).isApprox(adjointInverse(X1).transpose() * F, 1e-12));
    // Power is frame invariant.
    EXPECT_NEAR(transformWrench(X1, F).dot(transformTwist(X1, V)), F.dot(V), 1e-10);
    // Ad = shift ∘ rotate: re-express in A, then move the reference point from B's origin to A's.
    const Twist V_A_atB = rotateTwist(X1.linear(), V);
    EXPECT_TRUE(shiftTwist(V_A_atB, -X1.translation()).isApprox(transformTwist(X1, V), 1e-12));
    // Ad(X)·ξ̂ ·Ad(X)⁻¹: conjugation X·exp(ξ)·X⁻¹ = exp(Ad(X)·ξ).
    Twist xi = V;
    xi.tail<3>() *= 0.5;
    EXPECT_TRUE((X1 * expSE3(xi) * X1.inverse()).matrix().isApprox(expSE3(adjoint(X1) * xi).matrix(), 1e-10));
  }
}

TEST(Spatial, TwistOfAPointOnARigidBody) {
  // A body B spinning about the z axis of A through the point (1, 0, 0) at 2 rad/s: the origin of A
  // (a point fixed to B, momentarily) moves with v = ω × (0 − c) = 2ẑ × (−1, 0, 0) = (0, −2, 0).
  Eigen::Isometry3d X_AB = Eigen::Isometry3d::Identity();
  X_AB.translation() << 1.0, 0.0, 0.0;
  const Twist V_B = (Twist() << 0, 0, 0, 0, 0, 2.0).finished();  // pure spin about B's origin
  const Twist V_A = transformTwist(X_AB, V_B);
  EXPECT_TRUE(V_A.isApprox((Twist() << 0, -2.0, 0, 0, 0, 2.0).finished(), 1e-15));
}

TEST(Spatial, PoseErrorAndRpy) {
  const Eigen::Isometry3d X = poseFromXyzRpy({0.1, 0.2, 0.3}, {0.1, -0.2, 0.3});
  EXPECT_TRUE(poseError(X, X).isZero(1e-15));
  Eigen::Isometry3d Y = X;
  Y.translation() += Eigen::Vector3d(0.01, 0, 0);
  Y.linear() = Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitY()).toRotationMatrix() * X.linear();
  const Twist e = poseError(X, Y);
  EXPECT_TRUE(e.isApprox((Twist() << 0.01, 0, 0, 0, 0.05, 0).finished(), 1e-12));
  // RPY convention R = Rz(y)·Ry(p)·Rx(r).
  const Eigen::Matrix3d R = rotationFromRpy(0.3, 0.0, 0.0);
  EXPECT_NEAR(R(1, 1), std::cos(0.3), 1e-15);
  EXPECT_NEAR(R(2, 1), std::sin(0.3), 1e-15);
  const Eigen::Matrix3d Rz = rotationFromRpy(0.0, 0.0, std::numbers::pi / 2);
  EXPECT_TRUE((Rz * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d::UnitY(), 1e-15));
}

}  // namespace
}  // namespace selftouch::robot
