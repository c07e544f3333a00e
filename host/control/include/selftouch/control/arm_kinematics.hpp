// The kinematics the controller needs from one arm: forward kinematics of the flange and its
// geometric Jacobian, in the arm's base frame. KUKA LWR 4+ standard DH (fri-lwr4.md §7: all a = 0,
// d = 0.3105, 0, 0.4, 0, 0.39, 0, 0.078 m; α = +π/2, −π/2, −π/2, +π/2, +π/2, −π/2, 0).
//
// Immutable model, no allocation, callable from the control tick.
#pragma once

#include <array>

#include "selftouch/control/types.hpp"

namespace selftouch::control {

struct ArmKinematics {
  std::array<double, kArmDof> d_m{0.3105, 0.0, 0.4, 0.0, 0.39, 0.0, 0.078};
  std::array<double, kArmDof> alpha_rad{};  // set by lwr4()
  Vector7d q_min_rad = Vector7d::Zero();
  Vector7d q_max_rad = Vector7d::Zero();
  Vector7d qd_max_rad_s = Vector7d::Zero();

  /// The LWR 4+ with the limits of fri-lwr4.md §7 (±170/±120°, CentroEPiaggio speeds).
  static ArmKinematics lwr4();

  /// X_b_e: flange pose in the arm base; J_b_e: geometric Jacobian, rows [v; ω] of the flange
  /// origin, expressed in the base frame.
  void forward(const Vector7d& q_rad, Eigen::Isometry3d& X_b_e, Matrix67d& J_b_e) const;
  [[nodiscard]] Eigen::Isometry3d forward(const Vector7d& q_rad) const;
};

/// Jacobian of a point p_b_Q rigidly attached to the flange: J_v' = J_v − hat(p_Q − p_e)·J_ω.
inline Matrix67d shiftJacobian(const Matrix67d& J_b_e, const Eigen::Vector3d& p_b_e,
                               const Eigen::Vector3d& p_b_Q) {
  Matrix67d J = J_b_e;
  J.topRows<3>() -= hat(p_b_Q - p_b_e) * J_b_e.bottomRows<3>();
  return J;
}

}  // namespace selftouch::control
