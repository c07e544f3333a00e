// The closed-loop self-touch world (DESIGN.md §5 "Closed-loop simulator"): two LWR arms in joint
// impedance, a rigid finger stick with a hemispherical tip held by one, the tactile array on the
// other's flange, and contact mechanics of the tip pressing the sensor foam.
//
// Ground truth lives here: the TRUE base transform X_pb_fb (the controller only sees the nominal
// one, wrong by ≈ 1 cm and ≈ 1°), the true contact point and force. Time is advanced in lockstep
// by the runner (scenario.hpp); nothing here sleeps or reads a clock.
#pragma once

#include "selftouch/control/arm_kinematics.hpp"
#include "selftouch/control/types.hpp"

namespace selftouch::sim {

using control::Matrix67d;
using control::Twist;
using control::Vector7d;

/// A joint-impedance arm (KRC joint impedance mode): per joint
///   I q̈ = K (q_cmd − q) − D q̇ + τ_ext,  D = 2 ζ √(K I)
/// (gravity compensated by the KRC), integrated semi-implicitly.
struct ImpedanceParams {
  double stiffness_Nm_rad = 1000.0;  // paper §IV: 1000 Nm/rad
  double damping_ratio = 0.7;        // paper §IV: 0.7
  Vector7d inertia_kgm2 = (Vector7d() << 2.0, 2.0, 1.0, 0.8, 0.3, 0.1, 0.05).finished();
};

class ImpedanceArmSim {
 public:
  ImpedanceArmSim(const control::ArmKinematics& kin, const ImpedanceParams& params, const Vector7d& q0);
  void setCommand(const Vector7d& q_cmd) { q_cmd_ = q_cmd; }
  void step(double dt_s, const Vector7d& tau_ext_Nm);
  [[nodiscard]] const Vector7d& q() const { return q_; }
  [[nodiscard]] const Vector7d& qd() const { return qd_; }
  [[nodiscard]] const Vector7d& qCmd() const { return q_cmd_; }
  [[nodiscard]] const control::ArmKinematics& kinematics() const { return kin_; }

 private:
  control::ArmKinematics kin_;
  Vector7d stiffness_;
  Vector7d damping_;
  Vector7d inv_inertia_;
  Vector7d q_;
  Vector7d qd_ = Vector7d::Zero();
  Vector7d q_cmd_;
};

/// Foam under a hemispherical tip: F_n = F_ref · (δ/δ_ref)^n + c·δ̇ (δ = penetration), Coulomb
/// friction smoothed over v0.
struct FoamParams {
  double ref_force_N = 1.0;
  double ref_depth_m = 0.5e-3;  // penetration at ref_force_N
  double exponent = 1.5;        // > 1: stiffening foam (Hertz-like contact)
  double damping_Ns_m = 20.0;
  double friction_mu = 0.2;
  double friction_v0_m_s = 1e-3;
  /// Penetration depth at a static force (the inverse of the static law), m.
  [[nodiscard]] double depthAt(double force_N) const;
};

struct WorldConfig {
  control::ArmKinematics palm_arm = control::ArmKinematics::lwr4();
  control::ArmKinematics finger_arm = control::ArmKinematics::lwr4();
  Eigen::Isometry3d X_pb_fb_true = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d X_pe_s = Eigen::Isometry3d::Identity();  // sensor surface on the palm flange
  double stick_length_m = 0.15;  // flange to the end of the tip, along the flange z axis
  double tip_radius_m = 1.0e-3;  // hemispherical tip (2 mm diameter default)
  ImpedanceParams palm_impedance{};
  ImpedanceParams finger_impedance{};
  FoamParams foam{};
  double max_physics_step_s = 1.0 / 3800.0;
};

/// Ground truth of the contact at the current instant.
struct ContactTruth {
  bool contact = false;
  double penetration_m = 0.0;
  double force_N = 0.0;                                     // normal force
  Eigen::Vector2d p_s_contact_m = Eigen::Vector2d::Zero();  // tip centre projected on the surface, frame s
  Eigen::Vector3d f_g_finger_N = Eigen::Vector3d::Zero();   // total force on the finger tip, frame g
};

class World {
 public:
  World(const WorldConfig& config, const Vector7d& q_palm0, const Vector7d& q_finger0);

  /// Advances the physics by dt (internally sub-stepped to max_physics_step_s).
  void advance(double dt_s);
  void setCommands(const Vector7d& q_palm_cmd, const Vector7d& q_finger_cmd);

  [[nodiscard]] const ImpedanceArmSim& palm() const { return palm_; }
  [[nodiscard]] const ImpedanceArmSim& finger() const { return finger_; }
  [[nodiscard]] const ContactTruth& contact() const { return contact_; }
  [[nodiscard]] const WorldConfig& config() const { return config_; }
  [[nodiscard]] double time() const { return t_s_; }

  /// True poses (ground truth, frame g = pb).
  [[nodiscard]] Eigen::Isometry3d X_g_s() const;
  [[nodiscard]] Eigen::Isometry3d X_g_fe() const;
  /// The end of the stick tip (the point that touches), in the finger flange frame.
  [[nodiscard]] Eigen::Vector3d p_fe_tipEnd() const { return {0.0, 0.0, config_.stick_length_m}; }

 private:
  void physicsStep(double h);
  void updateContact(double h, bool integrate);

  WorldConfig config_;
  ImpedanceArmSim palm_;
  ImpedanceArmSim finger_;
  ContactTruth contact_;
  double prev_penetration_m_ = 0.0;
  double t_s_ = 0.0;
  Vector7d tau_palm_ = Vector7d::Zero();
  Vector7d tau_finger_ = Vector7d::Zero();
};

/// Solves the flange pose X_b_e_target by iterated DLS from `seed` (set-up only, not real time).
/// Returns false if the residual stays above 1e-9 m / rad.
bool solveFlangePose(const control::ArmKinematics& arm, const Eigen::Isometry3d& X_b_e_target,
                     Vector7d& q_inout);

}  // namespace selftouch::sim
