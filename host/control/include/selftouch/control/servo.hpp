// The terms of the composite self-touch controller (paper §II, DESIGN.md §3 items 2–5), each a
// small pure function on Eigen fixed-size types so that it can be checked against hand-computed
// twists. Frames: pc = palm contact frame (origin at the measured COP on the sensor surface, axes of
// the sensor frame s, z out of the surface), fc = finger contact frame (origin at the stick tip,
// z along the stick pointing back into the finger, i.e. parallel to the sensor normal when the
// stick is perpendicular), g = global frame (= pb).
//
// Every function here is allocation-free and real-time safe.
#pragma once

#include "selftouch/control/types.hpp"

namespace selftouch::control {

/// Gains of the tactile-servoing feedback (Eq. 3: V_pc^tact = P · J_s⁻¹ · K_P · Δf, plus the
/// integral term the paper names as the fix for its steady-state error).
struct TactileGains {
  double kp_cop_per_s = 6.0;           // m/s of tangential finger velocity per m of COP error
  double ki_cop_per_s2 = 0.0;          // integral gain on the COP error
  double kp_force_m_per_Ns = 0.01;     // m/s along the normal per N of force error
  double ki_force_m_per_Ns2 = 0.0;     // integral gain on the force error
  double max_speed_m_s = 0.03;         // the tactile twist's linear part is clamped to this norm
  double max_integral_cop_m_s = 0.01;  // |ki · ∫e| of the COP integral, per axis (anti-windup clamp)
  double max_integral_force_m_s = 0.005;
};

/// Tactile feature error Δf = desired − measured (frame s = orientation of pc).
struct FeatureError {
  Eigen::Vector2d cop_m = Eigen::Vector2d::Zero();  // c_des − c, m
  double force_N = 0.0;                             // f_des − f, N
  bool cop_valid = false;                           // no contact → no COP term (approach)
};

/// PI tactile servo with anti-windup (clamped integrator, conditional integration while the output
/// saturates). Holds the integrator state; `update` is real-time safe.
class TactileServo {
 public:
  explicit TactileServo(const TactileGains& gains = {}) : gains_(gains) {}
  void setGains(const TactileGains& gains) { gains_ = gains; }
  [[nodiscard]] const TactileGains& gains() const { return gains_; }
  void reset() {
    integral_cop_m_s_.setZero();
    integral_force_m_s_ = 0.0;
  }

  /// V_pc^tact: COP error → translation tangential to the sensor (x, y of pc), force error →
  /// translation along −z of pc (towards the palm when the force is too low); rotation zero (the
  /// block-diagonal P·J_s⁻¹ of Eq. 2). `integrate_cop` / `integrate_force` enable the I-terms.
  Twist update(const FeatureError& error, double dt_s, bool integrate_cop, bool integrate_force);

  [[nodiscard]] Eigen::Vector2d integralCop() const { return integral_cop_m_s_; }
  [[nodiscard]] double integralForce() const { return integral_force_m_s_; }

 private:
  TactileGains gains_;
  Eigen::Vector2d integral_cop_m_s_ = Eigen::Vector2d::Zero();  // ki·∫e, already in m/s
  double integral_force_m_s_ = 0.0;
};

/// Pure proportional part of Eq. 3 (no state): V_pc^tact = [kp_c·Δc_x, kp_c·Δc_y, −kp_f·Δf, 0, 0, 0].
Twist tactileTwistP(const FeatureError& error, const TactileGains& gains);

/// Orientation feedback (Eq. 5): exp(ω̂_fp) = R_pc⁻¹ · R_fc; returns the finger angular velocity in
/// pc, −k · ω_fp (roll about the normal with its own gain), as the twist [0; ω].
Twist orientationTwist(const Eigen::Matrix3d& R_g_pc, const Eigen::Matrix3d& R_g_fc, double k_per_s,
                       double k_roll_per_s);

/// Feed-forward (Eq. 4): the palm's spatial twist V_g^palm (referenced at g's origin; from
/// J_g(q_palm)·q̇_palm) expressed in the palm contact frame: Ad_{X_g_pc}⁻¹ · V_g^palm, i.e. the
/// velocity of the palm's material point under the contact and the palm's angular velocity, in pc.
Twist feedForwardTwist(const Twist& V_g_palm, const Eigen::Isometry3d& X_g_pc);

/// Flange twist [v_e; ω] in g (from J·q̇ with the flange as reference point) → spatial twist
/// referenced at g's origin.
inline Twist spatialFromPointTwist(const Twist& V_at_point, const Eigen::Vector3d& p_g_point) {
  return shiftTwist(V_at_point, -p_g_point);  // reference point: p_g_point → origin
}

enum class Variant : std::uint8_t {
  kFeedback,     // tactile servoing + orientation feedback
  kFeedForward,  // palm motion projection + orientation feedback (no tactile feedback)
  kComposite,    // all three
};

const char* toString(Variant v);
/// Parses "feedback" | "feedforward" | "composite"; false if unknown.
bool parseVariant(const char* text, Variant& out);

/// Superposition in pc and the adjoint to g: V_g = Ad_{X_g_pc} · (V_tact + V_ff + V_orient), with
/// the terms the variant excludes left out.
Twist compositeTwist(Variant variant, const Twist& V_pc_tact, const Twist& V_pc_ff, const Twist& V_pc_orient,
                     const Eigen::Isometry3d& X_g_pc);

}  // namespace selftouch::control
