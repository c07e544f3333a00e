// Forward kinematics and the geometric Jacobian (Pinocchio style: immutable ArmModel, all results
// and scratch in a preallocated ArmData; the functions are allocation-free, exception-free and
// real-time safe).
//
//   ArmData data;
//   forwardKinematics(model, data, q);   // fills X_base_link, X_base_flange, X_base_tool
//   computeJacobians(model, data);       // fills J_base_flange, J_base_tool (needs the FK above)
//   // or both at once: computeKinematics(model, data, q);
//
// The Jacobians are geometric (not analytic): J_base_tool · q̇ = V_base_tool = [v; ω], v the
// velocity of the tool origin, ω the angular velocity, both expressed in the base frame.
#pragma once

#include <array>

#include "selftouch/robot/arm_model.hpp"

namespace selftouch::robot {

struct ArmData {
  JointVector q_rad = JointVector::Zero();  // the configuration of the last forwardKinematics
  /// X_base_link[i] = pose of DH frame i in the base; [0] = identity, [7] = flange.
  std::array<Eigen::Isometry3d, kNumJoints + 1> X_base_link{};
  Eigen::Isometry3d X_base_flange = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d X_base_tool = Eigen::Isometry3d::Identity();
  Jacobian J_base_flange = Jacobian::Zero();
  Jacobian J_base_tool = Jacobian::Zero();
};

/// Poses of every DH frame, the flange and the tool at q.
void forwardKinematics(const ArmModel& model, ArmData& data, const JointVector& q_rad);

/// Geometric Jacobians of the flange and the tool at data.q_rad (call forwardKinematics first).
void computeJacobians(const ArmModel& model, ArmData& data);

/// forwardKinematics + computeJacobians.
inline void computeKinematics(const ArmModel& model, ArmData& data, const JointVector& q_rad) {
  forwardKinematics(model, data, q_rad);
  computeJacobians(model, data);
}

/// X_base_tool at q without an ArmData (convenience; same arithmetic).
Eigen::Isometry3d toolPose(const ArmModel& model, const JointVector& q_rad);
/// X_base_flange at q without an ArmData.
Eigen::Isometry3d flangePose(const ArmModel& model, const JointVector& q_rad);

/// Jacobian of a point Q rigidly attached to the body whose Jacobian J has reference point P (both
/// points and J in the same frame): the linear rows become J_v − p̂_PQ·J_ω, p_PQ = p_Q − p_P.
inline Jacobian shiftJacobian(const Jacobian& J_P, const Eigen::Vector3d& p_P, const Eigen::Vector3d& p_Q) {
  Jacobian J = J_P;
  const Eigen::Vector3d r = p_Q - p_P;
  for (int i = 0; i < kNumJoints; ++i) J.col(i).head<3>() -= r.cross(J_P.col(i).tail<3>());
  return J;
}

/// Joint torques that balance a wrench applied at the reference point of J:
/// τ = Jᵀ·F, with F = [f; τ] expressed in the same frame as J and acting at the same point
/// (e.g. J_base_tool and a wrench at the tool origin expressed in the base).
inline JointVector jointTorqueFromWrench(const Jacobian& J, const Wrench& F) { return J.transpose() * F; }

}  // namespace selftouch::robot
