#include "selftouch/sim/tactile_channel.hpp"

namespace selftouch::sim {

void FrameAverager::add(double t_s, bool contact, const Eigen::Vector2d& p_s_cop_m, double force_N) {
  ++n_;
  last_frame_t_s_ = t_s;
  if (contact) {
    ++n_contact_;
    sum_cop_ += p_s_cop_m;
    sum_force_ += force_N;
  }
}

control::TactileSample FrameAverager::read(double t_s) {
  if (n_ > 0) {
    control::TactileSample s;
    // Contact if most frames of the window saw it; COP and force are means over contact frames.
    s.contact = 2 * n_contact_ > n_;
    if (n_contact_ > 0) {
      s.p_s_cop_m = sum_cop_ / n_contact_;
      s.force_N = sum_force_ * (1.0 / n_contact_) * (static_cast<double>(n_contact_) / n_);
    }
    if (!s.contact) s.force_N = 0.0;
    last_ = s;
    n_ = 0;
    n_contact_ = 0;
    sum_cop_.setZero();
    sum_force_ = 0.0;
  }
  control::TactileSample out = last_;
  out.age_s = t_s - last_frame_t_s_;
  return out;
}

IdealTactileChannel::IdealTactileChannel(const IdealSensorParams& params)
    : params_(params), rng_(params.seed) {}

void IdealTactileChannel::frame(double t_s, const ContactTruth& truth) {
  if (stalled_) return;
  ++frames_;
  const bool contact = truth.contact && truth.force_N > params_.contact_threshold_N;
  const Eigen::Vector2d cop =
      truth.p_s_contact_m + params_.cop_noise_m * Eigen::Vector2d(normal_(rng_), normal_(rng_));
  const double force = truth.force_N + params_.force_noise_N * normal_(rng_);
  averager_.add(t_s, contact, cop, force);
}

}  // namespace selftouch::sim
