#include "selftouch/control/trajectory.hpp"

#include <cmath>
#include <cstring>
#include <numbers>

namespace selftouch::control {
namespace {

Eigen::Vector3d axisVector(MotionAxis a) {
  switch (a) {
    case MotionAxis::kTx:
    case MotionAxis::kRx:
      return Eigen::Vector3d::UnitX();
    case MotionAxis::kTy:
    case MotionAxis::kRy:
      return Eigen::Vector3d::UnitY();
    case MotionAxis::kTz:
    case MotionAxis::kRz:
      return Eigen::Vector3d::UnitZ();
  }
  return Eigen::Vector3d::UnitX();
}

bool isRotation(MotionAxis a) { return a == MotionAxis::kRx || a == MotionAxis::kRy || a == MotionAxis::kRz; }

Eigen::Isometry3d offset(MotionAxis a, double d) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  if (isRotation(a)) {
    X.linear() = Eigen::AngleAxisd(d, axisVector(a)).toRotationMatrix();
  } else {
    X.translation() = d * axisVector(a);
  }
  return X;
}

}  // namespace

const char* toString(MotionAxis a) {
  switch (a) {
    case MotionAxis::kTx:
      return "x";
    case MotionAxis::kTy:
      return "y";
    case MotionAxis::kTz:
      return "z";
    case MotionAxis::kRx:
      return "rx";
    case MotionAxis::kRy:
      return "ry";
    case MotionAxis::kRz:
      return "rz";
  }
  return "?";
}

bool parseMotionAxis(const char* text, MotionAxis& out) {
  for (MotionAxis a : {MotionAxis::kTx, MotionAxis::kTy, MotionAxis::kTz, MotionAxis::kRx, MotionAxis::kRy,
                       MotionAxis::kRz}) {
    if (std::strcmp(text, toString(a)) == 0) {
      out = a;
      return true;
    }
  }
  return false;
}

bool PalmTrajectory::add(MotionAxis axis, double amount, double peak_speed, double pause_s,
                         int motion_index) {
  if (count_ >= kMaxSegments || !(peak_speed > 0.0) || !(pause_s >= 0.0) || !std::isfinite(amount))
    return false;
  Segment& s = segments_[static_cast<std::size_t>(count_++)];
  s.axis = axis;
  s.amount = amount;
  s.duration_s = 2.0 * std::abs(amount) / peak_speed;
  s.pause_s = pause_s;
  s.motion_index = motion_index;
  return true;
}

bool PalmTrajectory::addRoundTrip(MotionAxis axis, double amount, double peak_speed, double pause_s) {
  const int index = motionCount();
  if (count_ + 2 > kMaxSegments) return false;
  return add(axis, amount, peak_speed, pause_s, index) && add(axis, -amount, peak_speed, pause_s, index);
}

double PalmTrajectory::duration() const {
  double t = 0.0;
  for (int i = 0; i < count_; ++i)
    t += segments_[static_cast<std::size_t>(i)].duration_s + segments_[static_cast<std::size_t>(i)].pause_s;
  return t;
}

int PalmTrajectory::motionCount() const {
  int n = 0;
  for (int i = 0; i < count_; ++i) n = std::max(n, segments_[static_cast<std::size_t>(i)].motion_index + 1);
  return n;
}

double PalmTrajectory::segmentStart(int i) const {
  double t = 0.0;
  for (int k = 0; k < i && k < count_; ++k)
    t += segments_[static_cast<std::size_t>(k)].duration_s + segments_[static_cast<std::size_t>(k)].pause_s;
  return t;
}

TrajectorySample PalmTrajectory::sample(double t_s) const {
  TrajectorySample out;
  if (t_s < 0.0) return out;
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  double t0 = 0.0;
  for (int i = 0; i < count_; ++i) {
    const Segment& s = segments_[static_cast<std::size_t>(i)];
    const double T = s.duration_s;
    if (t_s < t0 + T + s.pause_s) {
      out.segment = i;
      out.motion_index = s.motion_index;
      const double tau = t_s - t0;
      double d = s.amount;
      double dd = 0.0;
      if (tau < T) {
        const double phase = 2.0 * std::numbers::pi * tau / T;
        d = s.amount * (tau / T - std::sin(phase) / (2.0 * std::numbers::pi));
        dd = (s.amount / T) * (1.0 - std::cos(phase));
        out.moving = true;
      }
      // Segment motion is about/along the axes of s0 applied after the accumulated offset X, i.e.
      // in the current sensor frame s: X_s0_s = X · offset(d); its velocity in s0 coordinates.
      out.X_s0_s = X * offset(s.axis, d);
      const Eigen::Vector3d u = X.linear() * axisVector(s.axis);
      if (isRotation(s.axis)) {
        out.V_s0.tail<3>() = dd * u;  // rotation about s's origin: the origin does not move
      } else {
        out.V_s0.head<3>() = dd * u;
      }
      return out;
    }
    X = X * offset(s.axis, s.amount);
    t0 += T + s.pause_s;
  }
  out.X_s0_s = X;
  out.finished = true;
  return out;
}

}  // namespace selftouch::control
