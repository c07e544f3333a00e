// Health monitoring of the array: stuck and dead taxels.
//
// Over a window of frames (polarity-corrected readings, before the baseline) every taxel's minimum
// and maximum are tracked. At the end of a window:
//   dead  = the taxel read 0 throughout (open row/column line, broken electrode);
//   stuck = it never changed by more than `stuck_span_counts` (a live taxel always shows ADC noise)
//           or read full scale throughout (shorted line).
// The map and the counts of the last complete window are reported in the status message.
// Contexts: main loop only. ≈ 4 instructions per taxel per frame.
#pragma once

#include <array>
#include <cstdint>

#include "selftouch/geometry/taxel.hpp"

namespace selftouch::fw {

class FaultDetector {
 public:
  static constexpr std::size_t kMapBytes = geometry::kTaxels / 8;

  void configure(std::uint32_t window_frames, std::uint16_t stuck_span_counts) {
    window_frames_ = window_frames == 0 ? 1 : window_frames;
    stuck_span_counts_ = stuck_span_counts;
    restart();
  }
  void update(const geometry::TaxelFrame& v);
  void restart();

  [[nodiscard]] const std::array<std::uint8_t, kMapBytes>& faultMap() const { return map_; }
  [[nodiscard]] std::uint16_t stuck() const { return stuck_; }
  [[nodiscard]] std::uint16_t dead() const { return dead_; }
  [[nodiscard]] bool faulty(int taxel) const {
    return ((static_cast<unsigned>(map_[static_cast<std::size_t>(taxel / 8)]) >>
             static_cast<unsigned>(taxel % 8)) &
            1u) != 0;
  }
  [[nodiscard]] std::uint32_t windows() const { return windows_; }

 private:
  std::uint32_t window_frames_ = 2048;
  std::uint16_t stuck_span_counts_ = 0;
  std::uint32_t frames_ = 0;
  std::uint32_t windows_ = 0;
  std::array<std::uint16_t, geometry::kTaxels> min_{};
  std::array<std::uint16_t, geometry::kTaxels> max_{};
  std::array<std::uint8_t, kMapBytes> map_{};
  std::uint16_t stuck_ = 0;
  std::uint16_t dead_ = 0;
};

}  // namespace selftouch::fw
