#include "selftouch/robot/impedance_arm.hpp"

#include <cmath>
#include <limits>

namespace selftouch::robot {
namespace {

// Exact solution over dt of  x'' + 2σ x' + ω² x = 0  (x = q − q_eq) for ω² > 0, and of
// v' = −c v + a for ω² = 0 (x = q). Every transcendental factor depends only on (ω², σ, dt), so
// makePropagator() runs once per dt and parameter change and propagate() is plain arithmetic (the
// same operations in the same order as a direct evaluation).
ImpedanceArm::JointPropagator makePropagator(double omega2, double sigma, double dt) {
  using Kind = ImpedanceArm::JointPropagator::Kind;
  ImpedanceArm::JointPropagator p;
  p.dt = dt;
  p.sigma = sigma;
  p.omega2 = omega2;
  if (omega2 <= 0.0) {
    p.c = 2.0 * sigma;
    if (p.c > 1e-12) {
      p.kind = Kind::kFreeDamped;
      p.e = std::exp(-p.c * dt);
    } else {
      p.kind = Kind::kFree;
    }
    return p;
  }
  p.omega = std::sqrt(omega2);
  const double zeta = sigma / p.omega;
  p.e = std::exp(-sigma * dt);
  if (zeta < 1.0 - 1e-6) {
    p.kind = Kind::kUnderdamped;
    p.wd = p.omega * std::sqrt(1.0 - zeta * zeta);
    p.cos_wd_dt = std::cos(p.wd * dt);
    p.sin_wd_dt = std::sin(p.wd * dt);
  } else if (zeta <= 1.0 + 1e-6) {
    p.kind = Kind::kCritical;
  } else {
    p.kind = Kind::kOverdamped;
    const double root = std::sqrt(sigma * sigma - omega2);
    p.r1 = -sigma + root;
    p.r2 = -sigma - root;
    p.e1 = std::exp(p.r1 * dt);
    p.e2 = std::exp(p.r2 * dt);
  }
  return p;
}

void propagate(const ImpedanceArm::JointPropagator& p, double accel_free, double& x, double& v) {
  using Kind = ImpedanceArm::JointPropagator::Kind;
  const double x0 = x;
  const double v0 = v;
  const double dt = p.dt;
  switch (p.kind) {
    case Kind::kFreeDamped: {
      const double v_inf = accel_free / p.c;
      v = v_inf + (v0 - v_inf) * p.e;
      x = x0 + v_inf * dt + (v0 - v_inf) * (1.0 - p.e) / p.c;
      return;
    }
    case Kind::kFree:
      v = v0 + accel_free * dt;
      x = x0 + v0 * dt + 0.5 * accel_free * dt * dt;
      return;
    case Kind::kUnderdamped:
      x = p.e * (x0 * p.cos_wd_dt + (v0 + p.sigma * x0) / p.wd * p.sin_wd_dt);
      v = p.e * (v0 * p.cos_wd_dt - (p.sigma * v0 + p.omega2 * x0) / p.wd * p.sin_wd_dt);
      return;
    case Kind::kCritical: {
      const double k = v0 + p.omega * x0;
      x = (x0 + k * dt) * p.e;
      v = (v0 - p.omega * k * dt) * p.e;
      return;
    }
    case Kind::kOverdamped: {
      const double a = (v0 - p.r2 * x0) / (p.r1 - p.r2);
      const double b = x0 - a;
      x = a * p.e1 + b * p.e2;
      v = p.r1 * a * p.e1 + p.r2 * b * p.e2;
      return;
    }
  }
}

void validate(const ImpedanceParams& p) {
  for (int i = 0; i < kNumJoints; ++i) {
    const std::string j = " (joint " + std::to_string(i + 1) + ")";
    if (!std::isfinite(p.stiffness_Nm_per_rad(i)) || p.stiffness_Nm_per_rad(i) < 0.0) {
      throw host::Error("impedance arm: stiffness must be finite and >= 0" + j);
    }
    if (!std::isfinite(p.damping_ratio(i)) || p.damping_ratio(i) < 0.0) {
      throw host::Error("impedance arm: damping ratio must be finite and >= 0" + j);
    }
    if (!std::isfinite(p.inertia_kgm2(i)) || !(p.inertia_kgm2(i) > 0.0)) {
      throw host::Error("impedance arm: inertia must be finite and > 0" + j);
    }
  }
}

std::string key(const std::string& section, const char* name) {
  return section.empty() ? std::string(name) : section + "." + name;
}

void readOneOrSeven(const host::Config& cfg, const std::string& k, JointVector& out) {
  const auto v = cfg.findDoubles(k);
  if (!v) return;
  if (v->size() == 1) {
    out.setConstant((*v)[0]);
  } else if (v->size() == static_cast<std::size_t>(kNumJoints)) {
    for (int i = 0; i < kNumJoints; ++i) out(i) = (*v)[static_cast<std::size_t>(i)];
  } else {
    throw host::ConfigError(cfg.origin(), 0, k, "expected 1 or 7 numbers, got " + std::to_string(v->size()));
  }
}

}  // namespace

std::set<std::string> impedanceParamKeys(const std::string& section) {
  return {key(section, "stiffness_Nm_per_rad"), key(section, "damping_ratio"), key(section, "inertia_kgm2")};
}

ImpedanceParams loadImpedanceParams(const host::Config& cfg, const std::string& section) {
  ImpedanceParams p;
  readOneOrSeven(cfg, key(section, "stiffness_Nm_per_rad"), p.stiffness_Nm_per_rad);
  readOneOrSeven(cfg, key(section, "damping_ratio"), p.damping_ratio);
  readOneOrSeven(cfg, key(section, "inertia_kgm2"), p.inertia_kgm2);
  try {
    validate(p);
  } catch (const host::Error& e) {
    throw host::ConfigError(cfg.origin(), 0, section, e.what());
  }
  return p;
}

ImpedanceArm::ImpedanceArm(const ArmModel& model, const ImpedanceParams& params, const JointVector& q0_rad)
    : model_(model), params_(params) {
  validate(params_);
  reset(q0_rad);
}

void ImpedanceArm::reset(const JointVector& q0_rad, const JointVector& qd0_radps) {
  q_ = model_.clampToLimits(q0_rad.allFinite() ? q0_rad : JointVector::Zero());
  qd_ = qd0_radps.allFinite() ? qd0_radps : JointVector::Zero();
  q_cmd_ = q_;
  tau_ext_.setZero();
  tau_add_.setZero();
  time_s_ = 0.0;
  limit_hits_ = 0;
  computeKinematics(model_, data_, q_);
}

bool ImpedanceArm::step(double dt_s, const JointVector& q_cmd_rad, const JointVector& tau_ext_Nm,
                        const JointVector& tau_add_Nm) {
  if (!std::isfinite(dt_s) || dt_s < 0.0 || !q_cmd_rad.allFinite() || !tau_ext_Nm.allFinite() ||
      !tau_add_Nm.allFinite()) {
    return false;
  }
  q_cmd_ = q_cmd_rad;
  tau_ext_ = tau_ext_Nm;
  tau_add_ = tau_add_Nm;
  if (!(dt_s == propagator_dt_s_)) {  // first step, a new dt or new parameters (NaN)
    for (int j = 0; j < kNumJoints; ++j) {
      const double K = params_.stiffness_Nm_per_rad(j);
      const double M = params_.inertia_kgm2(j);
      const double D = 2.0 * params_.damping_ratio(j) * std::sqrt(K * M);
      propagators_[static_cast<std::size_t>(j)] = makePropagator(K / M, 0.5 * D / M, dt_s);
    }
    propagator_dt_s_ = dt_s;
  }
  for (int j = 0; j < kNumJoints; ++j) {
    const double K = params_.stiffness_Nm_per_rad(j);
    const double M = params_.inertia_kgm2(j);
    const double tau = tau_ext_(j) + tau_add_(j);
    double x = 0.0;
    double q_eq = 0.0;
    if (K > 0.0) {
      q_eq = q_cmd_(j) + tau / K;  // equilibrium of spring + constant torque
      x = q_(j) - q_eq;
    } else {
      x = q_(j);
    }
    double v = qd_(j);
    propagate(propagators_[static_cast<std::size_t>(j)], K > 0.0 ? 0.0 : tau / M, x, v);
    q_(j) = (K > 0.0) ? x + q_eq : x;
    qd_(j) = v;
    if (q_(j) > model_.qMax()(j) || q_(j) < model_.qMin()(j)) {
      q_(j) = std::min(std::max(q_(j), model_.qMin()(j)), model_.qMax()(j));
      qd_(j) = 0.0;
      ++limit_hits_;
    }
  }
  time_s_ += dt_s;
  computeKinematics(model_, data_, q_);
  return true;
}

bool ImpedanceArm::stepWithToolWrench(double dt_s, const JointVector& q_cmd_rad, const Wrench& F_base_tool,
                                      const JointVector& tau_add_Nm) {
  if (!F_base_tool.allFinite()) return false;
  return step(dt_s, q_cmd_rad, jointTorqueFromWrench(data_.J_base_tool, F_base_tool), tau_add_Nm);
}

void ImpedanceArm::setStiffness(const JointVector& stiffness_Nm_per_rad) {
  for (int j = 0; j < kNumJoints; ++j) {
    const double k = stiffness_Nm_per_rad(j);
    if (std::isfinite(k) && k >= 0.0 && k != params_.stiffness_Nm_per_rad(j)) {
      params_.stiffness_Nm_per_rad(j) = k;
      propagator_dt_s_ = std::numeric_limits<double>::quiet_NaN();  // FRI sends it every cycle
    }
  }
}

void ImpedanceArm::setDampingRatio(const JointVector& damping_ratio) {
  for (int j = 0; j < kNumJoints; ++j) {
    const double d = damping_ratio(j);
    if (std::isfinite(d) && d >= 0.0 && d != params_.damping_ratio(j)) {
      params_.damping_ratio(j) = d;
      propagator_dt_s_ = std::numeric_limits<double>::quiet_NaN();
    }
  }
}

JointVector ImpedanceArm::dampingCoefficients() const {
  return 2.0 * params_.damping_ratio.cwiseProduct(
                   (params_.stiffness_Nm_per_rad.cwiseProduct(params_.inertia_kgm2)).cwiseSqrt());
}

JointVector ImpedanceArm::tauController() const {
  return params_.stiffness_Nm_per_rad.cwiseProduct(q_cmd_ - q_) - dampingCoefficients().cwiseProduct(qd_) +
         tau_add_;
}

}  // namespace selftouch::robot
