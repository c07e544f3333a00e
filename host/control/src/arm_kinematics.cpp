#include "selftouch/control/arm_kinematics.hpp"

#include <cmath>
#include <numbers>

namespace selftouch::control {

ArmKinematics ArmKinematics::lwr4() {
  ArmKinematics k;
  constexpr double kHalfPi = std::numbers::pi / 2.0;
  k.alpha_rad = {kHalfPi, -kHalfPi, -kHalfPi, kHalfPi, kHalfPi, -kHalfPi, 0.0};
  constexpr double kDeg = std::numbers::pi / 180.0;
  k.q_max_rad << 170, 120, 170, 120, 170, 120, 170;
  k.q_max_rad *= kDeg;
  k.q_min_rad = -k.q_max_rad;
  k.qd_max_rad_s << 110, 110, 128, 128, 204, 184, 184;
  k.qd_max_rad_s *= kDeg;
  return k;
}

void ArmKinematics::forward(const Vector7d& q_rad, Eigen::Isometry3d& X_b_e, Matrix67d& J_b_e) const {
  // Standard DH with a = 0: T_i = Rz(θ_i) · Tz(d_i) · Rx(α_i).
  std::array<Eigen::Vector3d, kArmDof> z;
  std::array<Eigen::Vector3d, kArmDof> p;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d o = Eigen::Vector3d::Zero();
  for (int i = 0; i < kArmDof; ++i) {
    const auto iu = static_cast<std::size_t>(i);
    z[iu] = R.col(2);
    p[iu] = o;
    const double ct = std::cos(q_rad[i]);
    const double st = std::sin(q_rad[i]);
    const double ca = std::cos(alpha_rad[iu]);
    const double sa = std::sin(alpha_rad[iu]);
    Eigen::Matrix3d Ri;
    Ri << ct, -st * ca, st * sa, st, ct * ca, -ct * sa, 0.0, sa, ca;
    o += R.col(2) * d_m[iu];
    R = R * Ri;
  }
  X_b_e.setIdentity();
  X_b_e.linear() = R;
  X_b_e.translation() = o;
  for (int i = 0; i < kArmDof; ++i) {
    const auto iu = static_cast<std::size_t>(i);
    J_b_e.block<3, 1>(0, i) = z[iu].cross(o - p[iu]);
    J_b_e.block<3, 1>(3, i) = z[iu];
  }
}

Eigen::Isometry3d ArmKinematics::forward(const Vector7d& q_rad) const {
  Eigen::Isometry3d X;
  Matrix67d J;
  forward(q_rad, X, J);
  return X;
}

}  // namespace selftouch::control
