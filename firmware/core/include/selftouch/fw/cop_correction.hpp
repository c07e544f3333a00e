// Sub-taxel COP correction.
//
// Eq. 1 on 5 mm taxels is biased towards the nearest taxel centre, periodically across every taxel
// (paper Fig. 2, ~0.5 mm). The bias is a smooth periodic function of the centroid's offset from
// the nearest taxel centre ("phase") that also depends on how far the contact rises above the noise
// threshold (the threshold truncates the spread), i.e. on the region pressure p. The correction adds
// a calibrated offset looked up by (phase, log2 p) with bilinear interpolation, per axis
// (Calibration::cop_corr_x_um / _y_um, calibrated by the procedure of docs/firmware.md).
//
// Fixed point: phase in Q8 bins (32 bins per 5000 µm), log2 p in Q8; tables in µm (int16).
// Pure integer arithmetic, bit-exact on MCU and host; ≈ 60 instructions per axis on Cortex-M4.
#pragma once

#include <cstdint>

#include "selftouch/features/contact_features.hpp"
#include "selftouch/fw/calibration.hpp"

namespace selftouch::fw {

/// log2(p) in Q8 (p ≥ 1; 0 for p == 0), piecewise linear between powers of two.
std::int32_t log2Q8(std::uint32_t p);

/// Phase of a coordinate (µm, frame s) in Q8 bins: 0 = half a pitch below the nearest taxel centre,
/// 16·256 = on the centre, 32·256 = half a pitch above (the same point as 0, periodically).
std::int32_t phaseQ8(std::int32_t coord_um);

/// Table lookup: the correction (µm) for one axis.
std::int32_t copCorrectionUm(const std::int16_t (&table)[kCorrPressureBins][kCorrPhaseBins],
                             std::int32_t coord_um, std::uint32_t pressure);

/// Applies the correction to features with contact (COP moves; nothing else changes).
void applyCopCorrection(const Calibration& calibration, features::ContactFeatures& f);

}  // namespace selftouch::fw
