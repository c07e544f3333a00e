#include "selftouch/sim/firmware_channel.hpp"

#include <algorithm>
#include <chrono>

#include "selftouch/fwsim/calibrator.hpp"
#include "selftouch/geometry/taxel.hpp"

namespace selftouch::sim {
namespace {

fwsim::FilRigConfig rigConfig(const FirmwareSensorSetup& s) {
  fwsim::FilRigConfig rc;
  rc.sensor.seed = s.options.sensor_seed;
  rc.calibration = s.calibration;
  rc.decode_can = false;  // the closed loop reads the USB stream
  return rc;
}

}  // namespace

double FirmwareSensorSetup::forceFromPressure(double pressure) const {
  if (pressure <= 0.0 || pressure_to_force.size() < 2) return 0.0;
  const auto& t = pressure_to_force;
  std::size_t i = 1;
  while (i + 1 < t.size() && pressure > t[i].first) ++i;
  const auto& a = t[i - 1];
  const auto& b = t[i];
  const double f = a.second + (pressure - a.first) * (b.second - a.second) / (b.first - a.first);
  return std::max(0.0, f);
}

std::shared_ptr<const FirmwareSensorSetup> makeFirmwareSensorSetup(const FirmwareSensorOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  auto s = std::make_shared<FirmwareSensorSetup>();
  s->options = options;
  fwsim::SensorParams sp;
  sp.seed = options.sensor_seed;
  fwsim::FrameSimulator sensor(sp);
  fwsim::CalibrationProcedure proc;
  proc.tip_radius_mm = options.tip_radius_mm;
  s->calibration = fwsim::calibrate(sensor, fw::PipelineConfig{}, proc);

  // Force table: the probe pressed at known forces on a 3×3 grid of sub-taxel positions around the
  // tracking target (paper taxel (8,8)), mean streamed pressure per force.
  fwsim::FilRig rig(rigConfig(*s));
  rig.sensor().reseedNoise(options.noise_seed ^ 0xF0CE);
  for (int i = 0; i < 64; ++i) rig.stepNoContact();  // power-on tare
  const int t = geometry::fromPaperIndex(8);
  const double xc = geometry::taxelCentreXUm(t) / 1000.0;
  const double yc = geometry::taxelCentreYUm(t) / 1000.0;
  s->pressure_to_force.emplace_back(0.0, 0.0);
  for (const double force :
       {0.05, 0.1, 0.2, 0.35, 0.5, 0.7, 0.85, 1.0, 1.15, 1.3, 1.6, 2.0, 2.5, 3.0, 4.0, 6.0}) {
    double sum = 0.0;
    int n = 0;
    for (int gx = -1; gx <= 1; ++gx) {
      for (int gy = -1; gy <= 1; ++gy) {
        const fwsim::Probe p{xc + 1.6 * gx, yc + 1.6 * gy, force, options.tip_radius_mm};
        for (int k = 0; k < 6; ++k) rig.step(p);  // settle
        for (int k = 0; k < 16; ++k) {
          rig.step(p);
          const auto& f = rig.host().features;
          if (f && f->hasContact()) {
            sum += f->pressure;
            ++n;
          }
        }
      }
    }
    for (int k = 0; k < 20; ++k) rig.stepNoContact();
    if (n == 0) continue;
    const double mean = sum / n;
    if (mean > s->pressure_to_force.back().first) s->pressure_to_force.emplace_back(mean, force);
  }
  s->setup_wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

FirmwareTactileChannel::FirmwareTactileChannel(std::shared_ptr<const FirmwareSensorSetup> setup)
    : setup_(std::move(setup)), rig_(std::make_unique<fwsim::FilRig>(rigConfig(*setup_))) {
  rig_->sensor().reseedNoise(setup_->options.noise_seed);
  // Power-on tare with nothing on the array (the runs start with the finger off the palm).
  for (int i = 0; i < 64; ++i) rig_->stepNoContact();
}

void FirmwareTactileChannel::frame(double t_s, const ContactTruth& truth) {
  if (stalled_) return;  // a stalled stream: no frames reach the host
  if (truth.contact && truth.force_N > 0.0) {
    const fwsim::Probe p{truth.p_s_contact_m.x() * 1e3, truth.p_s_contact_m.y() * 1e3, truth.force_N,
                         setup_->options.tip_radius_mm};
    rig_->step(p);
  } else {
    rig_->stepNoContact();
  }
  ++frames_;
  const auto& f = rig_->host().features;
  if (!f) return;
  const bool contact = f->hasContact();
  averager_.add(t_s, contact, Eigen::Vector2d(f->cop_x_um * 1e-6, f->cop_y_um * 1e-6),
                contact ? setup_->forceFromPressure(static_cast<double>(f->pressure)) : 0.0);
}

}  // namespace selftouch::sim
