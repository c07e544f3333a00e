#include "selftouch/robot/arm_model.hpp"

#include <cmath>
#include <numbers>
#include <sstream>

#include "selftouch/robot/spatial.hpp"

namespace selftouch::robot {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

JointVector fromDegrees(std::initializer_list<double> deg) {
  JointVector v;
  int i = 0;
  for (const double d : deg) v(i++) = d * kDegToRad;
  return v;
}

[[noreturn]] void invalid(const ArmModelSpec& spec, const std::string& what) {
  throw host::Error("arm model '" + spec.name + "': " + what);
}

void requireFinite(const ArmModelSpec& spec, const JointVector& v, const char* field) {
  if (!v.allFinite()) invalid(spec, std::string(field) + " has a non-finite entry");
}

}  // namespace

ArmModelSpec lwr4Spec() {
  ArmModelSpec s;
  s.name = "lwr4";
  const double h = std::numbers::pi / 2.0;
  const std::array<double, kNumJoints> d = {0.3105, 0.0, 0.4, 0.0, 0.39, 0.0, 0.078};
  const std::array<double, kNumJoints> alpha = {h, -h, -h, h, h, -h, 0.0};
  for (std::size_t i = 0; i < s.dh.size(); ++i) s.dh[i] = DhParameters{0.0, d[i], alpha[i], 0.0};
  s.q_max_rad = fromDegrees({170, 120, 170, 120, 170, 120, 170});
  s.q_min_rad = -s.q_max_rad;
  s.qd_max_radps = fromDegrees({110, 110, 128, 128, 204, 184, 184});
  s.tau_max_Nm << 176, 176, 100, 100, 100, 38, 38;
  return s;
}

ArmModel::ArmModel(const ArmModelSpec& spec) : spec_(spec) {
  for (std::size_t i = 0; i < spec_.dh.size(); ++i) {
    const DhParameters& p = spec_.dh[i];
    if (!std::isfinite(p.a_m) || !std::isfinite(p.d_m) || !std::isfinite(p.alpha_rad) ||
        !std::isfinite(p.theta_offset_rad)) {
      invalid(spec_, "DH row " + std::to_string(i + 1) + " has a non-finite entry");
    }
    cos_alpha_[i] = std::cos(p.alpha_rad);
    sin_alpha_[i] = std::sin(p.alpha_rad);
    // Snap the ubiquitous multiples of π/2 so that cos(π/2) is exactly 0, not 6e-17.
    if (std::abs(cos_alpha_[i]) < 1e-12) cos_alpha_[i] = 0.0;
    if (std::abs(sin_alpha_[i]) < 1e-12) sin_alpha_[i] = 0.0;
  }
  requireFinite(spec_, spec_.q_min_rad, "q_min");
  requireFinite(spec_, spec_.q_max_rad, "q_max");
  requireFinite(spec_, spec_.qd_max_radps, "qd_max");
  requireFinite(spec_, spec_.tau_max_Nm, "tau_max");
  for (int i = 0; i < kNumJoints; ++i) {
    if (!(spec_.q_min_rad(i) < spec_.q_max_rad(i))) {
      invalid(spec_, "joint " + std::to_string(i + 1) + ": q_min must be < q_max");
    }
    if (!(spec_.qd_max_radps(i) > 0.0))
      invalid(spec_, "joint " + std::to_string(i + 1) + ": qd_max must be > 0");
    if (!(spec_.tau_max_Nm(i) > 0.0))
      invalid(spec_, "joint " + std::to_string(i + 1) + ": tau_max must be > 0");
  }
  const Eigen::Matrix3d& R = spec_.X_flange_tool.linear();
  if (!spec_.X_flange_tool.matrix().allFinite() ||
      !(R.transpose() * R).isApprox(Eigen::Matrix3d::Identity(), 1e-9) || R.determinant() < 0.0) {
    invalid(spec_, "X_flange_tool is not a finite rigid transform");
  }
}

bool ArmModel::withinLimits(const JointVector& q_rad) const {
  return (q_rad.array() >= spec_.q_min_rad.array()).all() && (q_rad.array() <= spec_.q_max_rad.array()).all();
}

JointVector ArmModel::clampToLimits(const JointVector& q_rad) const {
  return q_rad.cwiseMax(spec_.q_min_rad).cwiseMin(spec_.q_max_rad);
}

namespace {

std::string key(const std::string& section, const char* name) {
  return section.empty() ? std::string(name) : section + "." + name;
}

bool readJoints(const host::Config& cfg, const std::string& k, double scale, JointVector& out) {
  const auto v = cfg.findDoubles(k, kNumJoints);
  if (!v) return false;
  for (int i = 0; i < kNumJoints; ++i) out(i) = (*v)[static_cast<std::size_t>(i)] * scale;
  return true;
}

}  // namespace

std::set<std::string> armModelKeys(const std::string& section) {
  std::set<std::string> keys;
  for (const char* k : {"name", "dh_a_m", "dh_d_m", "dh_alpha_deg", "dh_theta_offset_deg", "q_min_deg",
                        "q_max_deg", "qd_max_degps", "tau_max_Nm", "tool_xyz_m", "tool_rpy_deg"}) {
    keys.insert(key(section, k));
  }
  return keys;
}

ArmModel loadArmModel(const host::Config& cfg, const std::string& section) {
  ArmModelSpec s = lwr4Spec();
  s.name = cfg.getString(key(section, "name"), section.empty() ? s.name : section);
  JointVector tmp;
  if (readJoints(cfg, key(section, "dh_a_m"), 1.0, tmp)) {
    for (int i = 0; i < kNumJoints; ++i) s.dh[static_cast<std::size_t>(i)].a_m = tmp(i);
  }
  if (readJoints(cfg, key(section, "dh_d_m"), 1.0, tmp)) {
    for (int i = 0; i < kNumJoints; ++i) s.dh[static_cast<std::size_t>(i)].d_m = tmp(i);
  }
  if (readJoints(cfg, key(section, "dh_alpha_deg"), kDegToRad, tmp)) {
    for (int i = 0; i < kNumJoints; ++i) s.dh[static_cast<std::size_t>(i)].alpha_rad = tmp(i);
  }
  if (readJoints(cfg, key(section, "dh_theta_offset_deg"), kDegToRad, tmp)) {
    for (int i = 0; i < kNumJoints; ++i) s.dh[static_cast<std::size_t>(i)].theta_offset_rad = tmp(i);
  }
  readJoints(cfg, key(section, "q_min_deg"), kDegToRad, s.q_min_rad);
  readJoints(cfg, key(section, "q_max_deg"), kDegToRad, s.q_max_rad);
  readJoints(cfg, key(section, "qd_max_degps"), kDegToRad, s.qd_max_radps);
  readJoints(cfg, key(section, "tau_max_Nm"), 1.0, s.tau_max_Nm);
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Vector3d rpy = Eigen::Vector3d::Zero();
  if (const auto v = cfg.findDoubles(key(section, "tool_xyz_m"), 3)) p << (*v)[0], (*v)[1], (*v)[2];
  if (const auto v = cfg.findDoubles(key(section, "tool_rpy_deg"), 3)) {
    rpy << (*v)[0] * kDegToRad, (*v)[1] * kDegToRad, (*v)[2] * kDegToRad;
  }
  s.X_flange_tool = poseFromXyzRpy(p, rpy);
  try {
    return ArmModel(s);
  } catch (const host::Error& e) {
    throw host::ConfigError(cfg.origin(), 0, section, e.what());
  }
}

}  // namespace selftouch::robot
