// The command guard: every joint command passes it before it is sent to a KRC (STYLE.md, Errors).
// Pure and allocation-free; the FRI endpoint calls it on its answer path.
//
// A command is rejected when any of these holds (first failure reported):
//   kNonFinite      a NaN/Inf in position, additional torque, stiffness or damping;
//   kJointLimit     q outside [q_min + margin, q_max − margin] of the arm model;
//   kVelocityLimit  |q − q_prev| / dt > velocity_scale · qd_max (q_prev = the last position sent);
//   kStepLimit      |q − q_prev| > max_step_rad in one cycle, whatever the period;
//   kTorqueLimit    |addJntTrq| > max_add_torque_Nm;
//   kImpedanceRange stiffness outside [min, max] or damping ratio outside [0, max].
#pragma once

#include <cstdint>

#include "selftouch/host/config.hpp"
#include "selftouch/robot/arm_model.hpp"

namespace selftouch::fri {

enum class GuardError : std::uint8_t {
  kNone = 0,
  kNonFinite,
  kJointLimit,
  kVelocityLimit,
  kStepLimit,
  kTorqueLimit,
  kImpedanceRange,
};
const char* toString(GuardError e);

struct GuardConfig {
  double limit_margin_rad = 0.035;  // ≈ 2°: stay clear of the KRC's own software limits
  double velocity_scale = 1.0;      // of the model's qd_max
  double max_step_rad = 0.02;       // per cycle, any period
  double max_add_torque_Nm = 5.0;   // addJntTrq (KRC: interpolation errors reported above ~1 Nm when misused)
  double min_stiffness_Nm_per_rad = 0.01;
  double max_stiffness_Nm_per_rad = 5000.0;
  double max_damping_ratio = 1.0;
};

/// Keys under `section`: guard_limit_margin_deg, guard_velocity_scale, guard_max_step_deg,
/// guard_max_add_torque_Nm, guard_max_stiffness_Nm_per_rad, guard_max_damping_ratio.
GuardConfig loadGuardConfig(const host::Config& cfg, const std::string& section);
std::set<std::string> guardConfigKeys(const std::string& section);

/// What the control side hands over for one cycle (joint space; the FRI endpoint uses the fields
/// that the configured strategy needs: position → q only; joint impedance → all).
struct JointCommand {
  robot::JointVector q_rad = robot::JointVector::Zero();
  robot::JointVector add_torque_Nm = robot::JointVector::Zero();
  robot::JointVector stiffness_Nm_per_rad = robot::JointVector::Constant(1000.0);
  robot::JointVector damping_ratio = robot::JointVector::Constant(0.7);
};

struct GuardVerdict {
  GuardError error = GuardError::kNone;
  int joint = -1;      // the first offending joint (0-based), −1 if none
  double value = 0.0;  // the offending value (rad, rad/s, Nm, ...)
  double limit = 0.0;  // the limit it violated
  [[nodiscard]] bool ok() const { return error == GuardError::kNone; }
};

class CommandGuard {
 public:
  CommandGuard(const robot::ArmModel& model, const GuardConfig& config);
  /// Checks `cmd` against the last position sent, q_prev, for a cycle of dt_s seconds.
  [[nodiscard]] GuardVerdict check(const JointCommand& cmd, const robot::JointVector& q_prev_rad,
                                   double dt_s) const;
  [[nodiscard]] const GuardConfig& config() const { return config_; }

 private:
  robot::JointVector q_lo_;
  robot::JointVector q_hi_;
  robot::JointVector qd_max_;
  GuardConfig config_;
};

}  // namespace selftouch::fri
