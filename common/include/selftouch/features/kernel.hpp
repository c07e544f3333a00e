// The feature kernel (paper Eq. 1, DESIGN.md §3.1): fixed point, no heap, bit-exact on MCU and host.
//
// Input: one calibrated frame (0..4095 per taxel, after polarity, baseline and gain). Taxels with a
// value > threshold are "active"; active taxels form regions by 8-connectivity. The tracked region
// is the one with the largest pressure sum p (ties: the region found first in row-major order).
// Output: p, COP (pressure-weighted centroid of the tracked region, frame s, µm), peak, area,
// region count and validity flags. Pressures enter Eq. 1 as (value − threshold) so that the noise
// floor does not bias the centroid towards the region's geometric centre.
//
// Precise contract of computeFeatures (the tests check exactly this against a double reference):
//  - values above kAdcMax (4095) are treated as 4095; a threshold ≥ 4095 makes every taxel inactive;
//  - weight w_ij = min(value, 4095) − threshold for active taxels;
//  - pressure = Σ w_ij over the tracked region (so p < 256·4095 < 2^20);
//  - cop_x_um = round(Σ w_ij·x_ij / Σ w_ij), x_ij the taxel centre in µm (geometry/taxel.hpp),
//    likewise cop_y_um; "round" is to nearest, ties towards +∞. The result is the exactly rounded
//    centroid: |cop − exact centroid| ≤ 0.5 µm;
//  - peak = largest min(value, 4095) in the tracked region, area = its taxel count;
//  - region_count = number of regions (≤ 64 by geometry, so never saturates);
//  - flags: kFlagContact when a region exists, kFlagEdge when the tracked region has a taxel in
//    row 0 or 15 or column 0 or 15, kFlagSaturated when its peak is 4095, kFlagMultiple when there
//    is more than one region. With no region every field is 0.
//
// Real-time safe: O(256), no recursion, no heap, ≈ 3 KiB of stack, callable from the firmware main
// loop. Cost on the Cortex-M4 (tools/fw-bench, QEMU -icount): ≈ 3 100 instructions per realistic
// frame on average, ≈ 6 600 at most; ≈ 19 500 for an adversarial checkerboard (128 runs).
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

/// The same algorithm with single-precision float arithmetic (the "float reference" the ARM
/// benchmark compares against on the Cortex-M4 FPU). Labelling, tracked region, peak, area, count
/// and flags are identical to computeFeatures; the sums are accumulated in float (exact: every
/// partial sum is an integer < 2^24) and the centroid is one float division. Not used in the
/// per-frame path of the firmware; no heap, real-time safe.
struct FloatFeatures {
  float pressure = 0.0f;  // Σ (value − threshold), counts
  float cop_x_um = 0.0f;  // frame s, µm
  float cop_y_um = 0.0f;
  std::uint16_t peak = 0;
  std::uint16_t area = 0;
  std::uint8_t region_count = 0;
  std::uint8_t flags = 0;
};
FloatFeatures computeFeaturesFloat(const geometry::TaxelFrame& calibrated, const KernelConfig& config);

}  // namespace selftouch::features
