// Fixed-size vocabulary types of the robot layer (7-DoF KUKA LWR 4+).
//
// Conventions (DESIGN.md §2, monogram names):
//   X_AB      pose of frame B in frame A (Eigen::Isometry3d), p_A_Q position of point Q in A.
//   V_A       twist [v; ω] expressed in A (linear velocity of the reference point first, then the
//             angular velocity), m/s and rad/s.
//   F_A       wrench [f; τ] expressed in A (force first, then torque), N and Nm. The power pairing
//             is Fᵀ·V, so wrenches transform with the transposed inverse adjoint.
//   J_A_B     geometric Jacobian mapping q̇ to the twist of frame B (reference point: origin of
//             B) expressed in frame A; rows [vx vy vz ωx ωy ωz].
// Joint order is A1, A2, E1, A3, A4, A5, A6 (E1 is the third, redundant joint).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace selftouch::robot {

inline constexpr int kNumJoints = 7;

using JointVector = Eigen::Matrix<double, kNumJoints, 1>;
using Twist = Eigen::Matrix<double, 6, 1>;
using Wrench = Eigen::Matrix<double, 6, 1>;
using Jacobian = Eigen::Matrix<double, 6, kNumJoints>;
using Matrix6 = Eigen::Matrix<double, 6, 6>;
using JointMatrix = Eigen::Matrix<double, kNumJoints, kNumJoints>;

}  // namespace selftouch::robot
