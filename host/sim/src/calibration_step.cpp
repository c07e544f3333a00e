#include "selftouch/sim/calibration_step.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "selftouch/host/atomic_file.hpp"
#include "selftouch/host/error.hpp"

namespace selftouch::sim {
namespace {

double angleDeg(const Eigen::Matrix3d& R) { return Eigen::AngleAxisd(R).angle() * 180.0 / std::numbers::pi; }

Eigen::Isometry3d fitRigid(const std::vector<PairSample>& pairs) {
  Eigen::Matrix3Xd src(3, static_cast<Eigen::Index>(pairs.size()));
  Eigen::Matrix3Xd dst(3, static_cast<Eigen::Index>(pairs.size()));
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    src.col(static_cast<Eigen::Index>(i)) = pairs[i].p_fb_contact_m;
    dst.col(static_cast<Eigen::Index>(i)) = pairs[i].p_pb_contact_m;
  }
  Eigen::Isometry3d X;
  X.matrix() = Eigen::umeyama(src, dst, false);
  return X;
}

}  // namespace

double contactRmsMm(const std::vector<PairSample>& pairs, const Eigen::Isometry3d& X) {
  if (pairs.empty()) return 0.0;
  double s = 0.0;
  for (const auto& p : pairs) s += (p.p_pb_contact_m - X * p.p_fb_contact_m).squaredNorm();
  return std::sqrt(s / static_cast<double>(pairs.size())) * 1e3;
}

CalibrationOutcome calibrateBase(const Scenario& sc, const std::vector<PairSample>& fit,
                                 const std::vector<PairSample>& heldout, const std::string& out_dir) {
  if (fit.size() < 3) throw host::Error("calibration: fewer than 3 contact pairs were collected");
  CalibrationOutcome c;
  c.estimator = "umeyama (Eigen, scale off)";
  c.n_fit = static_cast<int>(fit.size());
  c.n_heldout = static_cast<int>(heldout.size());
  c.X_pb_fb_true = sc.world.X_pb_fb_true;
  c.X_pb_fb_nominal = sc.X_pb_fb_nominal;
  c.X_pb_fb_calibrated = fitRigid(fit);
  const auto& T = c.X_pb_fb_true;
  c.translation_error_mm = (c.X_pb_fb_calibrated.translation() - T.translation()).norm() * 1e3;
  c.rotation_error_deg = angleDeg(c.X_pb_fb_calibrated.linear() * T.linear().transpose());
  c.nominal_translation_error_mm = (c.X_pb_fb_nominal.translation() - T.translation()).norm() * 1e3;
  c.nominal_rotation_error_deg = angleDeg(c.X_pb_fb_nominal.linear() * T.linear().transpose());
  c.fit_rms_before_mm = contactRmsMm(fit, c.X_pb_fb_nominal);
  c.fit_rms_after_mm = contactRmsMm(fit, c.X_pb_fb_calibrated);
  c.heldout_rms_before_mm = contactRmsMm(heldout, c.X_pb_fb_nominal);
  c.heldout_rms_after_mm = contactRmsMm(heldout, c.X_pb_fb_calibrated);

  std::string csv =
      "# contact pairs sampled while tracking; p_pb: COP through the palm kinematics, p_fb: stick tip "
      "(raised by the foam penetration at the measured force) through the finger kinematics; m\n"
      "t_s,motion,force_N,cop_x_mm,cop_y_mm,p_pb_x,p_pb_y,p_pb_z,p_fb_x,p_fb_y,p_fb_z\n";
  char buf[512];
  for (const auto& p : fit) {
    const int n = std::snprintf(
        buf, sizeof buf, "%.4f,%d,%.5f,%.4f,%.4f,%.7f,%.7f,%.7f,%.7f,%.7f,%.7f\n", p.t_s, p.motion_index,
        p.force_N, p.p_s_cop_m.x() * 1e3, p.p_s_cop_m.y() * 1e3, p.p_pb_contact_m.x(), p.p_pb_contact_m.y(),
        p.p_pb_contact_m.z(), p.p_fb_contact_m.x(), p.p_fb_contact_m.y(), p.p_fb_contact_m.z());
    csv.append(buf, static_cast<std::size_t>(n));
  }
  c.pairs_csv = out_dir + "/pairs.csv";
  host::writeFileAtomically(c.pairs_csv, csv);

  std::string err =
      "# held-out contacts: p_pb - X_pb_fb * p_fb in frame pb, mm, with the nominal (before) and the "
      "calibrated (after) base transform\nindex,t_s,motion,before_x_mm,before_y_mm,before_z_mm,after_x_mm,"
      "after_y_mm,after_z_mm\n";
  for (std::size_t i = 0; i < heldout.size(); ++i) {
    const auto& p = heldout[i];
    const Eigen::Vector3d b = (p.p_pb_contact_m - c.X_pb_fb_nominal * p.p_fb_contact_m) * 1e3;
    const Eigen::Vector3d a = (p.p_pb_contact_m - c.X_pb_fb_calibrated * p.p_fb_contact_m) * 1e3;
    const int n = std::snprintf(buf, sizeof buf, "%zu,%.4f,%d,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f\n", i, p.t_s,
                                p.motion_index, b.x(), b.y(), b.z(), a.x(), a.y(), a.z());
    err.append(buf, static_cast<std::size_t>(n));
  }
  c.errors_csv = out_dir + "/calibration_errors.csv";
  host::writeFileAtomically(c.errors_csv, err);
  return c;
}

}  // namespace selftouch::sim
