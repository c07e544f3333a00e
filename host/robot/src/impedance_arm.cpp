#include "selftouch/robot/impedance_arm.hpp"

#include <cmath>

namespace selftouch::robot {
namespace {

// Exact solution over dt of  x'' + 2σ x' + ω² x = 0  (x = q − q_eq) for ω² > 0, and of
// v' = −c v + a for ω² = 0. Returns the new (x, v).
void integrateJoint(double omega2, double sigma, double accel_free, double dt, double& x, double& v) {
  const double x0 = x;
  const double v0 = v;
  if (omega2 <= 0.0) {
    // No spring: first-order velocity dynamics with constant acceleration input accel_free.
    const double c = 2.0 * sigma;
    if (c > 1e-12) {
      const double v_inf = accel_free / c;
      const double e = std::exp(-c * dt);
      v = v_inf + (v0 - v_inf) * e;
      x = x0 + v_inf * dt + (v0 - v_inf) * (1.0 - e) / c;
    } else {
      v = v0 + accel_free * dt;
      x = x0 + v0 * dt + 0.5 * accel_free * dt * dt;
    }
    return;
  }
  const double omega = std::sqrt(omega2);
  const double zeta = sigma / omega;
  const double e = std::exp(-sigma * dt);
  if (zeta < 1.0 - 1e-6) {
    const double wd = omega * std::sqrt(1.0 - zeta * zeta);
    const double c = std::cos(wd * dt);
    const double s = std::sin(wd * dt);
    x = e * (x0 * c + (v0 + sigma * x0) / wd * s);
    v = e * (v0 * c - (sigma * v0 + omega2 * x0) / wd * s);
  } else if (zeta <= 1.0 + 1e-6) {
    const double k = v0 + omega * x0;
    x = (x0 + k * dt) * e;
    v = (v0 - omega * k * dt) * e;
  } else {
    const double root = std::sqrt(sigma * sigma - omega2);
    const double r1 = -sigma + root;
    const double r2 = -sigma - root;
    const double a = (v0 - r2 * x0) / (r1 - r2);
    const double b = x0 - a;
    const double e1 = std::exp(r1 * dt);
    const double e2 = std::exp(r2 * dt);
    x = a * e1 + b * e2;
    v = r1 * a * e1 + r2 * b * e2;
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
  for (int j = 0; j < kNumJoints; ++j) {
    const double K = params_.stiffness_Nm_per_rad(j);
    const double M = params_.inertia_kgm2(j);
    const double D = 2.0 * params_.damping_ratio(j) * std::sqrt(K * M);
    const double tau = tau_ext_(j) + tau_add_(j);
    const double omega2 = K / M;
    const double sigma = 0.5 * D / M;
    double x = 0.0;
    double q_eq = 0.0;
    if (K > 0.0) {
      q_eq = q_cmd_(j) + tau / K;  // equilibrium of spring + constant torque
      x = q_(j) - q_eq;
    } else {
      x = q_(j);
    }
    double v = qd_(j);
    integrateJoint(omega2, sigma, K > 0.0 ? 0.0 : tau / M, dt_s, x, v);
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
    if (std::isfinite(k) && k >= 0.0) params_.stiffness_Nm_per_rad(j) = k;
  }
}

void ImpedanceArm::setDampingRatio(const JointVector& damping_ratio) {
  for (int j = 0; j < kNumJoints; ++j) {
    const double d = damping_ratio(j);
    if (std::isfinite(d) && d >= 0.0) params_.damping_ratio(j) = d;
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
