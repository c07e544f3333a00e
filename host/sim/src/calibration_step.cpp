#include "selftouch/sim/calibration_step.hpp"

#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>

#include "selftouch/calib/rigid_fit.hpp"
#include "selftouch/host/atomic_file.hpp"
#include "selftouch/host/error.hpp"

namespace selftouch::sim {
namespace {

constexpr double kRadToDeg = 180.0 / std::numbers::pi;

calib::CalibrationOptions options() {
  calib::CalibrationOptions o;
  o.fit.loss = calib::RobustLoss::kCauchy;
  o.folds = 5;
  return o;
}

}  // namespace

double contactRmsMm(const std::vector<calib::ContactPair>& pairs, const Eigen::Isometry3d& X) {
  if (pairs.empty()) return std::numeric_limits<double>::quiet_NaN();  // JSON null: nothing to evaluate
  double s = 0.0;
  for (const auto& p : pairs) s += (p.p_pb_contact_m - X * p.p_fb_contact_m).squaredNorm();
  return std::sqrt(s / static_cast<double>(pairs.size())) * 1e3;
}

CalibrationOutcome calibrateBase(const Scenario& sc, const std::vector<calib::ContactPair>& fit,
                                 const std::vector<calib::ContactPair>& heldout,
                                 const std::vector<calib::ContactPair>& continuous,
                                 const std::string& out_dir) {
  if (fit.size() < 3) {
    throw host::Error("calibration: " + std::to_string(fit.size()) +
                      " contact pairs were collected, at least 3 are needed (calibration.source_runs)");
  }
  CalibrationOutcome c;
  c.report = calib::calibrate(fit, sc.X_pb_fb_nominal, options());
  c.report_loss = options().fit.loss;
  c.continuous_source = sc.continuous_source;
  c.estimator = std::string("umeyama (Eigen, scale off) + ") + calib::toString(options().fit.loss) + " IRLS";
  c.n_fit = static_cast<int>(fit.size());
  c.n_heldout = static_cast<int>(heldout.size());
  c.X_pb_fb_true = sc.world.X_pb_fb_true;
  c.X_pb_fb_nominal = sc.X_pb_fb_nominal;
  c.X_pb_fb_calibrated = c.report.fit.X_pb_fb;
  const auto& T = c.X_pb_fb_true;
  c.translation_error_mm = calib::translationDistanceM(c.X_pb_fb_calibrated, T) * 1e3;
  c.rotation_error_deg = calib::rotationDistanceRad(c.X_pb_fb_calibrated, T) * kRadToDeg;
  c.nominal_translation_error_mm = calib::translationDistanceM(c.X_pb_fb_nominal, T) * 1e3;
  c.nominal_rotation_error_deg = calib::rotationDistanceRad(c.X_pb_fb_nominal, T) * kRadToDeg;
  c.fit_rms_before_mm = contactRmsMm(fit, c.X_pb_fb_nominal);
  c.fit_rms_after_mm = contactRmsMm(fit, c.X_pb_fb_calibrated);
  c.heldout_rms_before_mm = contactRmsMm(heldout, c.X_pb_fb_nominal);
  c.heldout_rms_after_mm = contactRmsMm(heldout, c.X_pb_fb_calibrated);
  if (continuous.size() >= 3) {
    const calib::FitResult f = calib::fitRigid(continuous, options().fit);
    c.continuous_n_pairs = static_cast<int>(continuous.size());
    c.continuous_translation_error_mm = calib::translationDistanceM(f.X_pb_fb, T) * 1e3;
    c.continuous_rotation_error_deg = calib::rotationDistanceRad(f.X_pb_fb, T) * kRadToDeg;
  }

  calib::ContactPairSet set;
  set.meta.kinematic_model = "kuka-lwr4-dh";
  set.meta.scenario = sc.name;
  set.meta.X_pb_fb_nominal = sc.X_pb_fb_nominal;
  set.meta.extra = {{"source", "selftouch sim (closed loop)"},
                    {"sensor_model", sc.sensor == SensorModel::kFirmware ? "firmware" : "ideal"},
                    {"seed", std::to_string(sc.seed)},
                    {"X_pb_fb_true", calib::formatTransform(T)}};
  set.pairs = fit;
  c.pairs_csv = out_dir + "/pairs.csv";
  calib::writeContactPairsCsv(c.pairs_csv, set);
  set.pairs = heldout;
  c.heldout_csv = out_dir + "/pairs_heldout.csv";
  calib::writeContactPairsCsv(c.heldout_csv, set);

  std::string err =
      "# held-out contacts: p_pb - X_pb_fb * p_fb in frame pb, mm, with the nominal (before) and the "
      "calibrated (after) base transform\nindex,t_s,phase,before_x_mm,before_y_mm,before_z_mm,after_x_mm,"
      "after_y_mm,after_z_mm\n";
  char buf[512];
  for (std::size_t i = 0; i < heldout.size(); ++i) {
    const auto& p = heldout[i];
    const Eigen::Vector3d b = (p.p_pb_contact_m - c.X_pb_fb_nominal * p.p_fb_contact_m) * 1e3;
    const Eigen::Vector3d a = (p.p_pb_contact_m - c.X_pb_fb_calibrated * p.p_fb_contact_m) * 1e3;
    const int n = std::snprintf(buf, sizeof buf, "%zu,%.4f,%s,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f\n", i, p.t_s,
                                p.phase.c_str(), b.x(), b.y(), b.z(), a.x(), a.y(), a.z());
    err.append(buf, static_cast<std::size_t>(n));
  }
  c.errors_csv = out_dir + "/calibration_errors.csv";
  host::writeFileAtomically(c.errors_csv, err);
  return c;
}

}  // namespace selftouch::sim
