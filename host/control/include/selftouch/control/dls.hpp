// Damped-least-squares resolution of a Cartesian twist into joint velocities, with a null-space
// pull towards a rest posture, joint-limit handling and velocity clamping. Allocation-free.
#pragma once

#include "selftouch/control/arm_kinematics.hpp"

namespace selftouch::control {

struct DlsParams {
  double damping = 0.01;           // λ (m or rad): q̇ = Jᵀ (J Jᵀ + λ² I)⁻¹ V
  double null_gain_per_s = 0.5;    // null-space pull towards q_rest (1/s); 0 disables
  double limit_margin_rad = 0.05;  // joints stop this far from their limits
  double velocity_fraction = 0.5;  // commanded |q̇_i| ≤ fraction · qd_max_i (uniform scaling)
};

struct DlsResult {
  Vector7d qd_rad_s = Vector7d::Zero();
  bool clamped = false;  // velocity scaled down or a joint held at its limit
};

/// J: geometric Jacobian (rows [v; ω]) of the controlled point, in the same frame as V.
DlsResult resolveDls(const Matrix67d& J, const Twist& V, const Vector7d& q_rad, const Vector7d& q_rest_rad,
                     const ArmKinematics& arm, const DlsParams& params, double dt_s);

}  // namespace selftouch::control
