#include "selftouch/fw/baseline.hpp"

#include <bit>

namespace selftouch::fw {

void Baseline::requestTare() {
  tare_sum_.fill(0);
  common_remainder_ = 0;
  tare_remaining_ = static_cast<std::uint16_t>(1u << config_.tare_frames_log2);
}

namespace {

std::int32_t trackingStep(std::uint16_t v, std::uint32_t b_q16, int shift, std::int32_t slew) {
  const std::int32_t delta = static_cast<std::int32_t>((static_cast<std::uint32_t>(v) << 16) - b_q16);
  std::int32_t step = delta >> shift;
  if (step > slew) step = slew;
  if (step < -slew) step = -slew;
  return step;
}

}  // namespace

bool loadedLines(const geometry::TaxelFrame& calibrated, std::uint16_t threshold, int guard,
                 LoadedLines& out) {
  std::uint32_t rows = 0;
  std::uint32_t cols = 0;
  for (int r = 0; r < geometry::kRows; ++r) {
    std::uint32_t m = 0;
    for (int c = 0; c < geometry::kCols; ++c) {
      if (calibrated[static_cast<std::size_t>(geometry::taxelIndex(r, c))] > threshold) m |= 1u << c;
    }
    cols |= m;
    if (m != 0) rows |= 1u << r;
  }
  std::uint32_t wide_rows = rows;
  std::uint32_t wide_cols = cols;
  for (int g = 1; g <= guard; ++g) {
    wide_rows |= (rows << g) | (rows >> g);
    wide_cols |= (cols << g) | (cols >> g);
  }
  out.rows = static_cast<std::uint16_t>(wide_rows);
  out.cols = static_cast<std::uint16_t>(wide_cols);
  return rows != 0;
}

bool Baseline::finishTare(const geometry::TaxelFrame& v) {
  if (tare_remaining_ == 0) return false;
  for (std::size_t i = 0; i < v.size(); ++i) tare_sum_[i] += v[i];
  if (--tare_remaining_ == 0) {
    const int shift = 16 - config_.tare_frames_log2;
    for (std::size_t i = 0; i < v.size(); ++i) b_q16_[i] = tare_sum_[i] << shift;
    valid_ = true;
    since_contact_ = 0;
    ++generation_;
  }
  return true;
}

void Baseline::update(const geometry::TaxelFrame& v, bool contact) {
  if (finishTare(v) || !valid_) return;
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
    b_q16_[i] = static_cast<std::uint32_t>(static_cast<std::int32_t>(b_q16_[i]) +
                                           trackingStep(v[i], b_q16_[i], shift, slew));
  }
  ++tracked_frames_;
  ++generation_;
}

void Baseline::update(const geometry::TaxelFrame& v, const LoadedLines& loaded) {
  if (!config_.track_during_contact) {
    update(v, true);
    return;
  }
  if (finishTare(v) || !valid_) return;
  since_contact_ = 0;  // the hold-off after lift-off still applies
  const std::int32_t slew = config_.max_slew_q16;
  const int shift = config_.track_shift;
  // Pass 1: the quiet taxels track and give the common mode.
  const std::int32_t quiet =
      (geometry::kRows - std::popcount(loaded.rows)) * (geometry::kCols - std::popcount(loaded.cols));
  std::int32_t sum = 0;
  if (quiet < 1 || quiet < config_.min_quiet_taxels) return;  // nothing to estimate the common mode from
  for (int r = 0; r < geometry::kRows; ++r) {
    if ((loaded.rows >> r) & 1u) continue;
    for (int c = 0; c < geometry::kCols; ++c) {
      if ((loaded.cols >> c) & 1u) continue;
      const auto i = static_cast<std::size_t>(geometry::taxelIndex(r, c));
      const std::int32_t step = trackingStep(v[i], b_q16_[i], shift, slew);
      b_q16_[i] = static_cast<std::uint32_t>(static_cast<std::int32_t>(b_q16_[i]) + step);
      sum += step;
    }
  }
  // The mean step of the quiet taxels, |common| ≤ slew. The division's remainder is carried to the
  // next frame, so over a held contact the loaded taxels move by exactly the quiet taxels' mean
  // (within one Q16 unit) instead of lagging by the truncation every frame.
  const std::int32_t total = sum + common_remainder_;
  const std::int32_t common = total / quiet;
  common_remainder_ = total - common * quiet;
  // Pass 2: every other taxel takes the common step.
  for (int r = 0; r < geometry::kRows; ++r) {
    for (int c = 0; c < geometry::kCols; ++c) {
      if (loaded.quiet(r, c)) continue;
      const auto i = static_cast<std::size_t>(geometry::taxelIndex(r, c));
      b_q16_[i] = static_cast<std::uint32_t>(static_cast<std::int32_t>(b_q16_[i]) + common);
    }
  }
  ++compensated_frames_;
  ++generation_;
}

}  // namespace selftouch::fw
