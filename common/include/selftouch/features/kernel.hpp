// The feature kernel (paper Eq. 1, DESIGN.md §3.1): fixed point, no heap, bit-exact on MCU and host.
//
// Input: one calibrated frame (0..4095 per taxel, after polarity, baseline and gain). Taxels with a
// value > threshold are "active"; active taxels form regions by 8-connectivity. The tracked region
// is the one with the largest pressure sum p (ties: the region found first in row-major order).
// Output: p, COP (pressure-weighted centroid of the tracked region, frame s, µm), peak, area,
// region count and validity flags. Pressures enter Eq. 1 as (value − threshold) so that the noise
// floor does not bias the centroid towards the region's geometric centre.
//
// Real-time safe: O(256), bounded stack, callable from the firmware main loop.
#pragma once

#include <cstdint>

#include "selftouch/features/contact_features.hpp"
#include "selftouch/geometry/taxel.hpp"

namespace selftouch::features {

struct KernelConfig {
  std::uint16_t threshold = 40;  // noise threshold, calibrated counts; taxels ≤ threshold are inactive
};

/// Computes the features of one calibrated frame. Pure function; never fails.
ContactFeatures computeFeatures(const geometry::TaxelFrame& calibrated, const KernelConfig& config);

}  // namespace selftouch::features
