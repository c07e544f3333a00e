// Proves the real-time path of the robot layer allocates nothing: FK + Jacobians + DLS IK +
// pose IK + ImpedanceArm::step run with Eigen's malloc check armed (EIGEN_RUNTIME_NO_MALLOC is a
// public definition of selftouch::host_robot, so the library's Eigen code is compiled with the check)
// AND with the global operator new replaced by a counting one (catches non-Eigen allocations too;
// tests/support, whose positive controls NoMallocControls.* run in this binary as well).
#include <gtest/gtest.h>

#include <cmath>

#include "no_malloc_scope.hpp"
#include "selftouch/robot/ik.hpp"
#include "selftouch/robot/impedance_arm.hpp"
#include "selftouch/robot/kinematics.hpp"
#include "selftouch/robot/spatial.hpp"

namespace selftouch::robot {
namespace {

using test::NoMallocScope;

TEST(NoMalloc, KinematicsIkAndImpedanceStepAllocateNothing) {
  const ArmModel model = ArmModel::lwr4();
  ArmData data;
  ImpedanceArm arm(model, {}, (JointVector() << 0.1, 0.5, -0.2, -1.0, 0.3, 0.7, 0.0).finished());
  IkParams params;
  params.posture_gain_1ps = 0.5;
  JointVector q = arm.q();
  const Twist V = (Twist() << 0.01, 0.02, -0.01, 0.0, 0.05, 0.0).finished();
  const Eigen::Isometry3d target = toolPose(model, q + JointVector::Constant(0.05));
  double sink = 0.0;
  {
    NoMallocScope scope;
    for (int k = 0; k < 200; ++k) {
      computeKinematics(model, data, q);
      const IkResult r = resolvedRate(model, params, data.J_base_tool, q, V, 0.001);
      q += r.qd_radps * 0.001;
      ASSERT_TRUE(arm.step(0.001, q, JointVector::Constant(0.1)));
      ASSERT_TRUE(arm.stepWithToolWrench(0.001, q, (Wrench() << 0, 0, -5, 0, 0, 0).finished()));
      const Matrix6 ad = adjoint(data.X_base_tool);
      const Twist e = poseError(data.X_base_tool, target);
      sink += ad(0, 0) + e(0) + logSE3(expSE3(V)).norm() + transformWrench(data.X_base_tool, V)(0);
    }
    // A saturating, clipped and singular case too.
    computeKinematics(model, data, JointVector::Zero());
    sink += resolvedRate(model, params, data.J_base_tool, JointVector::Zero(), V * 1000.0, 0.001).qd_radps(0);
    const PoseIkResult pr = solvePoseIk(model, params, data, target, arm.q());
    sink += pr.q_rad(0);
    EXPECT_EQ(scope.allocations(), 0);
  }
  EXPECT_TRUE(std::isfinite(sink));
}

}  // namespace
}  // namespace selftouch::robot
