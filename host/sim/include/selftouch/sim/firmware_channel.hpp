// The real sensing path in the closed loop: the probe (true contact point and normal force) →
// fwsim::FrameSimulator (taxel frames at the scan rate, the paper's sensor: foam spread, electrode
// gaps, piezo-resistive response, crosstalk, noise, 12-bit ADC) → the REAL firmware core
// (fw::Device: baseline/tare, calibration, feature kernel, sub-taxel COP correction, USB stream
// scheduler) → the USB stream bytes → the host wire decoder (wire::StreamDecoder), all inside
// fwsim::FilRig. The decoded ContactFeatures are converted to SI: COP µm → m, pressure counts → N
// through a force table measured on the same rig (a host-side sensor calibration, like pressing a
// force gauge on the real array).
#pragma once

#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include "selftouch/fw/calibration.hpp"
#include "selftouch/fwsim/fil_rig.hpp"
#include "selftouch/sim/tactile_channel.hpp"

namespace selftouch::sim {

struct FirmwareSensorOptions {
  std::uint64_t sensor_seed = 1;  // the array (gains, offsets, drift rates)
  std::uint64_t noise_seed = 2;   // the noise stream during the run
  double tip_radius_mm = 1.0;
};

/// Set-up shared by every run of an experiment: the firmware calibration blob from the documented
/// procedure (fwsim::calibrate) and the host's pressure → force table.
struct FirmwareSensorSetup {
  FirmwareSensorOptions options;
  fw::Calibration calibration{};
  std::vector<std::pair<double, double>> pressure_to_force;  // (mean pressure counts, N), ascending
  double setup_wall_s = 0.0;

  /// Piecewise-linear, extrapolated with the end segments; 0 for pressure ≤ 0.
  [[nodiscard]] double forceFromPressure(double pressure) const;
};

/// Runs the calibration procedure on a simulated array (slow: seconds). Cached per options by
/// makeChannel().
std::shared_ptr<const FirmwareSensorSetup> makeFirmwareSensorSetup(const FirmwareSensorOptions& options);

class FirmwareTactileChannel final : public TactileChannel {
 public:
  explicit FirmwareTactileChannel(std::shared_ptr<const FirmwareSensorSetup> setup);
  void frame(double t_s, const ContactTruth& truth) override;
  control::TactileSample read(double t_s) override { return averager_.read(t_s); }

  [[nodiscard]] fwsim::FilRig& rig() { return *rig_; }
  [[nodiscard]] std::uint64_t frames() const { return frames_; }

 private:
  std::shared_ptr<const FirmwareSensorSetup> setup_;
  std::unique_ptr<fwsim::FilRig> rig_;
  FrameAverager averager_;
  std::uint64_t frames_ = 0;
};

}  // namespace selftouch::sim
