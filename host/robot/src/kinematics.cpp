#include "selftouch/robot/kinematics.hpp"

#include <cmath>

namespace selftouch::robot {
namespace {

// Standard DH link transform Rz(θ)·Tz(d)·Tx(a)·Rx(α), written out (no generic 4×4 products).
inline void dhLink(const ArmModel& model, int i, double q, Eigen::Isometry3d& T) {
  const DhParameters& p = model.dh(i);
  const double theta = q + p.theta_offset_rad;
  const double ct = std::cos(theta);
  const double st = std::sin(theta);
  const double ca = model.cosAlpha(i);
  const double sa = model.sinAlpha(i);
  auto& m = T.matrix();
  m(0, 0) = ct;
  m(0, 1) = -st * ca;
  m(0, 2) = st * sa;
  m(0, 3) = p.a_m * ct;
  m(1, 0) = st;
  m(1, 1) = ct * ca;
  m(1, 2) = -ct * sa;
  m(1, 3) = p.a_m * st;
  m(2, 0) = 0.0;
  m(2, 1) = sa;
  m(2, 2) = ca;
  m(2, 3) = p.d_m;
  m(3, 0) = 0.0;
  m(3, 1) = 0.0;
  m(3, 2) = 0.0;
  m(3, 3) = 1.0;
}

}  // namespace

void forwardKinematics(const ArmModel& model, ArmData& data, const JointVector& q_rad) {
  data.q_rad = q_rad;
  data.X_base_link[0].setIdentity();
  Eigen::Isometry3d T;
  for (int i = 0; i < kNumJoints; ++i) {
    dhLink(model, i, q_rad(i), T);
    const auto k = static_cast<std::size_t>(i);
    data.X_base_link[k + 1] = data.X_base_link[k] * T;
  }
  data.X_base_flange = data.X_base_link[kNumJoints];
  data.X_base_tool = data.X_base_flange * model.X_flange_tool();
}

void computeJacobians(const ArmModel& /*model*/, ArmData& data) {
  // Standard DH: joint i+1 rotates about z of frame i. Column i = [z_i × (p_e − p_i); z_i].
  const Eigen::Vector3d p_flange = data.X_base_flange.translation();
  const Eigen::Vector3d p_tool = data.X_base_tool.translation();
  for (int i = 0; i < kNumJoints; ++i) {
    const Eigen::Isometry3d& X = data.X_base_link[static_cast<std::size_t>(i)];
    const Eigen::Vector3d z = X.linear().col(2);
    const Eigen::Vector3d p = X.translation();
    data.J_base_flange.col(i).head<3>() = z.cross(p_flange - p);
    data.J_base_flange.col(i).tail<3>() = z;
    data.J_base_tool.col(i).head<3>() = z.cross(p_tool - p);
    data.J_base_tool.col(i).tail<3>() = z;
  }
}

Eigen::Isometry3d toolPose(const ArmModel& model, const JointVector& q_rad) {
  return flangePose(model, q_rad) * model.X_flange_tool();
}

Eigen::Isometry3d flangePose(const ArmModel& model, const JointVector& q_rad) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T;
  for (int i = 0; i < kNumJoints; ++i) {
    dhLink(model, i, q_rad(i), T);
    X = X * T;
  }
  return X;
}

}  // namespace selftouch::robot
