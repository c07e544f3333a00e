#include "selftouch/sim/world.hpp"

#include <algorithm>
#include <cmath>

#include "selftouch/control/dls.hpp"

namespace selftouch::sim {

ImpedanceArmSim::ImpedanceArmSim(const control::ArmKinematics& kin, const ImpedanceParams& params,
                                 const Vector7d& q0)
    : kin_(kin), q_(q0), q_cmd_(q0) {
  stiffness_.setConstant(params.stiffness_Nm_rad);
  for (int i = 0; i < control::kArmDof; ++i) {
    damping_[i] = 2.0 * params.damping_ratio * std::sqrt(params.stiffness_Nm_rad * params.inertia_kgm2[i]);
    inv_inertia_[i] = 1.0 / params.inertia_kgm2[i];
  }
}

void ImpedanceArmSim::step(double dt_s, const Vector7d& tau_ext_Nm) {
  // Semi-implicit (symplectic) Euler with the damping treated implicitly: stable for the stiff
  // contact at the physics step used here.
  const Vector7d tau = stiffness_.cwiseProduct(q_cmd_ - q_) + tau_ext_Nm;
  const Vector7d denom = Vector7d::Ones() + dt_s * damping_.cwiseProduct(inv_inertia_);
  qd_ = (qd_ + dt_s * inv_inertia_.cwiseProduct(tau)).cwiseQuotient(denom);
  q_ += dt_s * qd_;
}

double FoamParams::depthAt(double force_N) const {
  if (force_N <= 0.0) return 0.0;
  return ref_depth_m * std::pow(force_N / ref_force_N, 1.0 / exponent);
}

World::World(const WorldConfig& config, const Vector7d& q_palm0, const Vector7d& q_finger0)
    : config_(config),
      palm_(config.palm_arm, config.palm_impedance, q_palm0),
      finger_(config.finger_arm, config.finger_impedance, q_finger0) {
  updateContact(0.0, false);
}

void World::setCommands(const Vector7d& q_palm_cmd, const Vector7d& q_finger_cmd) {
  palm_.setCommand(q_palm_cmd);
  finger_.setCommand(q_finger_cmd);
}

Eigen::Isometry3d World::X_g_s() const { return palm_.kinematics().forward(palm_.q()) * config_.X_pe_s; }

Eigen::Isometry3d World::X_g_fe() const {
  return config_.X_pb_fb_true * finger_.kinematics().forward(finger_.q());
}

void World::updateContact(double h, bool integrate) {
  Eigen::Isometry3d X_pb_pe;
  Matrix67d J_p;
  palm_.kinematics().forward(palm_.q(), X_pb_pe, J_p);
  Eigen::Isometry3d X_fb_fe;
  Matrix67d J_f;
  finger_.kinematics().forward(finger_.q(), X_fb_fe, J_f);
  const Eigen::Isometry3d X_g_s = X_pb_pe * config_.X_pe_s;
  const Eigen::Isometry3d X_g_fe = config_.X_pb_fb_true * X_fb_fe;
  const Eigen::Vector3d p_fe_centre(0.0, 0.0, config_.stick_length_m - config_.tip_radius_m);
  const Eigen::Vector3d p_g_centre = X_g_fe * p_fe_centre;
  const Eigen::Vector3d p_s_centre = X_g_s.inverse() * p_g_centre;
  const double depth = config_.tip_radius_m - p_s_centre.z();

  contact_ = ContactTruth{};
  contact_.p_s_contact_m = p_s_centre.head<2>();
  tau_palm_.setZero();
  tau_finger_.setZero();
  const double rate = h > 0.0 ? (depth - prev_penetration_m_) / h : 0.0;
  prev_penetration_m_ = depth;
  if (depth <= 0.0) return;

  const FoamParams& foam = config_.foam;
  double fn = foam.ref_force_N * std::pow(depth / foam.ref_depth_m, foam.exponent) + foam.damping_Ns_m * rate;
  fn = std::max(0.0, fn);
  const Eigen::Vector3d n_g = X_g_s.linear().col(2);
  const Eigen::Vector3d p_g_contact = X_g_s * Eigen::Vector3d(p_s_centre.x(), p_s_centre.y(), 0.0);

  // Relative tangential velocity of the tip over the palm surface (friction).
  const Matrix67d J_f_tip_fb = control::shiftJacobian(J_f, X_fb_fe.translation(), X_fb_fe * p_fe_centre);
  const Eigen::Vector3d v_g_tip = config_.X_pb_fb_true.linear() * (J_f_tip_fb.topRows<3>() * finger_.qd());
  const Matrix67d J_p_contact = control::shiftJacobian(J_p, X_pb_pe.translation(), p_g_contact);
  const Eigen::Vector3d v_g_palm = J_p_contact.topRows<3>() * palm_.qd();
  Eigen::Vector3d v_rel = v_g_tip - v_g_palm;
  v_rel -= n_g * n_g.dot(v_rel);
  const double speed = v_rel.norm();
  const Eigen::Vector3d f_t =
      -foam.friction_mu * fn * v_rel / std::sqrt(speed * speed + foam.friction_v0_m_s * foam.friction_v0_m_s);

  const Eigen::Vector3d f_g_finger = fn * n_g + f_t;
  contact_.contact = true;
  contact_.penetration_m = depth;
  contact_.force_N = fn;
  contact_.f_g_finger_N = f_g_finger;
  const Eigen::Vector3d f_fb_finger = config_.X_pb_fb_true.linear().transpose() * f_g_finger;
  tau_finger_ = J_f_tip_fb.topRows<3>().transpose() * f_fb_finger;
  tau_palm_ = J_p_contact.topRows<3>().transpose() * (-f_g_finger);
  (void)integrate;
}

void World::physicsStep(double h) {
  updateContact(h, true);
  palm_.step(h, tau_palm_);
  finger_.step(h, tau_finger_);
  t_s_ += h;
}

void World::advance(double dt_s) {
  if (dt_s <= 0.0) return;
  const int n = std::max(1, static_cast<int>(std::ceil(dt_s / config_.max_physics_step_s - 1e-9)));
  const double h = dt_s / n;
  for (int i = 0; i < n; ++i) physicsStep(h);
  updateContact(0.0, false);
  prev_penetration_m_ = contact_.penetration_m > 0.0 ? contact_.penetration_m : prev_penetration_m_;
}

bool solveFlangePose(const control::ArmKinematics& arm, const Eigen::Isometry3d& X_b_e_target, Vector7d& q) {
  control::DlsParams p;
  p.damping = 0.02;
  p.null_gain_per_s = 0.0;
  p.velocity_fraction = 1e9;  // no velocity limit in this offline solve
  p.limit_margin_rad = 0.1;
  for (int it = 0; it < 2000; ++it) {
    Eigen::Isometry3d X;
    Matrix67d J;
    arm.forward(q, X, J);
    Twist e;
    e.head<3>() = X_b_e_target.translation() - X.translation();
    e.tail<3>() = control::logSO3(X_b_e_target.linear() * X.linear().transpose());
    if (e.head<3>().norm() < 1e-10 && e.tail<3>().norm() < 1e-10) return true;
    const double step = 0.5;
    q += control::resolveDls(J, e * step, q, q, arm, p, 1.0).qd_rad_s;
  }
  return false;
}

}  // namespace selftouch::sim
