// SYNTHETIC contact-pair sets: a test tool, not the simulator.
//
// Contacts are drawn directly in the palm base frame from a box (or a plane, or a line) of the
// workspace, mapped into fb with a known "true" X_pb_fb, and perturbed with a noise model:
//   - palm side: COP noise, N(0, noise_mm²) on the sensor's x and y axes, with a uniformly random
//     sensor orientation per pair (the COP is a 2-D measurement in the sensor plane);
//   - finger side: optional isotropic N(0, finger_noise_mm²);
//   - outliers: round(outlier_fraction·n) randomly chosen pairs get their palm point displaced by
//     a random direction × U(outlier_min_mm, outlier_max_mm) (a slipped or double contact).
// No kinematics, no contact mechanics, no controller: joint angles are written as NaN ("not
// recorded") and the metadata says `synthetic: true` and carries the ground truth
// (X_pb_fb_true, outlier_indices). Random numbers come from std::mt19937_64 with our own
// uniform/normal transforms, so a seed gives the same file on every platform.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <random>
#include <vector>

#include "selftouch/calib/contact_pairs.hpp"

namespace selftouch::calib {

/// Arms side by side 0.9 m apart, finger base rotated by 180° about z and slightly tilted.
Eigen::Isometry3d defaultSyntheticTrueTransform();

enum class SyntheticLayout {
  kVolume,  ///< uniform in the workspace box
  kPlane,   ///< box with z half-extent 0 (coplanar: must NOT be flagged degenerate)
  kLine,    ///< along the box's x axis only (collinear: degenerate)
};

struct SyntheticOptions {
  int n_pairs = 50;
  double noise_mm = 0.5;         ///< σ of the COP on each sensor axis
  double finger_noise_mm = 0.0;  ///< σ per axis on the finger side
  double outlier_fraction = 0.0;
  double outlier_min_mm = 5.0;
  double outlier_max_mm = 30.0;
  std::uint64_t seed = 1;
  SyntheticLayout layout = SyntheticLayout::kVolume;
  /// Off-axis jitter (σ, mm) for kLine / kPlane: "nearly" collinear / coplanar sets.
  double layout_jitter_mm = 0.0;
  Eigen::Vector3d workspace_centre_pb_m{0.45, 0.45, 0.30};
  Eigen::Vector3d workspace_half_extent_m{0.25, 0.25, 0.20};
  Eigen::Isometry3d X_pb_fb_true = defaultSyntheticTrueTransform();
  /// The nominal (e.g. vision-calibrated) transform: R = Exp(θ·a)·R_true, t = t_true + e·d, with
  /// θ = nominal_error_deg, e = nominal_error_mm and directions a, d drawn from the seed.
  double nominal_error_mm = 10.0;
  double nominal_error_deg = 1.0;
};

struct SyntheticSet {
  ContactPairSet set;
  Eigen::Isometry3d X_pb_fb_true = Eigen::Isometry3d::Identity();
  std::vector<int> outlier_indices;  ///< ascending
};

/// Throws host::Error for invalid options (n_pairs < 1, negative noise, fraction outside [0, 1)).
SyntheticSet synthesizePairs(const SyntheticOptions& options);

/// Deterministic random numbers (std::mt19937_64 + portable transforms), exposed for tests.
class Rng {
 public:
  explicit Rng(std::uint64_t seed);
  double uniform();  ///< [0, 1), 53 bits
  double uniform(double lo, double hi);
  double normal();                ///< N(0, 1), Box–Muller
  Eigen::Vector3d unitVector();   ///< uniform on the sphere
  Eigen::Quaterniond rotation();  ///< uniform on SO(3)
  int index(int n);               ///< uniform in [0, n)

 private:
  std::mt19937_64 engine_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace selftouch::calib
