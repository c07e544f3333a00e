#include "selftouch/fri/guard.hpp"

#include <cmath>
#include <numbers>

namespace selftouch::fri {
namespace {
constexpr double kDeg = std::numbers::pi / 180.0;
std::string key(const std::string& section, const char* name) {
  return section.empty() ? std::string(name) : section + "." + name;
}
}  // namespace

const char* toString(GuardError e) {
  switch (e) {
    case GuardError::kNone:
      return "none";
    case GuardError::kNonFinite:
      return "non_finite";
    case GuardError::kJointLimit:
      return "joint_limit";
    case GuardError::kVelocityLimit:
      return "velocity_limit";
    case GuardError::kStepLimit:
      return "step_limit";
    case GuardError::kTorqueLimit:
      return "torque_limit";
    case GuardError::kImpedanceRange:
      return "impedance_range";
  }
  return "unknown";
}

std::set<std::string> guardConfigKeys(const std::string& section) {
  std::set<std::string> keys;
  for (const char* k :
       {"guard_limit_margin_deg", "guard_velocity_scale", "guard_max_step_deg", "guard_max_add_torque_Nm",
        "guard_max_stiffness_Nm_per_rad", "guard_max_damping_ratio"}) {
    keys.insert(key(section, k));
  }
  return keys;
}

GuardConfig loadGuardConfig(const host::Config& cfg, const std::string& section) {
  GuardConfig g;
  g.limit_margin_rad =
      cfg.getDouble(key(section, "guard_limit_margin_deg"), g.limit_margin_rad / kDeg, 0.0, 30.0) * kDeg;
  g.velocity_scale = cfg.getDouble(key(section, "guard_velocity_scale"), g.velocity_scale, 0.01, 1.0);
  g.max_step_rad =
      cfg.getDouble(key(section, "guard_max_step_deg"), g.max_step_rad / kDeg, 0.001, 10.0) * kDeg;
  g.max_add_torque_Nm =
      cfg.getDouble(key(section, "guard_max_add_torque_Nm"), g.max_add_torque_Nm, 0.0, 200.0);
  g.max_stiffness_Nm_per_rad =
      cfg.getDouble(key(section, "guard_max_stiffness_Nm_per_rad"), g.max_stiffness_Nm_per_rad, 0.01, 5000.0);
  g.max_damping_ratio = cfg.getDouble(key(section, "guard_max_damping_ratio"), g.max_damping_ratio, 0.0, 1.0);
  return g;
}

CommandGuard::CommandGuard(const robot::ArmModel& model, const GuardConfig& config) : config_(config) {
  q_lo_ = model.qMin().array() + config.limit_margin_rad;
  q_hi_ = model.qMax().array() - config.limit_margin_rad;
  qd_max_ = config.velocity_scale * model.qdMax();
}

GuardVerdict CommandGuard::check(const JointCommand& cmd, const robot::JointVector& q_prev_rad,
                                 double dt_s) const {
  auto fail = [](GuardError e, int j, double v, double lim) { return GuardVerdict{e, j, v, lim}; };
  for (int j = 0; j < robot::kNumJoints; ++j) {
    if (!std::isfinite(cmd.q_rad(j))) return fail(GuardError::kNonFinite, j, cmd.q_rad(j), 0.0);
    if (!std::isfinite(cmd.add_torque_Nm(j)))
      return fail(GuardError::kNonFinite, j, cmd.add_torque_Nm(j), 0.0);
    if (!std::isfinite(cmd.stiffness_Nm_per_rad(j)))
      return fail(GuardError::kNonFinite, j, cmd.stiffness_Nm_per_rad(j), 0.0);
    if (!std::isfinite(cmd.damping_ratio(j)))
      return fail(GuardError::kNonFinite, j, cmd.damping_ratio(j), 0.0);
  }
  for (int j = 0; j < robot::kNumJoints; ++j) {
    if (cmd.q_rad(j) < q_lo_(j)) return fail(GuardError::kJointLimit, j, cmd.q_rad(j), q_lo_(j));
    if (cmd.q_rad(j) > q_hi_(j)) return fail(GuardError::kJointLimit, j, cmd.q_rad(j), q_hi_(j));
  }
  for (int j = 0; j < robot::kNumJoints; ++j) {
    const double step = std::abs(cmd.q_rad(j) - q_prev_rad(j));
    if (step > config_.max_step_rad) return fail(GuardError::kStepLimit, j, step, config_.max_step_rad);
    if (dt_s > 0.0 && step / dt_s > qd_max_(j))
      return fail(GuardError::kVelocityLimit, j, step / dt_s, qd_max_(j));
  }
  for (int j = 0; j < robot::kNumJoints; ++j) {
    if (std::abs(cmd.add_torque_Nm(j)) > config_.max_add_torque_Nm) {
      return fail(GuardError::kTorqueLimit, j, cmd.add_torque_Nm(j), config_.max_add_torque_Nm);
    }
    const double k = cmd.stiffness_Nm_per_rad(j);
    if (k < config_.min_stiffness_Nm_per_rad || k > config_.max_stiffness_Nm_per_rad) {
      return fail(GuardError::kImpedanceRange, j, k,
                  k < config_.min_stiffness_Nm_per_rad ? config_.min_stiffness_Nm_per_rad
                                                       : config_.max_stiffness_Nm_per_rad);
    }
    const double d = cmd.damping_ratio(j);
    if (d < 0.0 || d > config_.max_damping_ratio)
      return fail(GuardError::kImpedanceRange, j, d, config_.max_damping_ratio);
  }
  return {};
}

}  // namespace selftouch::fri
