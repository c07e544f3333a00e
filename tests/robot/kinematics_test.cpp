#include "selftouch/robot/kinematics.hpp"

#include <gtest/gtest.h>

#include <numbers>
#include <random>

#include "selftouch/robot/spatial.hpp"
#include "test_util.hpp"

namespace selftouch::robot {
namespace {

constexpr double kPi = std::numbers::pi;

TEST(Kinematics, CandleFlangeAt1_1785) {
  const ArmModel model = ArmModel::lwr4();
  ArmData data;
  forwardKinematics(model, data, JointVector::Zero());
  EXPECT_TRUE(data.X_base_flange.translation().isApprox(Eigen::Vector3d(0, 0, 1.1785), 1e-15))
      << data.X_base_flange.translation().transpose();
  // The α's sum to zero pairwise: the flange is not rotated in the candle.
  EXPECT_TRUE(data.X_base_flange.linear().isApprox(Eigen::Matrix3d::Identity(), 1e-15));
  // Intermediate joints: shoulder (A2) at 0.3105, elbow (A3) at 0.7105, wrist (A5) at 1.1005.
  EXPECT_NEAR(data.X_base_link[1].translation().z(), 0.3105, 1e-15);
  EXPECT_NEAR(data.X_base_link[3].translation().z(), 0.7105, 1e-15);
  EXPECT_NEAR(data.X_base_link[5].translation().z(), 1.1005, 1e-15);
}

TEST(Kinematics, HandComputedPoses) {
  const ArmModel model = ArmModel::lwr4();
  ArmData data;
  // A2 = +90°: A2 turns about −y (DH z1 = (0, −1, 0)), so the 0.868 m above the shoulder tilts to −x.
  JointVector q = JointVector::Zero();
  q(1) = kPi / 2;
  forwardKinematics(model, data, q);
  EXPECT_TRUE(data.X_base_flange.translation().isApprox(Eigen::Vector3d(-0.868, 0, 0.3105), 1e-12))
      << data.X_base_flange.translation().transpose();
  // ... and A1 = +90° on top turns that to −y.
  q(0) = kPi / 2;
  forwardKinematics(model, data, q);
  EXPECT_LT((data.X_base_flange.translation() - Eigen::Vector3d(0, -0.868, 0.3105)).norm(), 1e-12)
      << data.X_base_flange.translation().transpose();
  // A3 (index 3) = +90°: turns about +y at the elbow (z = 0.7105): the 0.468 m forearm+flange → +x,
  // and the flange z axis points along +x.
  q.setZero();
  q(3) = kPi / 2;
  forwardKinematics(model, data, q);
  EXPECT_LT((data.X_base_flange.translation() - Eigen::Vector3d(0.468, 0, 0.7105)).norm(), 1e-12)
      << data.X_base_flange.translation().transpose();
  EXPECT_TRUE(data.X_base_flange.linear().col(2).isApprox(Eigen::Vector3d::UnitX(), 1e-12));
  // A6 (last) = 90° spins the flange about its own z: position unchanged, x → y.
  q.setZero();
  q(6) = kPi / 2;
  forwardKinematics(model, data, q);
  EXPECT_LT((data.X_base_flange.translation() - Eigen::Vector3d(0, 0, 1.1785)).norm(), 1e-12);
  EXPECT_TRUE(data.X_base_flange.linear().col(0).isApprox(Eigen::Vector3d::UnitY(), 1e-12));
}

TEST(Kinematics, ToolTransformAndToolPose) {
  ArmModelSpec spec = lwr4Spec();
  spec.X_flange_tool = poseFromXyzRpy({0.01, -0.02, 0.15}, {0.1, 0.2, -0.3});
  const ArmModel model(spec);
  std::mt19937 rng(7);
  ArmData data;
  for (int k = 0; k < 20; ++k) {
    const JointVector q = testing::randomConfiguration(model, rng);
    forwardKinematics(model, data, q);
    EXPECT_TRUE(
        data.X_base_tool.matrix().isApprox((data.X_base_flange * spec.X_flange_tool).matrix(), 1e-14));
    EXPECT_TRUE(toolPose(model, q).matrix().isApprox(data.X_base_tool.matrix(), 1e-14));
    // Each link transform stays a rigid motion.
    EXPECT_TRUE((data.X_base_tool.linear().transpose() * data.X_base_tool.linear())
                    .isApprox(Eigen::Matrix3d::Identity(), 1e-13));
  }
}

// Central finite differences of FK: translation and log of the relative rotation.
Jacobian numericJacobian(const ArmModel& model, const JointVector& q, double h) {
  Jacobian J;
  for (int i = 0; i < kNumJoints; ++i) {
    JointVector qp = q;
    JointVector qm = q;
    qp(i) += h;
    qm(i) -= h;
    const Eigen::Isometry3d Xp = toolPose(model, qp);
    const Eigen::Isometry3d Xm = toolPose(model, qm);
    J.col(i).head<3>() = (Xp.translation() - Xm.translation()) / (2 * h);
    J.col(i).tail<3>() = logSO3(Xp.linear() * Xm.linear().transpose()) / (2 * h);
  }
  return J;
}

TEST(Kinematics, JacobianMatchesFiniteDifferencesAtRandomQ) {
  ArmModelSpec spec = lwr4Spec();
  spec.X_flange_tool = poseFromXyzRpy({0.02, 0.0, 0.12}, {0.0, 0.3, 0.0});
  const ArmModel model(spec);
  std::mt19937 rng(11);
  ArmData data;
  for (int k = 0; k < 100; ++k) {
    const JointVector q = testing::randomConfiguration(model, rng);
    computeKinematics(model, data, q);
    const Jacobian Jn = numericJacobian(model, q, 1e-6);
    EXPECT_LT((data.J_base_tool - Jn).cwiseAbs().maxCoeff(), 1e-8) << "q = " << q.transpose();
  }
}

TEST(Kinematics, ToolJacobianIsShiftedFlangeJacobian) {
  ArmModelSpec spec = lwr4Spec();
  spec.X_flange_tool = poseFromXyzRpy({0.05, 0.03, 0.2}, {0.4, 0.0, 1.0});
  const ArmModel model(spec);
  std::mt19937 rng(5);
  ArmData data;
  const JointVector q = testing::randomConfiguration(model, rng);
  computeKinematics(model, data, q);
  const Eigen::Vector3d p = data.X_base_tool.translation() - data.X_base_flange.translation();
  for (int i = 0; i < kNumJoints; ++i) {
    const Twist Vf = data.J_base_flange.col(i);
    EXPECT_TRUE(shiftTwist(Vf, p).isApprox(data.J_base_tool.col(i), 1e-12));
  }
  // The body Jacobian (in the tool frame) relates through the adjoint:
  // rotate then shift by the tool origin = Ad(X_tool_base) applied to the spatial twist at base.
  const JointVector qd = (JointVector() << 0.1, -0.2, 0.3, 0.1, -0.5, 0.2, 0.7).finished();
  const Twist V_base_tool = data.J_base_tool * qd;
  // Spatial twist (reference point at the base origin, in base) → body twist via Ad(X_tool_base).
  const Twist V_spatial = shiftTwist(V_base_tool, -data.X_base_tool.translation());
  const Twist V_body = transformTwist(data.X_base_tool.inverse(), V_spatial);
  EXPECT_TRUE(V_body.isApprox(rotateTwist(data.X_base_tool.linear().transpose(), V_base_tool), 1e-12));
}

TEST(Kinematics, WrenchToJointTorqueIsVirtualWork) {
  const ArmModel model = ArmModel::lwr4();
  std::mt19937 rng(9);
  ArmData data;
  computeKinematics(model, data, testing::randomConfiguration(model, rng));
  const Wrench F = (Wrench() << 1.0, -2.0, 3.0, 0.1, 0.2, -0.3).finished();
  const JointVector qd = (JointVector() << 0.3, 0.1, -0.2, 0.5, -0.1, 0.2, 0.4).finished();
  EXPECT_NEAR(jointTorqueFromWrench(data.J_base_tool, F).dot(qd), F.dot(data.J_base_tool * qd), 1e-12);
}

}  // namespace
}  // namespace selftouch::robot
