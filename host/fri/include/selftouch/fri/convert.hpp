// Conversions between the FRI wire conventions and the robot layer's (types.hpp):
//   frames      3×4 row-major [R | p] (float)      ↔ Eigen::Isometry3d
//   wrenches    [Fx Fy Fz Tz Ty Tx]                 ↔ [f; τ] = [Fx Fy Fz Tx Ty Tz]
//   Jacobians   6×7 row-major, rows [X Y Z RZ RY RX] ↔ rows [vx vy vz ωx ωy ωz]
//   joints      float[7]                            ↔ JointVector
// All inline, allocation-free.
#pragma once

#include <array>

#include "selftouch/fri/protocol.hpp"
#include "selftouch/robot/types.hpp"

namespace selftouch::fri {

inline robot::JointVector toJointVector(const std::array<float, kJoints>& a) {
  robot::JointVector v;
  for (int i = 0; i < kJoints; ++i) v(i) = static_cast<double>(a[static_cast<std::size_t>(i)]);
  return v;
}

inline void fromJointVector(const robot::JointVector& v, std::array<float, kJoints>& a) {
  for (int i = 0; i < kJoints; ++i) a[static_cast<std::size_t>(i)] = static_cast<float>(v(i));
}

inline Eigen::Isometry3d toPose(const std::array<float, kCartFrameDim>& f) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c)
      X.linear()(r, c) = static_cast<double>(f[static_cast<std::size_t>(4 * r + c)]);
    X.translation()(r) = static_cast<double>(f[static_cast<std::size_t>(4 * r + 3)]);
  }
  return X;
}

inline void fromPose(const Eigen::Isometry3d& X, std::array<float, kCartFrameDim>& f) {
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) f[static_cast<std::size_t>(4 * r + c)] = static_cast<float>(X.linear()(r, c));
    f[static_cast<std::size_t>(4 * r + 3)] = static_cast<float>(X.translation()(r));
  }
}

/// KRC row index (X Y Z RZ RY RX) of our row i (vx vy vz ωx ωy ωz): rows 3 and 5 swap.
constexpr int krcRow(int i) { return i == 3 ? 5 : (i == 5 ? 3 : i); }

inline robot::Wrench toWrench(const std::array<float, kCartVec>& ft) {
  robot::Wrench F;
  for (int i = 0; i < 6; ++i) F(i) = static_cast<double>(ft[static_cast<std::size_t>(krcRow(i))]);
  return F;
}

inline void fromWrench(const robot::Wrench& F, std::array<float, kCartVec>& ft) {
  for (int i = 0; i < 6; ++i) ft[static_cast<std::size_t>(krcRow(i))] = static_cast<float>(F(i));
}

inline robot::Jacobian toJacobian(const std::array<float, kCartVec * kJoints>& j) {
  robot::Jacobian J;
  for (int r = 0; r < 6; ++r) {
    for (int c = 0; c < kJoints; ++c)
      J(r, c) = static_cast<double>(j[static_cast<std::size_t>(krcRow(r) * kJoints + c)]);
  }
  return J;
}

inline void fromJacobian(const robot::Jacobian& J, std::array<float, kCartVec * kJoints>& j) {
  for (int r = 0; r < 6; ++r) {
    for (int c = 0; c < kJoints; ++c)
      j[static_cast<std::size_t>(krcRow(r) * kJoints + c)] = static_cast<float>(J(r, c));
  }
}

}  // namespace selftouch::fri
