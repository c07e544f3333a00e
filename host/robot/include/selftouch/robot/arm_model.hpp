// The kinematic model of one 7-DoF arm: standard Denavit–Hartenberg chain base → flange, a fixed
// flange → tool transform, and the joint limits. Immutable after construction (Pinocchio style:
// the model is shared, per-call scratch lives in ArmData, see kinematics.hpp).
//
// Built-in default: KUKA LWR 4+ (fri-lwr4.md §7): a_i = 0, d = 0.3105, 0, 0.4, 0, 0.39, 0, 0.078 m,
// α = +π/2, −π/2, −π/2, +π/2, +π/2, −π/2, 0, θ offsets 0 ("candle", straight up, at q = 0 with the
// flange at z = 1.1785 m). Limits: ±170° (A1, E1, A4, A6), ±120° (A2, A3, A5); speeds from the
// CentroEPiaggio MoveIt joint_limits.yaml (110, 110, 128, 128, 204, 184, 184 °/s); torques from its
// URDF (176, 176, 100, 100, 100, 38, 38 Nm).
//
// Frames: "base" is DH frame 0 (z along A1, origin at the robot's mounting flange); "flange" is DH
// frame 7; "tool" is X_flange_tool applied to the flange (the TCP, e.g. the finger tip or the sensor
// frame s).
#pragma once

#include <array>
#include <set>
#include <string>

#include "selftouch/host/config.hpp"
#include "selftouch/robot/types.hpp"

namespace selftouch::robot {

/// One standard DH row: T = Rz(θ + theta_offset) · Tz(d) · Tx(a) · Rx(α).
struct DhParameters {
  double a_m = 0.0;
  double d_m = 0.0;
  double alpha_rad = 0.0;
  double theta_offset_rad = 0.0;
};

/// Everything an ArmModel is built from; plain data, edit freely, then construct an ArmModel.
struct ArmModelSpec {
  std::string name = "lwr4";
  std::array<DhParameters, kNumJoints> dh{};
  Eigen::Isometry3d X_flange_tool = Eigen::Isometry3d::Identity();
  JointVector q_min_rad = JointVector::Zero();
  JointVector q_max_rad = JointVector::Zero();
  JointVector qd_max_radps = JointVector::Zero();
  JointVector tau_max_Nm = JointVector::Zero();
};

/// The KUKA LWR 4+ defaults described above (tool = flange).
ArmModelSpec lwr4Spec();

class ArmModel {
 public:
  /// Validates the spec (finite values, q_min < q_max, positive speeds and torques, orthonormal
  /// tool rotation); throws selftouch::host::Error naming the model and the bad field.
  explicit ArmModel(const ArmModelSpec& spec);
  /// The KUKA LWR 4+ default model.
  static ArmModel lwr4() { return ArmModel(lwr4Spec()); }

  [[nodiscard]] const ArmModelSpec& spec() const { return spec_; }
  [[nodiscard]] const std::string& name() const { return spec_.name; }
  [[nodiscard]] const DhParameters& dh(int joint) const { return spec_.dh[static_cast<std::size_t>(joint)]; }
  [[nodiscard]] double cosAlpha(int joint) const { return cos_alpha_[static_cast<std::size_t>(joint)]; }
  [[nodiscard]] double sinAlpha(int joint) const { return sin_alpha_[static_cast<std::size_t>(joint)]; }
  [[nodiscard]] const Eigen::Isometry3d& X_flange_tool() const { return spec_.X_flange_tool; }
  [[nodiscard]] const JointVector& qMin() const { return spec_.q_min_rad; }
  [[nodiscard]] const JointVector& qMax() const { return spec_.q_max_rad; }
  [[nodiscard]] const JointVector& qdMax() const { return spec_.qd_max_radps; }
  [[nodiscard]] const JointVector& tauMax() const { return spec_.tau_max_Nm; }

  /// True if every joint is within [q_min, q_max] (inclusive).
  [[nodiscard]] bool withinLimits(const JointVector& q_rad) const;
  /// q clamped joint-wise into [q_min, q_max].
  [[nodiscard]] JointVector clampToLimits(const JointVector& q_rad) const;

 private:
  ArmModelSpec spec_;
  std::array<double, kNumJoints> cos_alpha_{};
  std::array<double, kNumJoints> sin_alpha_{};
};

/// Loads a model from configuration section `section` (e.g. "palm.arm"); every key is optional and
/// defaults to the LWR 4+ value (docs/fri.md lists them):
///   name                 string
///   dh_a_m, dh_d_m       7 numbers each (m)
///   dh_alpha_deg         7 numbers (deg)
///   dh_theta_offset_deg  7 numbers (deg)
///   q_min_deg, q_max_deg 7 numbers (deg)
///   qd_max_degps         7 numbers (deg/s)
///   tau_max_Nm           7 numbers (Nm)
///   tool_xyz_m           3 numbers, flange → tool translation in the flange frame (m)
///   tool_rpy_deg         3 numbers, flange → tool rotation, R = Rz(yaw)·Ry(pitch)·Rx(roll) (deg)
/// Throws ConfigError naming the file, line and key.
ArmModel loadArmModel(const host::Config& cfg, const std::string& section);

/// The keys loadArmModel understands under `section` (for Config::requireKnown).
std::set<std::string> armModelKeys(const std::string& section);

}  // namespace selftouch::robot
