#include "selftouch/control/dls.hpp"

#include <algorithm>
#include <cmath>

namespace selftouch::control {

DlsResult resolveDls(const Matrix67d& J, const Twist& V, const Vector7d& q_rad, const Vector7d& q_rest_rad,
                     const ArmKinematics& arm, const DlsParams& params, double dt_s) {
  DlsResult out;
  Matrix6d A = J * J.transpose();
  A.diagonal().array() += params.damping * params.damping;
  const Eigen::LDLT<Matrix6d> ldlt(A);
  const Matrix67d Jpinv_t = ldlt.solve(J);  // (J Jᵀ + λ²)⁻¹ J, so J⁺ = Jpinv_tᵀ
  Vector7d qd = Jpinv_t.transpose() * V;
  if (params.null_gain_per_s > 0.0) {
    const Vector7d pull = params.null_gain_per_s * (q_rest_rad - q_rad);
    const Matrix7d N = Matrix7d::Identity() - Jpinv_t.transpose() * J;
    qd += N * pull;
  }
  // Joint limits: never step beyond q_limit ∓ margin.
  for (int i = 0; i < kArmDof; ++i) {
    const double hi = arm.q_max_rad[i] - params.limit_margin_rad;
    const double lo = arm.q_min_rad[i] + params.limit_margin_rad;
    const double next = q_rad[i] + qd[i] * dt_s;
    if (next > hi && qd[i] > 0.0) {
      qd[i] = std::max(0.0, (hi - q_rad[i]) / dt_s);
      out.clamped = true;
    } else if (next < lo && qd[i] < 0.0) {
      qd[i] = std::min(0.0, (lo - q_rad[i]) / dt_s);
      out.clamped = true;
    }
  }
  // Velocity limits: uniform scaling keeps the Cartesian direction.
  double scale = 1.0;
  for (int i = 0; i < kArmDof; ++i) {
    const double lim = params.velocity_fraction * arm.qd_max_rad_s[i];
    if (std::abs(qd[i]) > lim) scale = std::min(scale, lim / std::abs(qd[i]));
  }
  if (scale < 1.0) {
    qd *= scale;
    out.clamped = true;
  }
  out.qd_rad_s = qd;
  return out;
}

}  // namespace selftouch::control
