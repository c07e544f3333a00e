#include "selftouch/fw/health.hpp"

namespace selftouch::fw {

void FaultDetector::restart() {
  frames_ = 0;
  min_.fill(geometry::kAdcMax);
  max_.fill(0);
}

void FaultDetector::update(const geometry::TaxelFrame& v) {
  for (std::size_t i = 0; i < v.size(); ++i) {
    const std::uint16_t x = v[i];
    if (x < min_[i]) min_[i] = x;
    if (x > max_[i]) max_[i] = x;
  }
  if (++frames_ < window_frames_) return;
  map_.fill(0);
  stuck_ = 0;
  dead_ = 0;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const bool dead = max_[i] == 0;
    const bool stuck = !dead && (max_[i] - min_[i] <= stuck_span_counts_ || min_[i] >= geometry::kAdcMax);
    if (dead) ++dead_;
    if (stuck) ++stuck_;
    if (dead || stuck) map_[i / 8] = static_cast<std::uint8_t>(map_[i / 8] | (1u << (i % 8)));
  }
  ++windows_;
  restart();
}

}  // namespace selftouch::fw
