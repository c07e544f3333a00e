#include "selftouch/control/servo.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace selftouch::control {

Twist tactileTwistP(const FeatureError& error, const TactileGains& gains) {
  Twist V = Twist::Zero();
  if (error.cop_valid) V.head<2>() = gains.kp_cop_per_s * error.cop_m;
  V.z() = -gains.kp_force_m_per_Ns * error.force_N;
  return V;
}

Twist TactileServo::update(const FeatureError& error, double dt_s, bool integrate_cop, bool integrate_force) {
  Twist V = tactileTwistP(error, gains_);
  Eigen::Vector3d v = V.head<3>();
  v.head<2>() += integral_cop_m_s_;
  v.z() -= integral_force_m_s_;
  const double speed = v.norm();
  const bool saturated = speed > gains_.max_speed_m_s;
  if (saturated) v *= gains_.max_speed_m_s / speed;
  // Conditional integration: only while the output is not saturated (anti-windup), and the
  // integrator itself is clamped.
  if (!saturated) {
    if (integrate_cop && error.cop_valid) {
      integral_cop_m_s_ += gains_.ki_cop_per_s2 * error.cop_m * dt_s;
      integral_cop_m_s_ =
          integral_cop_m_s_.cwiseMax(-gains_.max_integral_cop_m_s).cwiseMin(gains_.max_integral_cop_m_s);
    }
    if (integrate_force) {
      integral_force_m_s_ += gains_.ki_force_m_per_Ns2 * error.force_N * dt_s;
      integral_force_m_s_ =
          std::clamp(integral_force_m_s_, -gains_.max_integral_force_m_s, gains_.max_integral_force_m_s);
    }
  }
  V.head<3>() = v;
  V.tail<3>().setZero();
  return V;
}

Twist orientationTwist(const Eigen::Matrix3d& R_g_pc, const Eigen::Matrix3d& R_g_fc, double k_per_s,
                       double k_roll_per_s) {
  const Eigen::Vector3d w_fp = logSO3(R_g_pc.transpose() * R_g_fc);  // Eq. 5, in pc
  Twist V = Twist::Zero();
  V.tail<3>() << -k_per_s * w_fp.x(), -k_per_s * w_fp.y(), -k_roll_per_s * w_fp.z();
  return V;
}

Twist feedForwardTwist(const Twist& V_g_palm, const Eigen::Isometry3d& X_g_pc) {
  return transformTwist(X_g_pc.inverse(), V_g_palm);
}

Twist compositeTwist(Variant variant, const Twist& V_pc_tact, const Twist& V_pc_ff, const Twist& V_pc_orient,
                     const Eigen::Isometry3d& X_g_pc) {
  Twist V_pc = V_pc_orient;
  if (variant != Variant::kFeedForward) V_pc += V_pc_tact;
  if (variant != Variant::kFeedback) V_pc += V_pc_ff;
  return transformTwist(X_g_pc, V_pc);
}

const char* toString(Variant v) {
  switch (v) {
    case Variant::kFeedback:
      return "feedback";
    case Variant::kFeedForward:
      return "feedforward";
    case Variant::kComposite:
      return "composite";
  }
  return "?";
}

bool parseVariant(const char* text, Variant& out) {
  for (Variant v : {Variant::kFeedback, Variant::kFeedForward, Variant::kComposite}) {
    if (std::strcmp(text, toString(v)) == 0) {
      out = v;
      return true;
    }
  }
  return false;
}

}  // namespace selftouch::control
