#pragma once

#include <random>

#include "selftouch/robot/arm_model.hpp"

namespace selftouch::robot::testing {

/// A uniformly random configuration inside the limits, `margin_rad` away from them.
inline JointVector randomConfiguration(const ArmModel& model, std::mt19937& rng, double margin_rad = 0.0) {
  JointVector q;
  for (int i = 0; i < kNumJoints; ++i) {
    std::uniform_real_distribution<double> u(model.qMin()(i) + margin_rad, model.qMax()(i) - margin_rad);
    q(i) = u(rng);
  }
  return q;
}

}  // namespace selftouch::robot::testing
