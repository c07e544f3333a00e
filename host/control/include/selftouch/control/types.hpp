// Fixed-size Eigen types and small Lie-group helpers shared by the controller and the simulator.
//
// Conventions (DESIGN.md §2, monogram names): X_AB is the pose of frame B in frame A
// (Eigen::Isometry3d), p_A_Q a point Q in A, V_A a twist [v; ω] (linear first) expressed in A.
// A twist "in frame A" is referenced at A's origin unless its name says otherwise: V_A = [v_Ao; ω],
// v_Ao = velocity of the (possibly virtual) body point that coincides with A's origin.
// Everything here is header-only, allocation-free and real-time safe.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <chrono>

namespace selftouch::control {

inline constexpr int kArmDof = 7;

using Vector7d = Eigen::Matrix<double, kArmDof, 1>;
using Vector6d = Eigen::Matrix<double, 6, 1>;
using Twist = Vector6d;  // [v; ω], m/s and rad/s
using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Matrix67d = Eigen::Matrix<double, 6, kArmDof>;
using Matrix7d = Eigen::Matrix<double, kArmDof, kArmDof>;

/// Control period (seconds, double), the `Duration` of `Command step(const State&, Duration)`.
using Duration = std::chrono::duration<double>;

/// Skew-symmetric matrix: hat(a) * b == a.cross(b).
inline Eigen::Matrix3d hat(const Eigen::Vector3d& a) {
  Eigen::Matrix3d m;
  m << 0.0, -a.z(), a.y(), a.z(), 0.0, -a.x(), -a.y(), a.x(), 0.0;
  return m;
}

/// Rotation vector (axis·angle, rad) of R, i.e. log(R) for SO(3); robust near 0 and π.
inline Eigen::Vector3d logSO3(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.axis() * aa.angle();
}

/// exp(hat(w)) for a rotation vector w (rad).
inline Eigen::Matrix3d expSO3(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  if (angle < 1e-12) return Eigen::Matrix3d::Identity() + hat(w);
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

/// Adjoint Ad_X of X_AB: maps a twist expressed in B (referenced at B's origin) to the same motion
/// expressed in A (referenced at A's origin): V_A = Ad_{X_AB} · V_B, with [v; ω] ordering:
///   ω_A = R ω_B,  v_A = R v_B + p × (R ω_B).
inline Matrix6d adjoint(const Eigen::Isometry3d& X_AB) {
  Matrix6d ad;
  const Eigen::Matrix3d R = X_AB.linear();
  ad.topLeftCorner<3, 3>() = R;
  ad.topRightCorner<3, 3>() = hat(X_AB.translation()) * R;
  ad.bottomLeftCorner<3, 3>().setZero();
  ad.bottomRightCorner<3, 3>() = R;
  return ad;
}

/// V_A = Ad_{X_AB} V_B without forming the 6×6 matrix.
inline Twist transformTwist(const Eigen::Isometry3d& X_AB, const Twist& V_B) {
  Twist V_A;
  const Eigen::Vector3d w = X_AB.linear() * V_B.tail<3>();
  V_A.head<3>() = X_AB.linear() * V_B.head<3>() + X_AB.translation().cross(w);
  V_A.tail<3>() = w;
  return V_A;
}

/// Twist referenced at another point of the same rigid body, same coordinates:
/// v_Q = v_P + ω × (p_Q − p_P).
inline Twist shiftTwist(const Twist& V_at_P, const Eigen::Vector3d& p_P, const Eigen::Vector3d& p_Q) {
  Twist V = V_at_P;
  V.head<3>() += V_at_P.tail<3>().cross(p_Q - p_P);
  return V;
}

}  // namespace selftouch::control
