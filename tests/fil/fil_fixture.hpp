// Shared set-up of the firmware-in-the-loop tests: one calibrated sensor per test binary.
#pragma once

#include "selftouch/fwsim/calibrator.hpp"
#include "selftouch/fwsim/fil_rig.hpp"

namespace selftouch::fil {

/// The calibration of the default simulated sensor (seed 1), computed once.
inline const fw::Calibration& defaultCalibration() {
  static const fw::Calibration cal = [] {
    fwsim::FrameSimulator sensor{fwsim::SensorParams{}};
    return fwsim::calibrate(sensor, fw::PipelineConfig{});
  }();
  return cal;
}

/// A started, calibrated rig whose power-on tare has completed (64 frames without contact).
inline fwsim::FilRigConfig calibratedConfig() {
  fwsim::FilRigConfig c;
  c.calibration = defaultCalibration();
  return c;
}

inline void settle(fwsim::FilRig& rig, int frames = 64) {
  for (int i = 0; i < frames; ++i) rig.stepNoContact();
}

inline double centreMm(int i) { return geometry::taxelCentreXUm(i) / 1000.0; }

}  // namespace selftouch::fil
