// SO(3)/SE(3) utilities for twists [v; ω] and wrenches [f; τ] (see types.hpp for conventions).
//
// All functions are pure, allocation-free and real-time safe (fixed-size Eigen only).
//
// Twist transforms. For a rigid frame B moving with twist V_B (reference point: origin of B,
// expressed in B), the same motion seen with reference point at the origin of A and expressed in A
// is V_A = Ad(X_AB) · V_B with
//     Ad(X_AB) = [ R_AB   p̂_AB·R_AB ]
//                [  0        R_AB   ]
// Two partial operations are often what a controller wants instead:
//   rotateTwist(R_AB, V_B)      re-expresses the twist in A, same reference point;
//   shiftTwist(V_A, p_A_PQ)     moves the reference point from P to Q (v_Q = v_P + ω × p_PQ).
#pragma once

#include "selftouch/robot/types.hpp"

namespace selftouch::robot {

/// The skew-symmetric matrix ŵ with ŵ·x = w × x.
inline Eigen::Matrix3d skew(const Eigen::Vector3d& w) {
  Eigen::Matrix3d m;
  m << 0.0, -w.z(), w.y(), w.z(), 0.0, -w.x(), -w.y(), w.x(), 0.0;
  return m;
}

/// The vector w of a skew-symmetric matrix (uses the antisymmetric part of m).
inline Eigen::Vector3d unskew(const Eigen::Matrix3d& m) {
  return 0.5 * Eigen::Vector3d(m(2, 1) - m(1, 2), m(0, 2) - m(2, 0), m(1, 0) - m(0, 1));
}

/// Rotation exp(ŵ) for a rotation vector w (axis·angle, rad); exact Rodrigues, series near 0.
Eigen::Matrix3d expSO3(const Eigen::Vector3d& w);

/// Rotation vector w with exp(ŵ) = R, |w| ∈ [0, π]. Robust near 0 and near π (at exactly π the
/// sign of the axis is arbitrary). R must be a rotation matrix (orthonormal, det +1).
Eigen::Vector3d logSO3(const Eigen::Matrix3d& R);

/// Pose exp of a twist-like 6-vector ξ = [ρ; w] (SE(3) exponential, Lynch & Park convention:
/// the rigid motion obtained by following the constant body twist ξ for unit time).
Eigen::Isometry3d expSE3(const Twist& xi);

/// Inverse of expSE3: ξ with expSE3(ξ) = X.
Twist logSE3(const Eigen::Isometry3d& X);

/// Ad(X_AB), 6×6, maps twists in B to twists in A (see header comment).
Matrix6 adjoint(const Eigen::Isometry3d& X_AB);

/// Ad(X_AB)⁻¹ = Ad(X_BA), computed without inverting the 6×6.
Matrix6 adjointInverse(const Eigen::Isometry3d& X_AB);

/// V_A = Ad(X_AB)·V_B without forming the 6×6.
inline Twist transformTwist(const Eigen::Isometry3d& X_AB, const Twist& V_B) {
  const Eigen::Matrix3d& R = X_AB.linear();
  const Eigen::Vector3d w_A = R * V_B.tail<3>();
  Twist V_A;
  V_A.head<3>() = R * V_B.head<3>() + X_AB.translation().cross(w_A);
  V_A.tail<3>() = w_A;
  return V_A;
}

/// F_A from F_B for the same physical wrench: F_A = Ad(X_AB)⁻ᵀ·F_B = Ad(X_BA)ᵀ·F_B
/// (torque about the origin of A).
inline Wrench transformWrench(const Eigen::Isometry3d& X_AB, const Wrench& F_B) {
  const Eigen::Matrix3d& R = X_AB.linear();
  const Eigen::Vector3d f_A = R * F_B.head<3>();
  Wrench F_A;
  F_A.head<3>() = f_A;
  F_A.tail<3>() = R * F_B.tail<3>() + X_AB.translation().cross(f_A);
  return F_A;
}

/// Re-expresses a twist given in B in frame A (same reference point).
inline Twist rotateTwist(const Eigen::Matrix3d& R_AB, const Twist& V_B) {
  Twist V_A;
  V_A.head<3>() = R_AB * V_B.head<3>();
  V_A.tail<3>() = R_AB * V_B.tail<3>();
  return V_A;
}

/// Moves the reference point of a twist from P to Q, p_A_PQ = p_A_Q − p_A_P (both in A):
/// v_Q = v_P + ω × p_PQ.
inline Twist shiftTwist(const Twist& V_A_P, const Eigen::Vector3d& p_A_PQ) {
  Twist V_A_Q = V_A_P;
  V_A_Q.head<3>() += V_A_P.tail<3>().cross(p_A_PQ);
  return V_A_Q;
}

/// The twist (expressed in A, reference point at the origin of B) that takes X_AB to X_AB_target in
/// unit time along a straight line / geodesic: [p_target − p; log(R_target·Rᵀ)]. It is the pose
/// error a resolved-rate controller multiplies by a gain.
inline Twist poseError(const Eigen::Isometry3d& X_AB, const Eigen::Isometry3d& X_AB_target) {
  Twist e;
  e.head<3>() = X_AB_target.translation() - X_AB.translation();
  e.tail<3>() = logSO3(X_AB_target.linear() * X_AB.linear().transpose());
  return e;
}

/// Rotation from roll-pitch-yaw (rad): R = Rz(yaw)·Ry(pitch)·Rx(roll).
Eigen::Matrix3d rotationFromRpy(double roll_rad, double pitch_rad, double yaw_rad);

/// A pose from a translation (m) and roll-pitch-yaw angles (rad), R = Rz(yaw)·Ry(pitch)·Rx(roll).
Eigen::Isometry3d poseFromXyzRpy(const Eigen::Vector3d& p_m, const Eigen::Vector3d& rpy_rad);

}  // namespace selftouch::robot
