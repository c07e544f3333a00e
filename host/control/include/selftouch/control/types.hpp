// Fixed-size Eigen types of the controller, and the Lie-group helpers it uses (from host/robot).
//
// Conventions (DESIGN.md §2, monogram names): X_AB is the pose of frame B in frame A
// (Eigen::Isometry3d), p_A_Q a point Q in A, V_A a twist [v; ω] (linear first) expressed in A.
// A twist "in frame A" is referenced at A's origin unless its name says otherwise: V_A = [v_Ao; ω],
// v_Ao = velocity of the (possibly virtual) body point that coincides with A's origin.
// Everything here is allocation-free and real-time safe.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <chrono>

#include "selftouch/robot/spatial.hpp"

namespace selftouch::control {

inline constexpr int kArmDof = robot::kNumJoints;

using Vector7d = Eigen::Matrix<double, kArmDof, 1>;
using Vector6d = Eigen::Matrix<double, 6, 1>;
using Twist = Vector6d;  // [v; ω], m/s and rad/s
using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Matrix67d = Eigen::Matrix<double, 6, kArmDof>;
using Matrix7d = Eigen::Matrix<double, kArmDof, kArmDof>;

/// Control period (seconds, double), the `Duration` of `Command step(const State&, Duration)`.
using Duration = std::chrono::duration<double>;

// The SO(3)/SE(3) helpers are host/robot's (one implementation for controller, world and IK).
using robot::adjoint;
using robot::expSO3;
using robot::logSO3;
using robot::shiftTwist;
using robot::transformTwist;

}  // namespace selftouch::control
