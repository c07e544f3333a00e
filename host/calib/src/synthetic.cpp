#include "selftouch/calib/synthetic.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>

namespace selftouch::calib {

Eigen::Isometry3d defaultSyntheticTrueTransform() {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = (Eigen::AngleAxisd(std::numbers::pi + 0.02, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(0.01, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(-0.015, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  X.translation() = Eigen::Vector3d(0.03, 0.90, 0.015);
  return X;
}

Rng::Rng(std::uint64_t seed) : engine_(seed) {}

double Rng::uniform() {
  // 53 random bits → [0, 1); std::mt19937_64's output sequence is fixed by the standard.
  return static_cast<double>(engine_() >> 11) * 0x1.0p-53;
}

double Rng::uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

double Rng::normal() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  double u1 = uniform();
  while (u1 <= 0.0) u1 = uniform();
  const double u2 = uniform();
  const double rad = std::sqrt(-2.0 * std::log(u1));
  const double ang = 2.0 * std::numbers::pi * u2;
  spare_ = rad * std::sin(ang);
  has_spare_ = true;
  return rad * std::cos(ang);
}

Eigen::Vector3d Rng::unitVector() {
  while (true) {
    const Eigen::Vector3d v(normal(), normal(), normal());
    const double nrm = v.norm();
    if (nrm > 1e-12) return v / nrm;
  }
}

Eigen::Quaterniond Rng::rotation() {
  while (true) {
    Eigen::Quaterniond q(normal(), normal(), normal(), normal());
    const double nrm = q.norm();
    if (nrm > 1e-12) {
      q.coeffs() /= nrm;
      return q;
    }
  }
}

int Rng::index(int n) {
  const int i = static_cast<int>(uniform() * n);
  return std::min(i, n - 1);
}

SyntheticSet synthesizePairs(const SyntheticOptions& o) {
  if (o.n_pairs < 1) throw host::Error("synthesize: --pairs must be >= 1");
  if (!(o.noise_mm >= 0.0) || !(o.finger_noise_mm >= 0.0) || !(o.layout_jitter_mm >= 0.0)) {
    throw host::Error("synthesize: noise must be >= 0");
  }
  if (!(o.outlier_fraction >= 0.0 && o.outlier_fraction < 1.0)) {
    throw host::Error("synthesize: outlier fraction must be in [0, 1)");
  }
  if (!(o.outlier_min_mm >= 0.0 && o.outlier_max_mm >= o.outlier_min_mm)) {
    throw host::Error("synthesize: need 0 <= outlier_min_mm <= outlier_max_mm");
  }
  Rng rng(o.seed);
  SyntheticSet out;
  out.X_pb_fb_true = o.X_pb_fb_true;

  // The nominal transform: truth composed with a seeded error of the requested size.
  // R_nominal = Exp(error angle about a random axis) · R_true, t_nominal = t_true + error vector
  // (so translationDistanceM(true, nominal) is exactly nominal_error_mm).
  Eigen::Isometry3d X_nominal = o.X_pb_fb_true;
  X_nominal.linear() =
      Eigen::AngleAxisd(o.nominal_error_deg * std::numbers::pi / 180.0, rng.unitVector()).toRotationMatrix() *
      o.X_pb_fb_true.linear();
  X_nominal.translation() += o.nominal_error_mm * 1e-3 * rng.unitVector();

  // Which pairs are outliers.
  const int n = o.n_pairs;
  const int n_out = static_cast<int>(std::lround(o.outlier_fraction * n));
  std::vector<int> idx(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) idx[static_cast<std::size_t>(i)] = i;
  // A separate stream picks the outliers, so the same seed gives the same contacts and noise for
  // every outlier fraction (the clean set is the outlier set minus the displacements).
  Rng pick(o.seed ^ 0x9E3779B97F4A7C15ULL);
  for (int i = 0; i < n_out; ++i) {  // partial Fisher–Yates with our own RNG (portable)
    const int j = i + pick.index(n - i);
    std::swap(idx[static_cast<std::size_t>(i)], idx[static_cast<std::size_t>(j)]);
  }
  out.outlier_indices.assign(idx.begin(), idx.begin() + n_out);
  std::sort(out.outlier_indices.begin(), out.outlier_indices.end());
  std::vector<bool> is_outlier(static_cast<std::size_t>(n), false);
  for (const int i : out.outlier_indices) is_outlier[static_cast<std::size_t>(i)] = true;

  const double nan = std::numeric_limits<double>::quiet_NaN();
  const Eigen::Isometry3d X_fb_pb = o.X_pb_fb_true.inverse();
  const Eigen::Vector3d& h = o.workspace_half_extent_m;
  for (int i = 0; i < n; ++i) {
    // True contact in pb.
    Eigen::Vector3d u(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
    const double jitter = o.layout_jitter_mm * 1e-3;
    if (o.layout == SyntheticLayout::kPlane) u.z() = 0.0;
    if (o.layout == SyntheticLayout::kLine) u.y() = u.z() = 0.0;
    Eigen::Vector3d c_pb = o.workspace_centre_pb_m + u.cwiseProduct(h);
    if (o.layout == SyntheticLayout::kPlane) c_pb.z() += jitter * rng.normal();
    if (o.layout == SyntheticLayout::kLine) {
      c_pb.y() += jitter * rng.normal();
      c_pb.z() += jitter * rng.normal();
    }
    // Sensor orientation and COP: the contact lies at the true COP on the sensor surface.
    const Eigen::Matrix3d R_pb_s = rng.rotation().toRotationMatrix();
    const Eigen::Vector2d cop_true(rng.uniform(-0.04, 0.04), rng.uniform(-0.04, 0.04));
    const Eigen::Vector2d cop_noise(o.noise_mm * 1e-3 * rng.normal(), o.noise_mm * 1e-3 * rng.normal());
    ContactPair p;
    p.t_s = 0.1 * i;
    p.phase = "synthetic";
    p.q_palm_rad.fill(nan);
    p.q_finger_rad.fill(nan);
    p.p_s_cop_m = cop_true + cop_noise;
    p.force_N = 1.0;
    p.p_pb_contact_m = c_pb + R_pb_s.leftCols<2>() * cop_noise;
    const Eigen::Vector3d finger_noise(rng.normal(), rng.normal(), rng.normal());
    p.p_fb_contact_m = X_fb_pb * c_pb + o.finger_noise_mm * 1e-3 * finger_noise;
    const Eigen::Vector3d dir = rng.unitVector();
    const double len = rng.uniform(o.outlier_min_mm, o.outlier_max_mm) * 1e-3;
    if (is_outlier[static_cast<std::size_t>(i)]) {
      p.p_pb_contact_m += len * dir;
      p.phase = "synthetic_outlier";
    }
    out.set.pairs.push_back(std::move(p));
  }

  auto& m = out.set.meta;
  m.kinematic_model = "none (synthetic: joint angles not recorded)";
  m.scenario = "synthetic";
  m.X_pb_fb_nominal = X_nominal;
  auto num = [](double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    return std::string(buf);
  };
  m.extra.emplace_back("synthetic", "true");
  m.extra.emplace_back("note",
                       "SYNTHETIC test data from `selftouch calibrate --synthesize`, not a simulation");
  m.extra.emplace_back("X_pb_fb_true", formatTransform(o.X_pb_fb_true));
  m.extra.emplace_back("seed", std::to_string(o.seed));
  m.extra.emplace_back("noise_mm", num(o.noise_mm));
  m.extra.emplace_back("finger_noise_mm", num(o.finger_noise_mm));
  m.extra.emplace_back("outlier_fraction", num(o.outlier_fraction));
  std::string list;
  for (const int i : out.outlier_indices) list += (list.empty() ? "" : " ") + std::to_string(i);
  m.extra.emplace_back("outlier_indices", list.empty() ? "-" : list);
  const char* layout = o.layout == SyntheticLayout::kVolume  ? "volume"
                       : o.layout == SyntheticLayout::kPlane ? "plane"
                                                             : "line";
  m.extra.emplace_back("layout", layout);
  return out;
}

}  // namespace selftouch::calib
