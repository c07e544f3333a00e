// The paper's Fig. 2 experiment and the force-linearity check, run firmware-in-the-loop: a probe
// moved across one taxel and across the whole array, frames through the real fw::Device, its USB
// stream decoded by the host wire decoder, errors against the simulator's ground truth.
// Shared by `selftouch fil sweep` and tests/fil. Host only.
#pragma once

#include <cstdint>
#include <vector>

#include "selftouch/fwsim/fil_rig.hpp"

namespace selftouch::fwsim {

struct SweepSpec {
  double tip_radius_mm = 1.0;   // the paper's 2 mm-diameter probe
  double force_n = 1.0;         // the paper's desired contact force
  double step_mm = 0.1;         // probe displacement per position
  int frames_per_position = 2;  // frames rendered at every position (independent noise)
  bool whole_array = true;      // the array sweeps besides the single-taxel one
  std::vector<double> linearity_forces_n = {0.1, 0.2, 0.4, 0.6, 0.8, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0};
  int linearity_frames = 16;
};

struct ErrorStats {
  double sum_sq = 0.0, max = 0.0;
  std::uint64_t n = 0;
  void add(double e) {
    sum_sq += e * e;
    if (e > max) max = e;
    ++n;
  }
  [[nodiscard]] double rms() const;
};

struct SweepResult {
  ErrorStats cop_mm;        // decoded (corrected) feature frames vs truth, all sweeps
  ErrorStats naive_mm;      // the plain Eq. 1 centroid on the same frames (uncorrected)
  ErrorStats taxel_cop_mm;  // the single-taxel sweep (Fig. 2) alone
  ErrorStats taxel_naive_mm;
  double force_linearity_r2 = 0.0;
  bool force_monotonic = false;
  double pressure_per_newton = 0.0;        // slope of the force fit, calibrated counts per N
  std::vector<double> linearity_pressure;  // mean decoded p per linearity force
  std::uint64_t frames = 0;
  std::uint64_t missing_contact = 0;  // sweep frames without a decoded contact
  std::uint64_t stream_gaps = 0;      // feature sequence gaps seen by the host
  /// Fig. 2 trace: probe x (mm, relative to the taxel centre), decoded COP and naive COP (mm, same).
  std::vector<double> trace_x_mm, trace_cop_mm, trace_naive_mm;
};

/// Runs the sweeps on `rig` (which should be calibrated and tared; the rig is left running).
SweepResult runSweep(FilRig& rig, const SweepSpec& spec = {});

}  // namespace selftouch::fwsim
