// Open-loop palm trajectories (paper §IV-C, DESIGN.md §3 item 6): a sequence of segments, each a
// translation along or a rotation about one axis of the sensor frame s as it was at the start of the
// trajectory, with a smooth (raised-cosine) velocity profile:
//   d(t) = D · (t/T − sin(2πt/T)/(2π)),  ḋ(t) = (D/T)(1 − cos(2πt/T)),  peak ḋ = 2D/T,
// so velocity and acceleration are continuous and zero at both ends. Round trips are two segments.
// Evaluation is allocation-free (fixed capacity).
#pragma once

#include <array>
#include <cstdint>

#include "selftouch/control/types.hpp"

namespace selftouch::control {

enum class MotionAxis : std::uint8_t { kTx, kTy, kTz, kRx, kRy, kRz };

const char* toString(MotionAxis a);
bool parseMotionAxis(const char* text, MotionAxis& out);  // "x","y","z","rx","ry","rz"

struct Segment {
  MotionAxis axis = MotionAxis::kTx;
  double amount = 0.0;      // m (translations) or rad (rotations), signed
  double duration_s = 0.0;  // T; 0 = a pause of pause_s only
  double pause_s = 0.0;     // hold after the motion
  int motion_index = 0;     // which "motion direction" (round trip) the segment belongs to
};

struct TrajectorySample {
  Eigen::Isometry3d X_s0_s = Eigen::Isometry3d::Identity();  // offset from the start pose
  Twist V_s0 = Twist::Zero();  // velocity of s's origin and ω, in s0 coordinates
  int segment = -1;            // −1 before the start / after the end
  int motion_index = -1;
  bool moving = false;  // inside a segment's motion part (not a pause)
  bool finished = false;
};

class PalmTrajectory {
 public:
  static constexpr int kMaxSegments = 32;

  /// Appends a segment whose duration gives the requested peak speed: T = 2·|D| / peak.
  /// Returns false if full or the parameters are not positive.
  bool add(MotionAxis axis, double amount, double peak_speed, double pause_s, int motion_index);
  /// Appends a round trip +D then −D (one motion direction).
  bool addRoundTrip(MotionAxis axis, double amount, double peak_speed, double pause_s);
  void clear() { count_ = 0; }

  [[nodiscard]] int size() const { return count_; }
  [[nodiscard]] const Segment& segment(int i) const { return segments_[static_cast<std::size_t>(i)]; }
  [[nodiscard]] double duration() const;
  [[nodiscard]] int motionCount() const;
  /// Start time of segment i's motion (s from the trajectory start).
  [[nodiscard]] double segmentStart(int i) const;

  /// The pose offset and velocity at t seconds after the start (t < 0 → identity, at rest).
  [[nodiscard]] TrajectorySample sample(double t_s) const;

 private:
  std::array<Segment, kMaxSegments> segments_{};
  int count_ = 0;
};

}  // namespace selftouch::control
