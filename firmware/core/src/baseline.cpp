#include "selftouch/fw/baseline.hpp"

namespace selftouch::fw {

void Baseline::requestTare() {
  tare_sum_.fill(0);
  tare_remaining_ = static_cast<std::uint16_t>(1u << config_.tare_frames_log2);
}

void Baseline::update(const geometry::TaxelFrame& v, bool contact) {
  if (tare_remaining_ != 0) {
    for (std::size_t i = 0; i < v.size(); ++i) tare_sum_[i] += v[i];
    if (--tare_remaining_ == 0) {
      const int shift = 16 - config_.tare_frames_log2;
      for (std::size_t i = 0; i < v.size(); ++i) b_q16_[i] = tare_sum_[i] << shift;
      valid_ = true;
      since_contact_ = 0;
      ++generation_;
    }
    return;
  }
  if (!valid_) return;
  if (contact) {
    since_contact_ = 0;
    return;
  }
  if (since_contact_ < config_.holdoff_frames) {
    ++since_contact_;
    return;
  }
  const std::int32_t slew = config_.max_slew_q16;
  const int shift = config_.track_shift;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const std::int32_t delta =
        static_cast<std::int32_t>((static_cast<std::uint32_t>(v[i]) << 16) - b_q16_[i]);
    std::int32_t step = delta >> shift;
    if (step > slew) step = slew;
    if (step < -slew) step = -slew;
    b_q16_[i] = static_cast<std::uint32_t>(static_cast<std::int32_t>(b_q16_[i]) + step);
  }
  ++tracked_frames_;
  ++generation_;
}

}  // namespace selftouch::fw
